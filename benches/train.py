"""Training throughput: environment steps per second with learning on, for each algorithm,
and where the time goes (learning, waiting for the bridges, the agent's own work; the bridge
reports its simulation and publication time).

Each algorithm trains for ``--steps`` steps against an embedded bridge serving ``--envs``
environments; rates count only the steps after learning started. With ``--envs`` taking
several values (``--envs 1 2 4``), each is measured in turn: collection and learning
throughput against the number of bridges on this machine.

Each entry is measured twice in the same run: on the fused update path (compiled,
``learn.update_path=fused``) and on the plain fp32 eager one (``learn.update_path=plain
learn.matmul_dtype=fp32``): ``updates_per_s`` and ``baseline_updates_per_s`` count updates per
second of learning time (without the one-off compilation, ``compile_s``), ``speedup`` is their
ratio. ``--parallel N`` also trains N copies side by side, the cores divided among them, and
reports each one's rate against one training alone.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

from hddpg import config as cfgmod
from hddpg.jsonout import emit
from trainer.config import TrainConfig, config_file


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench train``."""
    parser.add_argument("--algos", nargs="+", default=["hddpg", "ddpg", "d4pg", "td3"], help="algorithms")
    parser.add_argument("--envs", nargs="+", type=int, default=[1], help="environment counts to measure")
    parser.add_argument("--steps", type=int, default=3000, help="steps per measurement (default 3000)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config overrides")
    parser.add_argument("--parallel", type=int, default=0, metavar="N",
                        help="also run N trainings of the first algorithm side by side (default: none)")
    parser.add_argument("--out", type=Path, help="also write the JSON result to this file")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def measure(algo: str, envs: int, steps: int, overrides: list[str]) -> dict[str, Any]:
    """Train ``algo`` for ``steps`` steps on ``envs`` environments; its rates and time shares."""
    import torch

    from trainer.training.runner import train_trial

    cfg = cfgmod.load(TrainConfig, [config_file(algo, 1)],
                      [f"run.envs={envs}", f"run.step_budget={steps}", "run.episodes=100000",
                       "run.checkpoint_every=100000", *overrides])
    with tempfile.TemporaryDirectory() as tmp:
        summary = train_trial(cfg, Path(tmp), 0, resume=False, connect=[], listen=[], quiet=True)
    learning_s = summary["wall_time_s"] * summary["time_shares"]["learning"] - summary["compile_s"]
    return {"algo": algo, "envs": envs, "steps": summary["steps"], "wall_s": summary["wall_time_s"],
            "steps_per_s": summary["steps_per_s"], "learning_steps_per_s": summary["learning_steps_per_s"],
            "updates": summary["updates"], "updates_per_s": round(summary["updates"] / max(learning_s, 1e-9), 1),
            "compile_s": summary["compile_s"], "torch_threads": torch.get_num_threads(),
            "time_shares": summary["time_shares"], "bridge": summary.get("bridge", {})}


FAST = ["learn.update_path=fused"]
PLAIN = ["learn.update_path=plain", "learn.matmul_dtype=fp32"]


def compare(algo: str, envs: int, steps: int, overrides: list[str]) -> dict[str, Any]:
    """The fused path's figures, with the plain fp32 eager path's updates per second
    measured right after it and their ratio."""
    fast = measure(algo, envs, steps, [*overrides, *FAST])
    plain = measure(algo, envs, steps, [*overrides, *PLAIN])
    return {**fast, "baseline_updates_per_s": plain["updates_per_s"],
            "baseline_learning_steps_per_s": plain["learning_steps_per_s"],
            "speedup": round(fast["updates_per_s"] / max(plain["updates_per_s"], 1e-9), 2)}


def _side_by_side_worker(args: tuple[str, int, list[str]]) -> dict[str, Any]:
    algo, steps, overrides = args
    return measure(algo, 1, steps, overrides)


def side_by_side(algo: str, n: int, steps: int, overrides: list[str]) -> dict[str, Any]:
    """``n`` trainings at once (spawned processes, each with its share of the cores) against one."""
    import multiprocessing

    from trainer.learning.compute import thread_count

    share = [*overrides, *FAST, f"run.torch_threads={thread_count(0, parallel=n)}"]
    alone = measure(algo, 1, steps, [*overrides, *FAST])
    with multiprocessing.get_context("spawn").Pool(n) as pool:
        each = pool.map(_side_by_side_worker, [(algo, steps, share)] * n)
    rates = [r["learning_steps_per_s"] for r in each]
    return {"algo": algo, "trainings": n, "threads_each": each[0]["torch_threads"],
            "alone_learning_steps_per_s": alone["learning_steps_per_s"], "alone_threads": alone["torch_threads"],
            "each_learning_steps_per_s": rates, "total_learning_steps_per_s": round(sum(rates), 1),
            "total_to_alone": round(sum(rates) / max(alone["learning_steps_per_s"], 1e-9), 2)}


def run(args: argparse.Namespace) -> int:
    """Measure and print the figures."""
    results = [compare(a, n, args.steps, args.set) for n in args.envs for a in args.algos]
    out: dict[str, Any] = {"runs": results}
    if args.parallel:
        out["side_by_side"] = side_by_side(args.algos[0], args.parallel, args.steps, args.set)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(out, indent=2))
    emit(out, args.json)
    return 0
