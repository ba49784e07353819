"""Training throughput: environment steps per second with learning on, for each algorithm,
and where the time goes (learning, waiting for the bridges, the agent's own work; the bridge
reports its simulation and publication time).

Each algorithm trains for ``--steps`` steps against an embedded bridge serving ``--envs``
environments; rates count only the steps after learning started. With ``--envs`` taking
several values (``--envs 1 2 4``), each is measured in turn: collection and learning
throughput against the number of bridges on this machine.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

from hddpg.jsonout import emit


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench train``."""
    parser.add_argument("--algos", nargs="+", default=["hddpg", "ddpg", "d4pg"], help="algorithms")
    parser.add_argument("--envs", nargs="+", type=int, default=[1], help="environment counts to measure")
    parser.add_argument("--steps", type=int, default=3000, help="steps per measurement (default 3000)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config overrides")
    parser.add_argument("--out", type=Path, help="also write the JSON result to this file")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def measure(algo: str, envs: int, steps: int, overrides: list[str]) -> dict[str, Any]:
    """Train ``algo`` for ``steps`` steps on ``envs`` environments; its rates and time shares."""
    from hddpg import config as cfgmod
    from trainer.config import TrainConfig, config_file
    from trainer.runner import train_trial

    cfg = cfgmod.load(TrainConfig, [config_file(algo, 1)],
                      [f"run.envs={envs}", f"run.step_budget={steps}", "run.episodes=100000",
                       "run.checkpoint_every=100000", *overrides])
    with tempfile.TemporaryDirectory() as tmp:
        summary = train_trial(cfg, Path(tmp), 0, resume=False, connect=[], listen=[], quiet=True)
    return {"algo": algo, "envs": envs, "steps": summary["steps"], "wall_s": summary["wall_time_s"],
            "steps_per_s": summary["steps_per_s"], "learning_steps_per_s": summary["learning_steps_per_s"],
            "updates": summary["updates"], "time_shares": summary["time_shares"],
            "bridge": summary.get("bridge", {})}


def run(args: argparse.Namespace) -> int:
    """Measure and print the figures."""
    results = [measure(a, n, args.steps, args.set) for n in args.envs for a in args.algos]
    out = {"runs": results}
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(out, indent=2))
    emit(out, args.json)
    return 0
