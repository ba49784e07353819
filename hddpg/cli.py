"""The ``hddpg`` command line: one entry point, a subcommand per workflow.

Each subcommand lives in the package it belongs to, as a module with ``add_arguments(parser)``
and ``run(args) -> int``; those modules import heavy libraries (torch, mujoco) only inside
``run``, so ``hddpg --help`` and the serving side work on a robot computer without them.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import re
import signal
import sys
from types import ModuleType

from hddpg import __version__
from hddpg.errors import HddpgError

BENCHES: list[tuple[str, str, str]] = [
    ("sim", "benches.sim", "simulator speed in process and over Zenoh lockstep"),
    ("train", "benches.train", "training steps per second with learning on, and where time goes"),
    ("update", "benches.update", "one update on each path: plain fp32, autocast, fused fp32 and bf16"),
    ("serve", "benches.serve", "policy server latency, memory, start-up; ONNX against torch"),
    ("tour", "benches.tour", "goal after goal on one running server: reached, collisions, aborts, recoveries"),
    ("worlds", "benches.worlds",
     "policies (and the classical reference) on many worlds' random pairs: success, SPL, time to goal"),
    ("safety", "benches.safety",
     "policy server stops (feed loss, odometry jumps, a scan flood); the sim under a command flood"),
    ("replay", "benches.replay", "replay throughput and offline evaluation speed"),
    ("paper", "benches.paper", "the paper's protocol: trials, evaluation, results.md and curves"),
    ("value-fit", "benches.value_fit",
     "whether the high networks can hold the maze's value: raw or Fourier inputs"),
    ("subgoals", "benches.subgoals", "how well a trained high level points the way over the maze"),
]

SUBCOMMANDS: list[tuple[str, str, str]] = [
    ("sim", "sim_bridge.cli", "serve the MuJoCo maze simulator over Zenoh (or draw/check a maze)"),
    ("train", "trainer.cli.train", "train HDDPG, DDPG, D4PG or TD3 against the sim over Zenoh"),
    ("evaluate", "trainer.cli.evaluate", "evaluate a policy deterministically"),
    ("plot", "trainer.cli.plot", "plot AS and SR learning curves of runs"),
    ("export", "export.cli", "export trained actors to an ONNX policy bundle"),
    ("bundle", "export.bundle_cli", "seal, sign or verify a policy bundle; create a signing key pair"),
    ("serve", "policy_server.cli", "serve an ONNX policy bundle on a TurtleBot over Zenoh"),
    ("deploy", "deploy.cli", "package a bundle for a robot computer, or verify a package"),
    ("record", "policy_server.record_cli", "record Zenoh keys to MCAP or a rosbag2 folder"),
    ("replay", "policy_server.replay_cli", "publish a recording onto Zenoh with its timing"),
    ("view", "viewer.cli", "forward a sim's or a robot's Zenoh keys to the Foxglove app (live view)"),
    ("router", "hddpg.router_cli", "run a Zenoh router (to join bridges and trainers on several machines)"),
    ("bench", "benches.cli", "measure and reproduce: " + ", ".join(name for name, _, _ in BENCHES)),
]


def _load(module: str) -> ModuleType | None:
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name and module.startswith(err.name.split(".")[0]):
            return None
        raise


def plain_text(doc: str) -> str:
    """A docstring as help text: reST literals (``x``) and roles (:mod:`x`) shown as plain x."""
    return re.sub(r":\w+:`~?([^`]+)`|``([^`]+)``", lambda m: m[1] or m[2], doc).strip()


def add_subcommands(parser: argparse.ArgumentParser, table: list[tuple[str, str, str]], *, dest: str,
                    metavar: str, run_attr: str) -> None:
    """One subparser per ``(name, module, help)`` row whose module imports; the module's
    ``add_arguments`` fills it and its ``run`` is stored as ``run_attr``."""
    sub = parser.add_subparsers(dest=dest, metavar=metavar, required=True)
    for name, module, help_text in table:
        mod = _load(module)
        if mod is None:
            continue
        p = sub.add_parser(name, help=help_text, description=plain_text(mod.__doc__ or help_text),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(**{run_attr: mod.run})


def build_parser() -> argparse.ArgumentParser:
    """The full parser, every subcommand included (only light imports happen here)."""
    parser = argparse.ArgumentParser(
        prog="hddpg",
        description="Hierarchical DDPG maze navigation for TurtleBot3: simulate, train, export, "
                    "serve, record and replay over Zenoh.")
    parser.add_argument("--version", action="version", version=f"hddpg {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    add_subcommands(parser, SUBCOMMANDS, dest="command", metavar="COMMAND", run_attr="_run")
    return parser


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


POINT_OPTIONS = ("--goal", "--start")
"""Options whose value may start with a minus sign (``--goal -2.5,2.5``, ``--start -2,-0.5,0``)."""


def parse_point(text: str) -> tuple[float, float]:
    """``X,Y`` (negative numbers welcome) as two floats: the type of the point options."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y such as -2.5,2.5, got {text!r}") from None
    return x, y


def _join_points(argv: list[str]) -> list[str]:
    out: list[str] = []
    it = iter(argv)
    for arg in it:
        if arg in POINT_OPTIONS:
            value = next(it, None)
            out.append(arg if value is None else f"{arg}={value}")
        else:
            out.append(arg)
    return out


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen subcommand; errors of the stack exit 2 with one line."""
    args = build_parser().parse_args(_join_points(sys.argv[1:] if argv is None else argv))
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format=f"hddpg {args.command}: %(message)s", stream=sys.stderr)
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        # SIGTERM unwinds like Ctrl-C, so every command closes Zenoh and its child processes;
        # commands that serve install their own handlers.
        signal.signal(signal.SIGTERM, _terminate)
    try:
        return int(args._run(args) or 0)
    except HddpgError as err:
        print(f"hddpg {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
