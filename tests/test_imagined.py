"""Imagined high-level transitions valued on the maze's map (hierarchy.imagined_subgoals)."""

from __future__ import annotations

import numpy as np
import pytest

from hddpg.errors import ConfigError
from hddpg.messages import Odom
from hddpg.observation import HIGH_GOAL, HIGH_POSITION, Beams, ObservationSpec
from hddpg.task import TaskSpec
from sim_bridge.maze import load_maze
from trainer.config import TrainConfig
from trainer.runtime.env import Frame
from trainer.worlds.geodesic import goal_distance
from trainer.algos.hddpg import HDDPGAgent
from trainer.hierarchy.imagined import CONTROL_PERIOD, FreePoints, imagine, straight_way
from trainer.hierarchy.line_of_sight import LineOfSight
from trainer.worlds.world_source import training_world

MAZE = load_maze("paper")
SPEC = TaskSpec()
GEODESIC = goal_distance("geodesic", training_world(TrainConfig()))


def test_the_straight_way_moves_at_most_the_top_speed_per_step():
    way = straight_way((0.0, 0.0), (0.75, 0.0), SPEC.v_max * CONTROL_PERIOD)
    assert way[0].tolist() == [0.0, 0.0] and way[-1].tolist() == [0.75, 0.0]
    assert np.diff(way[:, 0]).max() <= SPEC.v_max * CONTROL_PERIOD + 1e-12


def test_progress_along_the_maze_pays_and_a_turn_away_from_it_costs_every_step():
    s3 = MAZE.targets["S3"]
    toward = min((imagine((0.5, 0.5), (0.5 + dx, 0.5 + dy), s3, GEODESIC, SPEC)
                  for dx, dy in ((0.75, 0), (-0.75, 0), (0, 0.75), (0, -0.75))), key=lambda d: -d.reward)
    geo_gain = float(GEODESIC(np.array([[0.5, 0.5]]), np.array(s3))[0]
                     - GEODESIC(np.array([toward.subgoal]), np.array(s3))[0])
    assert toward.reward == pytest.approx(SPEC.kappa * SPEC.progress_gain * geo_gain, rel=1e-6)
    away = imagine((0.5, 0.5), (0.5, 1.25), (0.5, -3.5), GEODESIC, SPEC)     # straight away from a goal below
    steps = len(straight_way((0.5, 0.5), (0.5, 1.25), SPEC.v_max * CONTROL_PERIOD)) - 1
    assert away.reward == pytest.approx(SPEC.kappa * SPEC.regress_reward * steps)
    assert not toward.goal_reached and away.end == (0.5, 1.25)


def test_a_way_through_the_goal_ends_there_with_its_bonus():
    s1 = MAZE.targets["S1"]
    dream = imagine((s1[0] - 0.7, s1[1]), (s1[0] + 0.3, s1[1]), s1, GEODESIC, SPEC)
    assert dream.goal_reached and dream.reward > SPEC.high_goal_reward
    assert np.hypot(dream.end[0] - s1[0], dream.end[1] - s1[1]) < SPEC.reach_radius


def _agent(**hierarchy) -> HDDPGAgent:
    cfg = TrainConfig()
    cfg.learn.goal_distance = "geodesic"
    for key, value in {"subgoal_test": "line_of_sight", "high_reward": "extrinsic", **hierarchy}.items():
        setattr(cfg.hierarchy, key, value)
    return HDDPGAgent(cfg, 1, seed=0, workspace=MAZE.workspace.as_list())


def _frame(x: float, y: float, goal: tuple[float, float]) -> Frame:
    return Frame(beams=Beams(np.full(10, 1.0), 0, 0), odom=Odom(0, x, y, 0.0, 0.0, 0.0), prev_action=(0.0, 0.0),
                 goal=goal, spec=ObservationSpec())


def _one_segment(agent: HDDPGAgent, here: tuple[float, float], goal: tuple[float, float], monkeypatch) -> None:
    """One real segment from ``here``: the robot stands still until its subgoal times out."""
    monkeypatch.setattr(agent, "propose_subgoal", lambda *a, **k: (1.2, 0.5))
    f = _frame(*here, goal=goal)
    agent.start_episode(0, f)
    agent.act(0, f)
    for _ in range(SPEC.subgoal_steps):
        agent.observe(0, f, np.array([0.0, 0.0]), 0.0, f, False)


def test_each_segment_brings_its_imagined_subgoals_from_its_start(monkeypatch):
    agent = _agent(imagined_subgoals=6)
    here, goal = (0.5, 0.5), MAZE.targets["S3"]
    _one_segment(agent, here, goal, monkeypatch)
    h, n = agent.high_buffer.data, len(agent.high_buffer)
    assert n == 7 and h["seg_len"][0] == SPEC.subgoal_steps and (h["seg_len"][1:n] == 0).all()
    assert np.allclose(h["state"][1:n, HIGH_POSITION], here)
    for i in range(1, n):
        subgoal = tuple(h["subgoal"][i].tolist())
        if agent.sight.blocked(here, subgoal):   # stored as a blocked proposal: back to where it was made
            assert np.array_equal(h["next_state"][i], h["state"][i]) and h["reward"][i] < 0
        else:
            assert np.allclose(h["next_state"][i, HIGH_POSITION], subgoal, atol=1e-6)
            assert h["reward"][i] == pytest.approx(imagine(here, subgoal, goal, GEODESIC, SPEC).reward, rel=1e-5)
    assert agent.correction.subgoals(np.arange(1, n)).numpy() == pytest.approx(h["subgoal"][1:n])


def test_free_points_cover_the_maze_clear_of_its_walls():
    sight = LineOfSight(MAZE, 0.4)
    rng = np.random.default_rng(0)
    free = FreePoints(training_world(TrainConfig()), sight)
    points = [free.point(rng) for _ in range(3000)]
    assert all(MAZE.inside(*p) and sight.gap(p, p) >= 0.4 for p in points)
    cells = {MAZE.cell_of(*p) for p in points}
    assert len(cells) == MAZE.rows * MAZE.cols     # every cell of the paper maze holds free space


@pytest.mark.parametrize("key", ["imagined_anywhere", "imagined_goals"])
def test_each_segment_also_imagines_from_points_over_the_maze(key: str, monkeypatch):
    agent = _agent(**{key: 5})
    goal = MAZE.targets["S2"]
    _one_segment(agent, (0.5, 0.5), goal, monkeypatch)
    h, n = agent.high_buffer.data, len(agent.high_buffer)
    assert n == 6 and (h["seg_len"][1:n] == 0).all()
    starts, goals = h["state"][1:n, HIGH_POSITION], h["state"][1:n, HIGH_GOAL]
    assert len({tuple(p) for p in starts.tolist()}) == 5
    if key == "imagined_anywhere":     # toward the segment's own goal
        assert np.allclose(goals, goal)
    else:                              # toward goals drawn over the maze too
        assert len({tuple(g) for g in goals.tolist()}) == 5 and not np.allclose(goals, goal)
    clear = agent.sight.clearance
    assert all(agent.sight.gap(tuple(p), tuple(p)) >= clear for p in [*starts.tolist(), *goals.tolist()])
    for i in range(1, n):
        start, subgoal = tuple(h["state"][i, HIGH_POSITION].tolist()), tuple(h["subgoal"][i].tolist())
        assert np.hypot(subgoal[0] - start[0], subgoal[1] - start[1]) <= SPEC.subgoal_radius + 1e-5
        if not agent.sight.blocked(start, subgoal) and not np.array_equal(h["next_state"][i], h["state"][i]):
            assert np.allclose(h["next_state"][i, HIGH_GOAL], goals[i - 1])
            reward = imagine(start, subgoal, tuple(goals[i - 1].tolist()), GEODESIC, SPEC).reward
            assert h["reward"][i] == pytest.approx(reward, rel=1e-5)


@pytest.mark.parametrize("key", ["imagined_subgoals", "imagined_anywhere", "imagined_goals", "map_pretrain"])
def test_imagined_subgoals_need_the_map_and_the_extrinsic_reward(key: str):
    with pytest.raises(ConfigError, match=key):
        _agent(**{key: 4, "subgoal_test": "none"})
    with pytest.raises(ConfigError, match="extrinsic"):
        _agent(**{key: 4, "high_reward": "paper"})
