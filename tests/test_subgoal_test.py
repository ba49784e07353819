"""Subgoal testing against the maze's walls (hierarchy.subgoal_test: line_of_sight)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hddpg.messages import Odom
from hddpg.observation import Beams, ObservationSpec
from hddpg.sight import clear_subgoal
from hddpg.task import distance
from sim_bridge.maze import load_maze
from trainer.config import TrainConfig
from trainer.runtime.env import Frame
from trainer.algos.hddpg import HDDPGAgent
from trainer.hierarchy.line_of_sight import LineOfSight

MAZE = load_maze("paper")
SIGHT = LineOfSight(MAZE, clearance=0.25)


def _frame(x: float, y: float, goal: tuple[float, float] = (-2.5, 2.5)) -> Frame:
    return Frame(beams=Beams(np.full(10, 1.0), 0, 0), odom=Odom(0, x, y, 0.0, 0.0, 0.0), prev_action=(0.0, 0.0),
                 goal=goal, spec=ObservationSpec())


def test_a_way_through_a_wall_is_blocked_and_an_open_one_is_not():
    assert SIGHT.blocked((1.5, 0.5), (2.4, 0.5))          # the wall on x = 2 beside the start room
    assert not SIGHT.blocked((0.5, 0.5), (0.5, -0.4))     # an open boundary
    assert not SIGHT.blocked((0.5, 0.5), (1.2, 0.9))      # inside the start room


def test_a_robot_too_near_a_wall_may_leave_but_no_subgoal_lies_near_one():
    # 0.1 m from the wall on x = 2: leaving along it keeps the robot's own distance
    assert not SIGHT.blocked((1.9, 0.3), (1.5, 0.6))
    assert SIGHT.blocked((1.9, 0.3), (1.9, 0.6))           # a subgoal 0.1 m from the wall


def test_a_point_on_a_walls_line_beyond_its_end_is_judged_by_its_distance_from_the_walls():
    # (0.5, 0) lies on the line y = 0 of the wall from (-5, 0) to (-4, 0) and 1.1 m from every wall
    assert SIGHT.gap((0.5, 0.0), (0.5, 0.0)) == pytest.approx(math.hypot(1.0, 0.5))
    assert not SIGHT.blocked((0.5, 0.5), (0.5, 0.0))
    assert not SIGHT.blocked((0.5, 0.0), (1.0, 0.0))       # along that line, inside the start room
    assert SIGHT.blocked((1.5, 0.0), (2.5, 0.0))           # through the wall on x = 2, as before
    grid = np.array([(x, y) for x in np.arange(-4.5, 5.0, 0.5) for y in np.arange(-4.5, 5.0, 0.5)])
    for here in [(0.5, 0.5), (0.5, 0.0), (-2.5, 2.0), (3.0, 3.0)]:
        points = grid[np.hypot(*(grid - np.asarray(here)).T) < 1.3]
        assert SIGHT.blocked_many(here, points).tolist() == [SIGHT.blocked(here, tuple(p)) for p in points]


def test_clip_keeps_the_clear_part_of_the_way():
    clear = SIGHT.clip((0.5, 0.5), (1.5, 0.5))
    assert clear == pytest.approx((1.5, 0.5))
    cut = SIGHT.clip((1.2, 0.5), (2.2, 0.5))
    assert cut[0] == pytest.approx(2.0 - 0.25, abs=1e-3) and cut[1] == pytest.approx(0.5)
    assert not SIGHT.blocked((1.2, 0.5), cut)


def test_the_rule_for_many_points_at_once_is_the_rule_for_each():
    rng = np.random.default_rng(0)
    sight = LineOfSight(MAZE, clearance=0.4)
    for _ in range(100):
        here = tuple(rng.uniform(-4.9, 4.9, 2))
        points = np.asarray(here) + rng.uniform(-1.2, 1.2, (30, 2))
        assert sight.blocked_many(here, points).tolist() == [sight.blocked(here, tuple(p)) for p in points]


def _proposing(monkeypatch, test: str, at: tuple[float, float], proposal: tuple[float, float], *,
               explore: bool = True, goal: tuple[float, float] = (-2.5, 2.5), **hierarchy: str) -> HDDPGAgent:
    """An agent under ``hierarchy.subgoal_test = test`` (and the other ``hierarchy`` options
    given) whose high actor proposes ``proposal`` from ``at``, after its first subgoal was
    chosen there."""
    cfg = TrainConfig()
    cfg.hierarchy.subgoal_test = test
    for key, value in hierarchy.items():
        setattr(cfg.hierarchy, key, value)
    agent = HDDPGAgent(cfg, 1, seed=0, workspace=MAZE.workspace.as_list())
    monkeypatch.setattr(agent, "propose_subgoal", lambda *a, **k: proposal)
    f = _frame(*at, goal=goal)
    agent.start_episode(0, f)
    agent.act(0, f, explore=explore)
    return agent


@pytest.mark.parametrize("penalty, reward", [("share", -500.0 * 0.6), ("full", -500.0)])
def test_a_blocked_proposal_is_penalised_and_its_clear_part_followed(monkeypatch, penalty, reward):
    agent = _proposing(monkeypatch, "line_of_sight", (1.2, 0.5), (2.2, 0.5), blocked_subgoal_penalty=penalty)
    h = agent.high_buffer.data
    assert len(agent.high_buffer) == 1
    # 1 m toward the wall on x = 2, clear up to 0.4 m before it (the default clearance): 0.6 is blocked
    assert (h["seg_len"][0], h["done"][0]) == (0, 1.0) and h["reward"][0] == pytest.approx(reward, rel=1e-3)
    assert h["subgoal"][0].tolist() == pytest.approx([2.2, 0.5])
    followed = agent.subgoal(0)
    assert followed[0] == pytest.approx(1.6, abs=1e-3) and not SIGHT.blocked((1.2, 0.5), followed)
    assert agent.episode_stats(0)["subgoals_blocked"] == 1


def test_a_proposal_with_too_short_a_clear_part_turns_to_the_nearest_clear_direction(monkeypatch):
    # 0.5 m from the wall on x = 2: the way toward it is clear for only 0.15 m
    agent = _proposing(monkeypatch, "line_of_sight", (1.5, 0.5), (2.5, 0.5))
    followed = agent.subgoal(0)
    sight = LineOfSight(MAZE, clearance=0.4)
    assert distance(1.5, 0.5, *followed) >= 0.4 and not sight.blocked((1.5, 0.5), followed)
    assert clear_subgoal(sight, (1.5, 0.5), (2.5, 0.5), 0.4) == followed      # the shared rule
    turned = math.degrees(math.atan2(followed[1] - 0.5, followed[0] - 1.5))
    assert 15 <= abs(turned) <= 120                                            # turned away, not back


def test_a_clear_proposal_is_followed_as_it_is():
    assert clear_subgoal(SIGHT, (0.5, 0.5), (1.2, 0.9), 0.4) == (1.2, 0.9)


def test_blocked_proposals_keep_their_subgoal_through_the_correction_and_are_sampled(monkeypatch):
    agent = _proposing(monkeypatch, "line_of_sight", (1.2, 0.5), (2.2, 0.5))
    f = _frame(1.2, 0.5)
    for _ in range(100):  # the followed subgoal times out: a segment the correction relabels
        agent.observe(0, f, np.array([0.0, 0.0]), 0.0, f, False)
    agent.act(0, f)
    seg_len = agent.high_buffer.data["seg_len"][: len(agent.high_buffer)]
    assert seg_len.tolist() == [0, 100, 0]
    positions = agent.high_buffer.sample_resident(64, agent.low_buffer, np.random.default_rng(0))
    assert set(positions.tolist()) == {0, 1, 2}
    corrected = agent.correction.subgoals(np.array([0, 1, 2])).numpy()
    assert agent.relabelled == 1                                 # only the followed segment
    assert np.allclose(corrected[[0, 2]], [2.2, 0.5])


def test_without_the_option_every_proposal_is_followed(monkeypatch):
    agent = _proposing(monkeypatch, "none", (1.2, 0.5), (2.2, 0.5))
    assert agent.subgoal(0) == (2.2, 0.5) and len(agent.high_buffer) == 0
    assert "subgoals_blocked" not in agent.episode_stats(0)


def test_evaluation_follows_the_clear_part_without_storing_anything(monkeypatch):
    agent = _proposing(monkeypatch, "line_of_sight", (1.2, 0.5), (2.2, 0.5), explore=False)
    assert agent.subgoal(0)[0] == pytest.approx(1.6, abs=1e-3) and len(agent.high_buffer) == 0


def test_a_proposal_whose_way_passes_the_final_goal_leads_to_it_unpenalised(monkeypatch):
    # S2 lies 0.5 m from three walls: a proposal 0.9 m east of the robot overshoots it into the
    # clearance of the wall on x = -2, but its way passes the goal
    s2 = MAZE.targets["S2"]
    agent = _proposing(monkeypatch, "line_of_sight", (-3.0, 4.5), (-2.1, 4.52), goal=s2)
    assert agent.subgoal(0) == s2 and len(agent.high_buffer) == 0
    assert agent.episode_stats(0)["subgoals_blocked"] == 0
    sight = LineOfSight(MAZE, clearance=0.4)
    assert clear_subgoal(sight, (-3.0, 4.5), (-2.1, 4.52), 0.4, s2, 0.2) == s2        # the shared rule
    missing = clear_subgoal(sight, (-3.0, 4.5), (-2.4, 4.9), 0.4, s2, 0.2)           # passes 0.28 m wide
    assert missing != s2 and not sight.blocked((-3.0, 4.5), missing)
    assert clear_subgoal(sight, (-3.0, 4.5), (-2.1, 4.52), 0.4) != s2                 # no goal given


def test_a_blocked_proposal_may_bootstrap_from_the_state_it_was_made_in(monkeypatch):
    """A terminal -300 beats a future valued below it; bootstrapped, the proposal costs its
    penalty on top of what the state is worth."""
    agent = _proposing(monkeypatch, "line_of_sight", (1.2, 0.5), (2.2, 0.5), blocked_subgoal_bootstrap=True)
    h = agent.high_buffer.data
    assert (h["seg_len"][0], h["done"][0]) == (0, 0.0) and h["reward"][0] == pytest.approx(-300.0, rel=1e-3)
    assert np.array_equal(h["next_state"][0], h["state"][0])


def test_a_proposal_blocked_by_the_clearance_alone_snaps_to_the_nearest_clear_point(monkeypatch):
    # the corridor at y = 4..5 is 1 m wide: a subgoal 0.22 m above its centre line lies within the
    # 0.40 m clearance of the wall on y = 5, though its way crosses nothing
    here, proposal = (-4.5, 4.5), (-3.7, 4.72)
    sight = LineOfSight(MAZE, clearance=0.4)
    assert sight.blocked(here, proposal) and sight.gap(here, proposal) > 0.0
    agent = _proposing(monkeypatch, "line_of_sight", here, proposal, goal=(-2.5, 4.5), subgoal_snap=0.3)
    followed = agent.subgoal(0)
    assert not sight.blocked(here, followed) and math.dist(followed, proposal) <= 0.3 + 1e-9
    assert len(agent.high_buffer) == 0                                         # unpenalised
    stats = agent.episode_stats(0)
    assert (stats["subgoals_blocked"], stats["subgoals_snapped"]) == (0, 1)
    assert clear_subgoal(sight, here, proposal, 0.4, (-2.5, 4.5), 0.2, snap=0.3) == followed  # the shared rule
    plain = _proposing(monkeypatch, "line_of_sight", here, proposal, goal=(-2.5, 4.5))
    assert len(plain.high_buffer) == 1 and plain.episode_stats(0)["subgoals_blocked"] == 1
    assert "subgoals_snapped" not in plain.episode_stats(0)


def test_a_proposal_beyond_a_wall_is_too_far_from_any_clear_point_to_snap(monkeypatch):
    # 0.2 m past the wall on x = 2: the nearest clear point on this side is 0.6 m back
    agent = _proposing(monkeypatch, "line_of_sight", (1.2, 0.5), (2.2, 0.5), subgoal_snap=0.3)
    assert len(agent.high_buffer) == 1 and agent.episode_stats(0)["subgoals_blocked"] == 1
    assert agent.subgoal(0)[0] == pytest.approx(1.6, abs=1e-3)                 # its clear part, as before


def test_a_snap_never_lands_where_the_robot_already_is(monkeypatch):
    # 0.5 m toward the wall on x = 2, 0.2 m from it: the nearest clear points lie 0.3 m from the
    # robot, within the 0.4 m a subgoal must be away (they would count as reached at once)
    agent = _proposing(monkeypatch, "line_of_sight", (1.3, 0.5), (1.8, 0.5), subgoal_snap=0.3)
    assert distance(1.3, 0.5, *agent.subgoal(0)) >= 0.4
    assert agent.episode_stats(0)["subgoals_snapped"] == 0 and len(agent.high_buffer) == 1
