"""How well a high level points the way: for (position, goal) pairs, the high actor's own subgoal,
the best of a ring of drawn subgoals by the high critic's value, and the best of the same draws by
the true progress, each followed as the trainer and the policy server follow it (the wall rule of
:func:`hddpg.sight.clear_subgoal`) and scored by the geodesic progress it buys toward the goal.
``hddpg bench subgoals`` reports these scores; the map pretraining measures its held-out worlds with
:func:`world_subgoal_scores`."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from hddpg.sight import clear_subgoal, shortest_subgoal, unblocked
from hddpg.task import clip_subgoal
from trainer.hierarchy.imagined import FreePoints

FORWARD = 0.1
"""Progress (m) above which a subgoal counts as pointing the way."""


def chooser_scores(progress: list[float]) -> dict[str, float]:
    p = np.asarray(progress)
    return {"mean_progress_m": round(float(p.mean()), 4), "forward": round(float(np.mean(p > FORWARD)), 4),
            "backward": round(float(np.mean(p < 0.0)), 4)}


def world_subgoal_scores(agent: Any, spec: str, *, pairs: int, draws: int, seed: int) -> dict[str, Any]:
    """The three choosers' scores for ``pairs`` seeded (position, goal) pairs over the reachable free
    space of the world ``spec``, by its grid geodesic; the agent's world and random draws are left
    as they were."""
    kept_spec, kept_rng = agent.world_spec, agent.rng
    try:
        agent.use_world(spec)
        rng = np.random.default_rng(seed)
        free = FreePoints(agent.world, agent.sight)
        drawn = [(free.point(rng), free.point(rng)) for _ in range(pairs)]
        return {"world": spec, **score_pairs(agent, drawn, agent.goal_distance, agent.sight, draws=draws, seed=seed)}
    finally:
        agent.use_world(kept_spec)
        agent.rng = kept_rng


def score_pairs(agent: Any, drawn: list[tuple[tuple[float, float], tuple[float, float]]], geodesic: Any,
                 sight: Any, *, draws: int, seed: int) -> dict[str, Any]:
    """The actor's, the critic's and the ring's subgoals for each (position, goal) pair, scored by
    the geodesic progress each buys when followed as the trainer follows it."""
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
            **{k: chooser_scores(v) for k, v in chosen.items()}}
