"""Hindsight relabelling of low-level transitions, with exact expectations on hand-built
episodes (no bridge needed)."""

from __future__ import annotations


import numpy as np
import torch

from hddpg.observation import ObservationSpec
from hddpg.task import TaskSpec, progress_reward
from trainer.learning.buffers import LOW_FIELDS, ReplayBuffer, low_spec
from trainer.hierarchy.hindsight import EpisodeLinks, relabel

SPEC = ObservationSpec()
TASK = TaskSpec()
GOAL = (3.0, 0.0)
STEP = 0.05  # the robot drives +x by 5 cm per step, facing +x


def _episode(steps: int, *, collide_at_end: bool = False, reach_goal: bool = False,
             running: bool = False) -> ReplayBuffer:
    """A low buffer holding one straight episode toward subgoal (1, 1), closed unless ``running``."""
    buffer = ReplayBuffer(1000, low_spec(SPEC.low_dim))
    links = EpisodeLinks(1)
    for k in range(steps):
        last = k == steps - 1
        pose, next_pose = np.array([k * STEP, 0.0, 0.0]), np.array([(k + 1) * STEP, 0.0, 0.0])
        obs = np.zeros(SPEC.low_dim, np.float32)
        obs[SPEC.goal_columns] = GOAL
        collided = last and collide_at_end
        i = buffer.add(obs=obs, goal=(1.0, 1.0), action=(0.2, 0.0), reward=-8.0, next_obs=obs, done=0.0,
                       pose=pose, next_pose=next_pose, collided=float(collided),
                       terminal=float(last and (collide_at_end or reach_goal)), next=-1, remaining=-1)
        links.append(0, i)
    if not running:
        links.close(0, buffer)
    return buffer


def test_low_relabelling_recomputes_goal_columns_reward_and_done():
    buffer = _episode(20)
    pos = np.arange(20)
    batch = relabel(buffer, pos, buffer.tensors(pos, LOW_FIELDS), np.random.default_rng(0), ratio=1.0, horizon=5,
                    task=TASK, spec=SPEC)
    heading, dist = SPEC.column("subgoal_heading"), SPEC.column("subgoal_distance")
    for row in range(20):
        goal = batch["goal"][row].numpy().astype(np.float64)
        x0, x1 = (float(buffer.data[f][row, 0]) for f in ("pose", "next_pose"))
        # a position reached 0 to 5 steps later in the same episode, on the robot's line
        assert goal[1] == 0.0 and x1 - 1e-6 <= goal[0] <= min(x1 + 5 * STEP, 20 * STEP) + 1e-6
        d0, d1 = goal[0] - x0, goal[0] - x1
        assert batch["obs"][row, dist].item() == np.float32(d0)
        assert batch["next_obs"][row, dist].item() == np.float32(d1)
        assert batch["obs"][row, heading].item() == 0.0  # straight ahead
        arrived = d1 < TASK.reach_radius
        want = progress_reward(d0, d1, collided=False, arrived=arrived, spec=TASK)
        assert batch["reward"][row].item() == np.float32(want)
        assert batch["done"][row].item() == float(arrived)


def test_no_relabelling_at_ratio_zero_nor_of_a_running_episode():
    closed, running = _episode(10), _episode(10, running=True)
    pos = np.arange(10)
    for buffer, ratio in ((closed, 0.0), (running, 1.0)):
        before = buffer.tensors(pos, LOW_FIELDS)
        after = relabel(buffer, pos, dict(before), np.random.default_rng(0), ratio=ratio, horizon=5, task=TASK,
                        spec=SPEC)
        assert all(torch.equal(before[k], after[k]) for k in LOW_FIELDS)


def test_a_collision_stays_a_collision_whatever_the_hindsight_goal():
    buffer = _episode(6, collide_at_end=True)
    pos = np.array([5])
    batch = relabel(buffer, pos, buffer.tensors(pos, LOW_FIELDS), np.random.default_rng(0), ratio=1.0,
                    horizon=5, task=TASK, spec=SPEC)
    assert batch["reward"][0].item() == TASK.collision_reward and batch["done"][0].item() == 1.0
