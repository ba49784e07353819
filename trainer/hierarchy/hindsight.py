"""Hindsight, optional improvements over the paper:

- :func:`relabel` (``learn.her_ratio``, Andrychowicz et al. 2017, https://arxiv.org/abs/1707.01495):
  a sampled low-level transition toward subgoal g is, with probability ``her_ratio``, replayed
  toward the position the robot actually reached a few steps later in the same episode (the
  "future" strategy, at most ``horizon`` steps ahead). Its reward, termination and the subgoal
  columns of its states (heading and distance) are recomputed with the live task's formulas
  (:mod:`hddpg.task`), so every step teaches the low level how to reach somewhere.
"""

from __future__ import annotations


import numpy as np
import torch

from hddpg.observation import ObservationSpec
from hddpg.task import TaskSpec, progress_rewards, within_reach
from trainer.learning.buffers import ReplayBuffer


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
    frame_goal = goal - d["offset"][positions[rows]]  # the actor's goal input, in the transition's low frame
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
    batch["goal"][t_rows] = torch.from_numpy(frame_goal.astype(np.float32))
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
