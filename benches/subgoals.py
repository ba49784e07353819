"""How well does a trained high level point the way over the maze? (``hddpg bench subgoals``)

For seeded (position, goal) pairs over the maze's free space, each subgoal is followed as the
trainer and the policy server follow it (the wall rule of :func:`hddpg.sight.clear_subgoal`),
and scored by the geodesic progress it buys toward the goal (:mod:`trainer.geodesic`): the high
actor's own proposal; the best of ``--draws`` points drawn on the subgoal ring by the high
critic's value (what a search over the critic at acting time would choose); and the best of the
same draws by the true progress (what the ring offers). No rollouts: 200 pairs take about a
minute on one core, so a maze-wide run's high level can be followed between its periodic
evaluations. ``--world random:SEED:KIND`` measures a map-aware high level (``hierarchy.map_view``)
in a generated world, over its reachable free space, by the grid geodesic
(:func:`world_subgoal_scores`; the training measures its held-out worlds so after map pretraining).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from hddpg.jsonout import emit

FORWARD = 0.1
"""Progress (m) above which a subgoal counts as pointing the way."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench subgoals``."""
    parser.add_argument("--checkpoint", type=Path, required=True, help="an HDDPG checkpoint (checkpoint.pt, best.pt)")
    parser.add_argument("--pairs", type=int, default=200, help="seeded (position, goal) pairs (default 200)")
    parser.add_argument("--draws", type=int, default=16, help="points drawn on the subgoal ring per pair (default 16)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the pairs and the draws")
    parser.add_argument("--world", default="", help="measure in this generated world (random:SEED:KIND) instead of "
                                                    "the checkpoint's maze (a map-aware high level's)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _scores(progress: list[float]) -> dict[str, float]:
    p = np.asarray(progress)
    return {"mean_progress_m": round(float(p.mean()), 4), "forward": round(float(np.mean(p > FORWARD)), 4),
            "backward": round(float(np.mean(p < 0.0)), 4)}


def measure(checkpoint: Path, *, pairs: int, draws: int, seed: int, world: str = "") -> dict[str, Any]:
    """The three choosers' scores over ``pairs`` seeded pairs (see the module's docstring)."""
    from hddpg.errors import ConfigError
    from trainer.evaluate import load_agent
    from trainer.geodesic import MazeGeodesic
    from trainer.imagined import FreePoints
    from trainer.line_of_sight import LineOfSight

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
    return {"checkpoint": str(checkpoint), **_score_pairs(agent, pairs_drawn, geodesic, sight, draws=draws, seed=seed)}


def world_subgoal_scores(agent: Any, spec: str, *, pairs: int, draws: int, seed: int) -> dict[str, Any]:
    """The three choosers' scores for ``pairs`` seeded (position, goal) pairs over the reachable free
    space of the world ``spec``, by its grid geodesic; the agent's world and random draws are left
    as they were."""
    from trainer.imagined import FreePoints

    kept_spec, kept_rng = agent.world_spec, agent.rng
    try:
        agent.use_world(spec)
        rng = np.random.default_rng(seed)
        free = FreePoints(agent.world, agent.sight)
        drawn = [(free.point(rng), free.point(rng)) for _ in range(pairs)]
        return {"world": spec, **_score_pairs(agent, drawn, agent.goal_distance, agent.sight, draws=draws, seed=seed)}
    finally:
        agent.use_world(kept_spec)
        agent.rng = kept_rng


def _score_pairs(agent: Any, drawn: list[tuple[tuple[float, float], tuple[float, float]]], geodesic: Any,
                 sight: Any, *, draws: int, seed: int) -> dict[str, Any]:
    """The actor's, the critic's and the ring's subgoals for each (position, goal) pair, scored by
    the geodesic progress each buys when followed as the trainer follows it."""
    import torch

    from hddpg.sight import clear_subgoal, shortest_subgoal, unblocked
    from hddpg.task import clip_subgoal

    task, reach, snap = agent.task, agent.task.reach_radius, agent.cfg.hierarchy.subgoal_snap
    shortest = shortest_subgoal(reach)
    agent.rng = np.random.default_rng(seed + 1)  # the ring draws
    chosen: dict[str, list[float]] = {"actor": [], "critic": [], "ring": []}
    blocked = 0
    for here, goal in drawn:
        left = float(geodesic(np.array([here]), np.array([goal]))[0])

        def progress(subgoal: tuple[float, float]) -> float:
            followed = clear_subgoal(sight, here, subgoal, shortest, goal, reach, snap)
            return left - float(geodesic(np.array([followed]), np.array([goal]))[0])

        state = torch.from_numpy(agent.high_state(here, goal))[None]
        ring = [clip_subgoal(*here, p, task, agent.workspace) for p in agent.ring_draws(np.array([here]), draws)[0]]
        with torch.no_grad():
            own = clip_subgoal(*here, agent.high.actor(state)[0].numpy(), task, agent.workspace)
            q = agent.high.critic.values(state, torch.tensor([ring], dtype=torch.float32))
        blocked += unblocked(sight, here, own, goal, reach, snap, shortest) is None
        on_ring = [progress(p) for p in ring]
        chosen["actor"].append(progress(own))
        chosen["critic"].append(on_ring[int(q.reshape(-1).argmax())])
        chosen["ring"].append(max(on_ring))
    return {"pairs": len(drawn), "draws": draws, "seed": seed, "actor_blocked": round(blocked / len(drawn), 4),
            **{k: _scores(v) for k, v in chosen.items()}}


def run(args: argparse.Namespace) -> int:
    """Measure and print the table (or the JSON object)."""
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
