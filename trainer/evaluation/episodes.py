"""The episode loop of every evaluation and its metrics: a policy (a checkpoint's agent acting
from this process, or a served bundle, :mod:`trainer.evaluation.served_policy`) driven through the
collection tick training uses (:mod:`trainer.runtime.collect`), one record per episode, and the
summary of those records (``eval_sr``, ``as``, lengths, collisions, time-outs, speeds)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import torch
from tqdm import tqdm

from trainer.algos.agent import Agent
from trainer.evaluation.nav_metrics import navigation, per_world
from trainer.runtime.collect import Collector, Episode
from trainer.runtime.env import COLLISION, GOAL, TIMEOUT, Frame, MazeNavEnv


class Policy(Protocol):
    """What the episode loop drives: who acts in each environment."""

    def start(self, slot: int, frame: Frame) -> None: ...
    def end(self, slot: int) -> None: ...
    def act(self, slot: int, frame: Frame) -> Any: ...
    def observe(self, slot: int, frame: Frame, action: Any, reward: float, nxt: Frame, terminated: bool) -> None: ...
    def subgoal(self, slot: int) -> tuple[float, float] | None: ...
    def close(self) -> None: ...


class CheckpointPolicy:
    """A checkpoint's agent acting deterministically from this process."""

    def __init__(self, agent: Agent) -> None:
        self.agent = agent

    def start(self, slot: int, frame: Frame) -> None:
        self.agent.start_episode(slot, frame)

    def end(self, slot: int) -> None:
        """Nothing to settle: the next reset starts afresh."""

    @torch.no_grad()
    def act(self, slot: int, frame: Frame) -> Any:
        return self.agent.act(slot, frame, explore=False)

    @torch.no_grad()
    def observe(self, slot: int, frame: Frame, action: Any, reward: float, nxt: Frame, terminated: bool) -> None:
        self.agent.observe(slot, frame, action, reward, nxt, terminated, store=False)

    def subgoal(self, slot: int) -> tuple[float, float] | None:
        """The hierarchical agent's current subgoal (None for a flat agent)."""
        return self.agent.subgoal(slot)

    def close(self) -> None:
        """Nothing to release."""


def run_episodes(policy: Policy, envs: list[MazeNavEnv], episodes: int, seed: int,
                 bar: tqdm) -> list[dict[str, Any]]:
    """``episodes`` episodes over ``envs`` (episode k seeded ``seed + k``), by the collection tick
    training uses (:mod:`trainer.runtime.collect`); one record each: steps, flat score, path length,
    points and yaws, the subgoal held at each step (None without one), how it drove
    (:class:`trainer.runtime.collect.Drive`), seed, and the event that ended it."""
    collector = Collector(list(envs))
    records: list[dict[str, Any]] = []
    launched = 0

    def finished(i: int, episode: Episode) -> None:
        policy.end(i)
        records.append({"steps": episode.steps, "score": episode.score, "path": episode.path,
                        "seed": episode.seed, "points": episode.points, "yaws": episode.yaws,
                        "subgoals": episode.subgoals, "event": episode.event, "drive": episode.drive,
                        "goal": list(episode.frame.goal), "anywhere": envs[i].anywhere is not None,
                        "world": episode.frame.world})
        bar.update(1)
        bar.set_postfix(SR=f"{sum(r['event'] == GOAL for r in records) / len(records):.0%}", refresh=False)

    while len(records) < episodes:
        launched = collector.fill(launched, episodes, lambda k: seed + k, policy.start)
        collector.book(collector.tick(policy.act, subgoal=policy.subgoal), policy.observe, finished)
    return records[:episodes]


def summarise(records: list[dict[str, Any]], **extra: Any) -> dict[str, Any]:
    """Metrics of evaluation episodes: success, AS, SPL, collisions, time-outs, lengths and the
    time to the goal over all of them and per world (:mod:`trainer.evaluation.nav_metrics`; SPL where
    the records carry their shortest paths, :func:`trainer.evaluation.nav_metrics.add_shortest_paths`).
    Over all their steps: the mean measured forward speed and, where this process commanded the
    robot (a checkpoint; a served bundle's commands are the server's), the mean forward speed asked
    for and the share of commands the collision guard capped."""
    n = len(records)
    success = [r for r in records if r["event"] == GOAL]
    drives = [r["drive"] for r in records]
    commands = sum(d.commands for d in drives)
    overall = navigation(records)
    return {
        **extra,
        "episodes": n,
        "eval_sr": len(success) / n,
        "as": float(np.mean([r["score"] for r in records])),
        "spl": overall["spl"],
        "time_to_goal_s": overall["time_to_goal_s"],
        "mean_episode_length": float(np.mean([r["steps"] for r in records])),
        "mean_success_length": float(np.mean([r["steps"] for r in success])) if success else None,
        "mean_path_length": float(np.mean([r["path"] for r in success])) if success else None,
        "collisions": sum(r["event"] == COLLISION for r in records),
        "timeouts": sum(r["event"] == TIMEOUT for r in records),
        "mean_speed": sum(d.speed for d in drives) / max(sum(d.steps for d in drives), 1),
        "mean_asked_speed": sum(d.asked for d in drives) / commands if commands else None,
        "guard_capped": sum(d.capped for d in drives) / commands if commands else None,
        "worlds": per_world(records),
    }
