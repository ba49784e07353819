"""Train HDDPG, DDPG or D4PG against the Zenoh-published simulator.

By default the trainer starts its own 'hddpg sim' child process (a peer link on loopback, no
router) with one environment per --envs; pass --connect ENDPOINT to use bridges already
running (namespaces NS or NS/0 .. NS/N-1). A run folder holds config.yaml and one folder per
trial with episodes.jsonl, checkpoint.pt (written atomically) and summary.json. Ctrl-C or SIGTERM
stops after the current step and writes the checkpoint; --resume says what it continues from.

examples:
  hddpg train --algo hddpg --scenario 1 --out runs/hddpg_s1
  hddpg train --algo ddpg --scenario 2 --trials 3 --seed 10 --out runs/ddpg_s2
  hddpg train --algo hddpg --scenario 1 --set learn.updates_per_step=0.5 --envs 2 --out runs/fast
  hddpg train --resume runs/hddpg_s1                 # continue a killed run
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import yaml

from hddpg import config as cfgmod
from hddpg.errors import ConfigError
from hddpg.zenoh_link import DEFAULT_ENDPOINT, add_zenoh_arguments
from trainer.config import ALGOS, EMBEDDED_SIM, TrainConfig, config_file

log = logging.getLogger("trainer")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg train``."""
    parser.add_argument("--algo", choices=ALGOS, default="hddpg", help="algorithm")
    parser.add_argument("--scenario", type=int, default=1, choices=(1, 2, 3), help="scenario (1-3)")
    parser.add_argument("--config", action="append", default=[], metavar="FILE",
                        help="extra YAML config on top of trainer/configs/<algo>_s<scenario>.yaml")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override one config value, e.g. --set learn.lr_actor=5e-4")
    parser.add_argument("--trials", type=int, help="independent trials (default: 1)")
    parser.add_argument("--seed", type=int, help="seed of the first trial (default: 0)")
    parser.add_argument("--episodes", type=int, help="episodes per trial (default: the scenario's)")
    parser.add_argument("--max-steps", type=int, help="steps per episode (default: the scenario's)")
    parser.add_argument("--envs", type=int, help="environments collected from at once (default: 1)")
    parser.add_argument("--discover", action="store_true",
                        help="use bridges found by their liveliness tokens under --namespace (see hddpg router)")
    parser.add_argument("--out", type=Path, help="run folder")
    parser.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR from its checkpoints")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--print-config", action="store_true", help="print the effective config as YAML and exit")
    parser.add_argument("--json", action="store_true", help="print the run's summary as JSON")
    add_zenoh_arguments(parser, default_namespace="sim",
                        without_flags=f"{EMBEDDED_SIM} (with --discover: connects to {DEFAULT_ENDPOINT})")


def build_config(args: argparse.Namespace):  # -> TrainConfig
    """The run's config: the shipped file, then --config files, then flags and --set."""
    overrides = list(args.set)
    for flag, key in (("trials", "run.trials"), ("seed", "run.seed"), ("episodes", "run.episodes"),
                      ("max_steps", "run.max_steps"), ("envs", "run.envs")):
        value = getattr(args, flag)
        if value is not None:
            overrides.append(f"{key}={value}")
    if args.namespace != "sim":
        overrides.append(f"bridge.namespace={args.namespace}")
    if args.discover:
        overrides.append("bridge.discover=true")
    files = [config_file(args.algo, args.scenario), *args.config]
    cfg = cfgmod.load(TrainConfig, files, overrides)
    if cfg.run.anywhere_to_target and not cfg.run.anywhere:
        raise ConfigError("run.anywhere_to_target draws each episode's start over the maze: it needs "
                          "run.anywhere: true (trainer/configs/to_target.yaml sets both)")
    return cfg


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg train``."""
    from trainer.training.runner import train_trial

    if args.resume:
        out = args.resume
        given = [f"--{name.replace('_', '-')}" for name in ("config", "set", "trials", "seed", "episodes",
                                                           "max_steps", "envs", "out") if getattr(args, name)]
        if given:
            raise ConfigError(f"--resume {out} continues the run with its own config.yaml; "
                              f"{', '.join(given)} cannot change it (start a new run with --out)")
        if not (out / "config.yaml").is_file():
            raise ConfigError(f"--resume {out}: no config.yaml there (not a run folder)")
        cfg = cfgmod.load(TrainConfig, [out / "config.yaml"])
    else:
        cfg = build_config(args)
        if args.print_config:
            print(yaml.safe_dump(cfgmod.to_dict(cfg), sort_keys=False), end="")
            return 0
        if args.out is None:
            raise ConfigError("--out DIR is required (or --resume DIR)")
        out = args.out
        if (out / "config.yaml").is_file():
            raise ConfigError(f"--out {out}: a run is already there (config.yaml); continue it with "
                              f"--resume {out}, or choose another folder")
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.yaml").write_text(yaml.safe_dump(cfgmod.to_dict(cfg), sort_keys=False))
    summaries = []
    for trial in range(cfg.run.trials):
        folder = out / f"trial_{trial}"
        done = folder / "summary.json"
        if args.resume and done.is_file():
            summaries.append(yaml.safe_load(done.read_text()))  # JSON (YAML in older runs: this reads both)
            log.info("trial %d: already finished (%s)", trial, done)
            continue
        connect = list(args.connect)
        if cfg.bridge.discover and not connect and not args.listen:
            connect = [DEFAULT_ENDPOINT]
        summary = train_trial(cfg, folder, trial, resume=bool(args.resume), connect=connect,
                              listen=args.listen, quiet=args.quiet)
        summaries.append(summary)
        log.info("trial %d: train_sr %.3f, AS %.1f, %d steps in %.0f s", trial, summary["train_sr"],
                 summary["as"], summary["steps"], summary["wall_time_s"])
    result = {"run": str(out), "algo": cfg.run.algo, "scenario": cfg.run.scenario, "trials": summaries,
              "train_sr_mean": sum(s["train_sr"] for s in summaries) / len(summaries),
              "as_mean": sum(s["as"] for s in summaries) / len(summaries)}
    (out / "summary.json").write_text(json.dumps(result, indent=2))
    if args.json:
        print(json.dumps(result))
    return 0
