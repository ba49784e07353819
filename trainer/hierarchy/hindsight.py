"""Hindsight, optional improvements over the paper:

- :func:`relabel` (``learn.her_ratio``, Andrychowicz et al. 2017, https://arxiv.org/abs/1707.01495):
  a sampled low-level transition toward subgoal g is, with probability ``her_ratio``, replayed
  toward the position the robot actually reached a few steps later in the same episode (the
  "future" strategy, at most ``horizon`` steps ahead). Its reward, termination and the subgoal
  columns of its states (heading and distance) are recomputed with the live task's formulas
  (:mod:`hddpg.task`), so every step teaches the low level how to reach somewhere.
- :func:`relabel_high` (``learn.her_high_ratio``): the same for the high level, toward a final
  goal reached later.
- :func:`hindsight_windows` (``hierarchy.hindsight_window``, HAC's hindsight actions, Levy et al.
  2019, https://arxiv.org/abs/1712.00948): high-level transitions "as if the subgoal had been
  where the robot got to" for windows of a finished episode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from hddpg.observation import HIGH_GOAL, HIGH_POSITION, ObservationSpec, high_state
from hddpg.task import (Measure, TaskSpec, euclidean, goal_shaping, goal_shapings, high_bonuses, high_rewards,
                        progress_rewards, segment_step_rewards, weighted_low, within_reach)
from trainer.learning.buffers import HighBuffer, ReplayBuffer


class EpisodeLinks:
    """The global indices of each environment's running episode; closing an episode links its
    transitions (``next``) and tells each how many follow it (``remaining``)."""

    def __init__(self, n_envs: int) -> None:
        self.running: list[list[int]] = [[] for _ in range(n_envs)]

    def append(self, env: int, index: int) -> None:
        self.running[env].append(index)

    def close(self, env: int, buffer: ReplayBuffer) -> None:
        idx = np.asarray(self.running[env], dtype=np.int64)
        self.running[env] = []
        if idx.size == 0:
            return
        pos = idx % buffer.capacity
        ok = buffer.resident(idx)
        nxt = np.append(idx[1:], -1)
        remaining = np.arange(idx.size - 1, -1, -1, dtype=np.int32)
        buffer.data["next"][pos[ok]] = nxt[ok]
        buffer.data["remaining"][pos[ok]] = remaining[ok]

    def drop(self, env: int) -> None:
        """Forget a running episode that will never finish (a bridge fault)."""
        self.running[env] = []


def _subgoal_columns(pose: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dx, dy = goal[:, 0] - pose[:, 0], goal[:, 1] - pose[:, 1]
    heading = np.mod(np.arctan2(dy, dx) - pose[:, 2] + np.pi, 2 * np.pi) - np.pi
    return heading, np.hypot(dx, dy)


def relabel(buffer: ReplayBuffer, positions: np.ndarray, batch: dict[str, torch.Tensor],
            rng: np.random.Generator, *, ratio: float, horizon: int, task: TaskSpec,
            spec: ObservationSpec) -> dict[str, torch.Tensor]:
    """Replace a share ``ratio`` of a sampled batch by its hindsight versions (in place)."""
    rows, cur = _future(buffer, positions, rng, ratio, horizon)
    if rows.size == 0:
        return batch
    d = buffer.data
    goal = d["next_pose"][cur, :2].astype(np.float64)
    pose = d["pose"][positions[rows]].astype(np.float64)
    next_pose = d["next_pose"][positions[rows]].astype(np.float64)
    h0, d0 = _subgoal_columns(pose, goal)
    h1, d1 = _subgoal_columns(next_pose, goal)
    collided = d["collided"][positions[rows]] > 0
    arrived = within_reach(d1, task)
    reward = progress_rewards(d0, d1, collided=collided, arrived=arrived, spec=task)
    done = collided | arrived | (d["terminal"][positions[rows]] > 0)
    t_rows = torch.from_numpy(rows)
    heading, dist = spec.column("subgoal_heading"), spec.column("subgoal_distance")
    for name, cols in (("obs", (h0, d0)), ("next_obs", (h1, d1))):
        batch[name] = batch[name].clone()
        batch[name][t_rows, heading] = torch.from_numpy(cols[0].astype(np.float32))
        batch[name][t_rows, dist] = torch.from_numpy(cols[1].astype(np.float32))
    batch["goal"] = batch["goal"].clone()
    batch["goal"][t_rows] = torch.from_numpy(goal.astype(np.float32))
    batch["reward"] = batch["reward"].clone()
    batch["reward"][t_rows] = torch.from_numpy(reward.astype(np.float32))
    batch["done"] = batch["done"].clone()
    batch["done"][t_rows] = torch.from_numpy(done.astype(np.float32))
    return batch


def _future(buffer: ReplayBuffer, positions: np.ndarray, rng: np.random.Generator, ratio: float,
            horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows picked for hindsight and the ring positions of their future transitions."""
    d = buffer.data
    remaining = d["remaining"][positions]
    rows = np.nonzero((rng.random(len(positions)) < ratio) & (remaining >= 0))[0]
    cur = positions[rows].copy()
    if rows.size:
        hops = rng.integers(0, np.minimum(remaining[rows], horizon) + 1)
        for h in range(int(hops.max())):
            step = hops > h
            cur[step] = d["next"][cur[step]] % buffer.capacity
    return rows, cur


def relabel_high(buffer: HighBuffer, positions: np.ndarray, batch: dict[str, torch.Tensor],
                 rng: np.random.Generator, *, ratio: float, task: TaskSpec, mode: str, low: ReplayBuffer,
                 shaping: float = 0.0, measure: Measure | None = None) -> dict[str, torch.Tensor]:
    """Hindsight for the high level: replay a share ``ratio`` of sampled transitions toward a final
    goal the robot reached later in the episode (``r^h``, the goal shaping and termination
    recomputed). Under the high reward ``mode`` 'paper' and 'progress' the kappa-weighted low
    rewards do not depend on the final goal and are kept; under 'extrinsic' they are the progress
    toward it, recomputed step by step over the segment (read back from ``low``) toward the new
    goal, distances by ``measure`` (default Euclidean)."""
    rows, cur = _future(buffer, positions, rng, ratio, horizon=10**6)
    if rows.size == 0:
        return batch
    d = buffer.data
    picked = positions[rows]
    goal = d["next_state"][cur, HIGH_POSITION]
    reached_pos = d["next_state"][picked, HIGH_POSITION]
    collided = d["collided"][picked] > 0
    arrived = within_reach(np.hypot(*(reached_pos - goal).T), task) & ~collided
    start_pos = d["state"][picked, HIGH_POSITION]
    low_part = (_progress_toward(buffer, picked, goal, low, task, measure) if mode == "extrinsic"
                else d["low_part"][picked])
    reward = low_part + high_bonuses(collided, arrived, task) + goal_shapings(shaping, start_pos, reached_pos, goal, measure)
    t_rows = torch.from_numpy(rows)
    g = torch.from_numpy(goal.astype(np.float32))
    for name in ("state", "next_state"):
        batch[name] = batch[name].clone()
        batch[name][t_rows, HIGH_GOAL] = g
    batch["reward"] = batch["reward"].clone()
    batch["reward"][t_rows] = torch.from_numpy(reward.astype(np.float32))
    batch["done"] = batch["done"].clone()
    batch["done"][t_rows] = torch.from_numpy((collided | arrived).astype(np.float32))
    return batch


def _progress_toward(buffer: HighBuffer, positions: np.ndarray, goal: np.ndarray, low: ReplayBuffer,
                     task: TaskSpec, measure: Measure | None) -> np.ndarray:
    """The extrinsic low part of R^h of each segment at ``positions`` toward its ``goal`` (B, 2):
    kappa times the summed progress rewards of the segment's steps."""
    seg, lengths = buffer.data["seg"][positions], buffer.data["seg_len"][positions]
    steps = seg[np.arange(seg.shape[1])[None, :] < lengths[:, None]]          # the segments' low rows, in order
    p0 = low.data["pose"][steps, :2].astype(np.float64)
    p1 = low.data["next_pose"][steps, :2].astype(np.float64)
    g = np.repeat(goal.astype(np.float64), lengths, axis=0)
    to_goal = measure or euclidean
    no = np.zeros(len(steps), dtype=bool)
    rewards = segment_step_rewards("extrinsic", np.zeros(len(steps)), arrived=no, collided=no,
                                   goal_distances=(to_goal(p0, g), to_goal(p1, g)), spec=task)
    sums = np.bincount(np.repeat(np.arange(len(positions)), lengths), weights=rewards, minlength=len(positions))
    return weighted_low(sums, task)


@dataclass(frozen=True)
class HighTransition:
    """A high-level transition ready for :meth:`trainer.learning.buffers.HighBuffer.add_transition`."""

    low_indices: list[int]
    fields: dict[str, Any]


def hindsight_windows(buffer: ReplayBuffer, episode: list[int], *, window: int, stride: int, task: TaskSpec,
                      spec: ObservationSpec, mode: str, shaping: float,
                      measure: Measure | None = None) -> list[HighTransition]:
    """High-level transitions for windows of ``window`` steps every ``stride`` steps of a finished
    episode (its low-level indices, in order), each with the position reached at its end as the
    subgoal, which its last step reaches by construction. Its R^h is the live formula under the
    high reward ``mode`` (R^l toward that subgoal, or the progress toward the final goal), plus
    the goal shaping (distances to the final goal by ``measure``, default Euclidean); none if the
    episode's first step was overwritten."""
    to_goal = measure or euclidean
    d = buffer.data
    idx = np.asarray(episode, dtype=np.int64)
    if idx.size == 0 or not buffer.resident(idx[0]):
        return []
    pos = idx % buffer.capacity
    goal = d["obs"][pos[0], spec.goal_columns].astype(np.float64)
    out = []
    for start in range(0, len(pos), stride):
        rows = pos[start:start + window]
        p0, p1 = d["pose"][rows, :2].astype(np.float64), d["next_pose"][rows, :2].astype(np.float64)
        subgoal = p1[-1]
        ends_episode = rows[-1] == pos[-1]
        collided = np.zeros(len(rows), bool)
        collided[-1] = ends_episode and d["collided"][rows[-1]] > 0
        arrived = np.zeros(len(rows), bool)
        arrived[-1] = not collided[-1]
        r_low = progress_rewards(np.hypot(*(p0 - subgoal).T), np.hypot(*(p1 - subgoal).T),
                                 collided=collided, arrived=arrived, spec=task)
        steps = segment_step_rewards(mode, r_low, arrived=arrived, collided=collided,
                                     goal_distances=(to_goal(p0, goal), to_goal(p1, goal)), spec=task)
        hit = bool(collided[-1])
        reached_goal = bool(ends_episode and d["terminal"][rows[-1]] > 0 and not hit)
        state, next_state = high_state(tuple(p0[0]), tuple(goal)), high_state(tuple(p1[-1]), tuple(goal))
        reward = (float(high_rewards(steps.sum(), collided=np.bool_(hit), goal_reached=np.bool_(reached_goal),
                                     spec=task))
                  + goal_shaping(shaping, tuple(map(float, state[HIGH_POSITION])),
                                 tuple(map(float, next_state[HIGH_POSITION])), tuple(map(float, goal)), measure))
        out.append(HighTransition(list(idx[start:start + window]), dict(
            state=state, subgoal=subgoal.astype(np.float32), reward=reward, next_state=next_state,
            done=float(hit or reached_goal), low_part=float(weighted_low(float(steps.sum()), task)), collided=float(hit))))
    return out
