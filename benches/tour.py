"""Goal after goal, the way a robot is used: ``--tours`` tours of ``--goals`` seeded goals each on
one running server against one lockstep sim, never reset between goals (:mod:`trainer.evaluation.tour`).

Each tour starts at the maze's start; each goal ends in the server's outcome (reached, stopped
short, aborted with its reason) or a collision, and a goal the server says nothing about within
a time that scales with its geodesic distance is counted as ``no_outcome``. Prints the counts over
all tours, the navigation metrics per world (success, SPL, collisions, time-outs, time to goal;
each goal an episode from where the robot stood when it was sent), the recoveries the server used (``recovery_seconds``: robot time of the driving ones;
``guided_seconds``: time driven on the map's path after a ``map_subgoal``; ``escapes``), the time
to each reached goal, and each tour's goals.

examples:
  hddpg bench tour --bundle models/hddpg_maze --tours 10 --goals 10 --seed 1 --json
  hddpg bench tour --bundle models/hddpg_s1 --tours 2 --goals 5 --plot-dir tours/
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from hddpg.errors import ConfigError
from hddpg.zenoh_link import add_zenoh_arguments

DEFAULT_BUNDLE = Path(__file__).resolve().parent.parent / "models" / "hddpg_maze"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench tour``."""
    parser.add_argument("--bundle", type=Path, default=DEFAULT_BUNDLE, help="policy bundle (default: hddpg_maze)")
    parser.add_argument("--tours", type=int, default=10, help="tours (default 10)")
    parser.add_argument("--goals", type=int, default=10, help="goals per tour (default 10)")
    parser.add_argument("--seed", type=int, default=1, help="the first tour's seed; tour k has seed + k (default 1)")
    parser.add_argument("--serve-set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a value of the server's config, e.g. recovery.enabled=false")
    parser.add_argument("--sim-config", action="append", type=Path, default=[], metavar="FILE",
                        help="YAML sim config for the embedded sim (e.g. sim_bridge/configs/realistic.yaml)")
    parser.add_argument("--sim-set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a value of the embedded sim's config")
    parser.add_argument("--plot-dir", type=Path, help="draw each tour's path and outcomes into this folder")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    add_zenoh_arguments(parser, default_namespace="sim", without_flags="starts its own sim (embedded)")


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg bench tour``."""
    from tqdm import tqdm

    from trainer.evaluation.evaluate import embedded_sim_args
    from trainer.evaluation.nav_metrics import emit_with_table, navigation, per_world, world_rows
    from trainer.evaluation.tour import OUTCOMES, REACHED, TourRunner, navigation_records

    if args.tours < 1 or args.goals < 1:
        raise ConfigError(f"--tours and --goals must be positive, got {args.tours} and {args.goals}")
    if args.plot_dir is not None:
        args.plot_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    runner = TourRunner(args.bundle, connect=args.connect, listen=args.listen, serve_set=args.serve_set,
                        sim_args=embedded_sim_args(args.sim_config, args.sim_set, args.connect or args.listen))
    tours = []
    try:
        for k in tqdm(range(args.tours), disable=args.quiet, unit="tour", desc="tours", dynamic_ncols=True):
            seed = args.seed + k
            plot = args.plot_dir / f"tour_{seed}.png" if args.plot_dir is not None else None
            tours.append(runner.tour(seed, args.goals, quiet=args.quiet, plot=plot))
    finally:
        runner.close()
    goals = [g for t in tours for g in t["goals"]]
    records = [r for t in tours for r in navigation_records(t["goals"], t["world"])]
    times = [g["seconds"] for g in goals if g["outcome"] == REACHED]
    recoveries = [t["recoveries"] for t in tours]
    result = {
        "bundle": str(args.bundle), "tours": args.tours, "goals_per_tour": args.goals, "seed": args.seed,
        "goals": len(goals), **{k: sum(g["outcome"] == k for g in goals) for k in OUTCOMES},
        "spl": navigation(records)["spl"],
        "recoveries": int(sum(recoveries)),
        "recovery_seconds": round(float(np.sum([t["recovery_seconds"] for t in tours])), 1),
        "guided_seconds": round(float(np.sum([t["guided_seconds"] for t in tours])), 1),
        "escapes": int(sum(t["escapes"] for t in tours)),
        "time_to_goal_s": {"mean": round(float(np.mean(times)), 1), "p90": round(float(np.percentile(times, 90)), 1)}
        if times else None,
        "wall_s": round(time.perf_counter() - started, 1),
        "aborted_reasons": [g.get("reason", "") for g in goals if g["outcome"] == "aborted"],
        "worlds": per_world(records),
        "per_tour": tours,
    }
    emit_with_table(result, args.json, world_rows(result["worlds"], str(args.bundle)))
    return 0
