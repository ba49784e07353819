"""How well does a trained high level point the way over the maze? (``hddpg bench subgoals``)

For seeded (position, goal) pairs over the maze's free space, each subgoal is followed as the
trainer and the policy server follow it (the wall rule of :func:`hddpg.sight.clear_subgoal`),
and scored by the geodesic progress it buys toward the goal (:mod:`trainer.worlds.geodesic`): the high
actor's own proposal; the best of ``--draws`` points drawn on the subgoal ring by the high
critic's value (what a search over the critic at acting time would choose); and the best of the
same draws by the true progress (what the ring offers). No rollouts: 200 pairs take about a
minute on one core, so a maze-wide run's high level can be followed between its periodic
evaluations. ``--world random:SEED:KIND`` measures a map-aware high level (``hierarchy.map_view``)
in a generated world, over its reachable free space, by the grid geodesic
(:func:`trainer.hierarchy.subgoal_scores.world_subgoal_scores`; the training measures its held-out worlds so after map pretraining).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from hddpg.errors import ConfigError
from hddpg.jsonout import emit


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench subgoals``."""
    parser.add_argument("--checkpoint", type=Path, required=True, help="an HDDPG checkpoint (checkpoint.pt, best.pt)")
    parser.add_argument("--pairs", type=int, default=200, help="seeded (position, goal) pairs (default 200)")
    parser.add_argument("--draws", type=int, default=16, help="points drawn on the subgoal ring per pair (default 16)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the pairs and the draws")
    parser.add_argument("--world", default="", help="measure in this generated world (random:SEED:KIND) instead of "
                                                    "the checkpoint's maze (a map-aware high level's)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def measure(checkpoint: Path, *, pairs: int, draws: int, seed: int, world: str = "") -> dict[str, Any]:
    """The three choosers' scores over ``pairs`` seeded pairs (see the module's docstring)."""
    from trainer.evaluation.evaluate import load_agent
    from trainer.hierarchy.imagined import FreePoints
    from trainer.hierarchy.line_of_sight import LineOfSight
    from trainer.hierarchy.subgoal_scores import score_pairs, world_subgoal_scores
    from trainer.worlds.geodesic import MazeGeodesic

    agent, cfg = load_agent(checkpoint, 1)
    if agent.name != "hddpg":
        raise ConfigError(f"--checkpoint {checkpoint}: a {agent.name} checkpoint has no high level")
    if world:
        return {"checkpoint": str(checkpoint), **world_subgoal_scores(agent, world, pairs=pairs, draws=draws,
                                                                      seed=seed)}
    maze = agent.world.maze
    if maze is None:
        raise ConfigError(f"--checkpoint {checkpoint}: bench subgoals measures on a cell maze, not world "
                          f"'{agent.world.name}'")
    geodesic = MazeGeodesic(maze)
    sight = agent.sight or LineOfSight(maze, cfg.hierarchy.subgoal_clearance)
    rng = np.random.default_rng(seed)
    free = FreePoints(agent.world, sight)
    cells = [maze.cell_center(i, j) for i in range(maze.cols) for j in range(maze.rows)]
    pairs_drawn = [(free.point(rng), cells[int(rng.integers(len(cells)))]) for _ in range(pairs)]
    return {"checkpoint": str(checkpoint), **score_pairs(agent, pairs_drawn, geodesic, sight, draws=draws, seed=seed)}


def run(args: argparse.Namespace) -> int:
    """Measure and print the table (or the JSON object)."""
    from trainer.hierarchy.subgoal_scores import FORWARD

    for flag in ("pairs", "draws"):
        if getattr(args, flag) < 1:
            raise SystemExit(f"hddpg bench subgoals: --{flag} must be at least 1, got {getattr(args, flag)}")
    out = measure(args.checkpoint, pairs=args.pairs, draws=args.draws, seed=args.seed, world=args.world)
    if args.json:
        emit(out, True)
        return 0
    print(f"{args.checkpoint}: {args.pairs} pairs over {args.world or 'the maze'}, {args.draws} ring draws each; "
          f"the actor's proposals blocked: {out['actor_blocked']:.0%}")
    print(f"{'chooser':26s} {'progress (m)':>12s} {'forward':>8s} {'backward':>9s}")
    for key, label in (("actor", "high actor"), ("critic", "critic's best draw"), ("ring", "best draw (geodesic)")):
        s = out[key]
        print(f"{label:26s} {s['mean_progress_m']:12.3f} {s['forward']:8.0%} {s['backward']:9.0%}")
    print(f"forward: progress above {FORWARD} m along the {'world' if args.world else 'maze'}; backward: below 0")
    return 0
