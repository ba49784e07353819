"""Hindsight relabelling, low and high level, and HAC's hindsight windows, with exact
expectations on hand-built episodes (no bridge needed)."""

from __future__ import annotations

import math

import numpy as np
import torch

from hddpg.observation import ObservationSpec
from hddpg.task import TaskSpec, progress_reward
from trainer.learning.buffers import LOW_FIELDS, HighBuffer, ReplayBuffer, low_spec
from trainer.hierarchy.hindsight import EpisodeLinks, hindsight_windows, relabel, relabel_high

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


def _high_episode() -> tuple[HighBuffer, ReplayBuffer]:
    """Three segments of 4 steps: from x = 0 to 0.2, 0.4, 0.6, final goal far away."""
    low = _episode(12)
    high = HighBuffer(100, 4, 100)
    links = EpisodeLinks(1)
    for k in range(3):
        state = np.array([0.2 * k, 0.0, *GOAL], np.float32)
        next_state = np.array([0.2 * (k + 1), 0.0, *GOAL], np.float32)
        h = high.add_transition(low, list(range(4 * k, 4 * k + 4)), state=state, subgoal=next_state[:2],
                                reward=-5.0, next_state=next_state, done=0.0, low_part=-3.2, collided=0.0)
        links.append(0, h)
    links.close(0, high)
    return high, low


def test_high_relabelling_moves_the_final_goal_to_a_position_reached_later():
    high, low = _high_episode()
    pos = np.arange(3)
    fields = ("state", "reward", "next_state", "done")
    batch = relabel_high(high, pos, high.tensors(pos, fields), np.random.default_rng(1), ratio=1.0, task=TASK,
                         mode="paper", low=low)
    for row in range(3):
        goal = batch["state"][row, 2:4].numpy()
        assert torch.equal(batch["next_state"][row, 2:4], batch["state"][row, 2:4])
        reached_x = 0.2 * (row + 1)
        assert goal[1] == 0.0 and goal[0] >= reached_x - 1e-6  # reached at or after this segment
        arrived = abs(goal[0] - reached_x) < TASK.reach_radius
        want = -3.2 + (TASK.high_goal_reward if arrived else 0.0)
        assert batch["reward"][row].item() == np.float32(want)
        assert batch["done"][row].item() == float(arrived)


def test_high_relabelling_under_the_extrinsic_reward_recomputes_the_progress_toward_the_new_goal():
    """Under hierarchy.high_reward: extrinsic the low part of R^h is the progress toward the final
    goal, so a relabelled goal gets the segment's progress toward itself, not the stored -3.2."""
    high, low = _high_episode()
    pos = np.arange(3)
    fields = ("state", "reward", "next_state", "done")
    batch = relabel_high(high, pos, high.tensors(pos, fields), np.random.default_rng(1), ratio=1.0, task=TASK,
                         mode="extrinsic", low=low)
    toward = TASK.kappa * 4 * TASK.progress_gain * STEP  # 4 steps of 5 cm, each closer to the new goal
    for row in range(3):
        arrived = abs(batch["state"][row, 2].item() - 0.2 * (row + 1)) < TASK.reach_radius
        want = toward + (TASK.high_goal_reward if arrived else 0.0)
        assert math.isclose(batch["reward"][row].item(), want, rel_tol=1e-6)


def test_hindsight_windows_take_the_position_reached_as_the_subgoal():
    buffer = _episode(30)
    windows = hindsight_windows(buffer, list(range(30)), window=10, stride=5, task=TASK, spec=SPEC,
                                mode="extrinsic", shaping=0.0)
    assert [t.low_indices[0] for t in windows] == list(range(0, 30, 5))
    first = windows[0]
    assert first.low_indices == list(range(10))
    assert first.fields["subgoal"].tolist() == [np.float32(10 * STEP), 0.0]
    assert first.fields["state"].tolist() == [0.0, 0.0, *GOAL]
    # extrinsic: kappa times the progress toward the final goal, 20 * 5 cm per step
    assert math.isclose(first.fields["low_part"], TASK.kappa * 10 * TASK.progress_gain * STEP, rel_tol=1e-6)
    assert math.isclose(first.fields["reward"], first.fields["low_part"], rel_tol=1e-9) and first.fields["done"] == 0.0
    # the windows at the end are shorter: the episode has no more steps
    assert [len(t.low_indices) for t in windows[-2:]] == [10, 5]


def test_hindsight_windows_follow_the_high_reward_mode():
    buffer = _episode(30)
    kwargs = dict(window=10, stride=10, task=TASK, spec=SPEC, shaping=0.0)
    paper = hindsight_windows(buffer, list(range(30)), mode="paper", **kwargs)[0]
    progress = hindsight_windows(buffer, list(range(30)), mode="progress", **kwargs)[0]
    # R^l toward the window's end point: 9 steps of progress, then the last one reaches it (+100)
    want = TASK.kappa * (9 * TASK.progress_gain * STEP + TASK.reach_reward)
    assert math.isclose(paper.fields["low_part"], want, rel_tol=1e-6)
    assert math.isclose(progress.fields["low_part"], want - TASK.kappa * TASK.reach_reward, rel_tol=1e-6)


def test_a_window_ending_in_the_collision_carries_its_penalty_and_the_goal_its_reward():
    crashed = hindsight_windows(_episode(12, collide_at_end=True), list(range(12)), window=100, stride=100,
                                task=TASK, spec=SPEC, mode="extrinsic", shaping=0.0)[0]
    assert crashed.fields["done"] == 1.0 and crashed.fields["collided"] == 1.0
    assert math.isclose(crashed.fields["reward"], TASK.high_collision_reward + crashed.fields["low_part"], rel_tol=1e-9)
    arrived = hindsight_windows(_episode(12, reach_goal=True), list(range(12)), window=100, stride=100,
                                task=TASK, spec=SPEC, mode="extrinsic", shaping=0.0)[0]
    assert arrived.fields["done"] == 1.0 and arrived.fields["collided"] == 0.0
    assert math.isclose(arrived.fields["reward"], TASK.high_goal_reward + arrived.fields["low_part"], rel_tol=1e-9)
