"""The controller's parts, each on its own (issue 35, item 6): control clock, frames, goal book and
diagnostics, progress checker, planner, local controller, safety layer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import REPO
from hddpg.messages import (DIAGNOSTIC_ERROR, DIAGNOSTIC_OK, DIAGNOSTIC_WARN, GOAL_ABORTED, GOAL_CANCELED,
                            GOAL_EXECUTING, GOAL_SUCCEEDED, FrameTransform, Odom, decode_goal_status,
                            encode_goal_status, encode_tf)
from hddpg.guard import Guard
from hddpg.observation import Beams
from policy_server.bundle import Bundle
from policy_server.config import RecoveryConfig, ServeConfig
from policy_server.control_clock import ControlClock
from policy_server.frames import MapOdomSources, inverse, point_to_map, to_map
from policy_server.local_controller import LocalController
from hddpg.low_frame import LowFrame
from policy_server.planner import SubgoalPlanner
from policy_server.recovery import ProgressChecker, open_side
from policy_server.safety import SafetyLayer
from policy_server.telemetry import GoalBook, diagnostics
from test_collision_monitor import wall_scan

BUNDLE = REPO / "models" / "hddpg_s1"


@pytest.fixture(scope="module")
def bundle():
    return Bundle.load(BUNDLE)


def test_the_clock_restarts_its_grid_after_a_pause_and_when_time_goes_back():
    clock = ControlClock(0.2)
    assert clock.tick(0.0) and not clock.tick(0.05) and clock.tick(0.2)
    assert clock.tick(5.0)                 # a pause: the grid starts again here
    assert not clock.tick(5.1) and clock.tick(5.2)
    assert clock.tick(1.0)                 # time went back (a restart)


def test_frames_compose_and_the_robots_tf_expires():
    t = (1.0, 2.0, math.pi / 2)
    odom = Odom(0, 1.0, 0.0, 0.0, 0.0, 0.0)
    placed = to_map(t, odom)
    assert (placed.x, placed.y, placed.yaw) == pytest.approx((1.0, 3.0, math.pi / 2))
    back = to_map(inverse(t), placed)
    assert (back.x, back.y, back.yaw) == pytest.approx((1.0, 0.0, 0.0), abs=1e-9)
    assert point_to_map(t, "map", 4.0, 5.0) == (4.0, 5.0)
    sources = MapOdomSources()
    sources.on_tf(encode_tf(0, [FrameTransform("odom", "base_footprint", 1, 1), FrameTransform("map", "odom", 1, 2)]),
                  10.0, static=False)
    assert sources.robot_localises(11.0) and not sources.robot_localises(12.5)
    sources.on_tf(b"\x00\x01\x00\x00junk", 13.0, static=False)
    assert sources.malformed == 1 and sources.static is None


def test_the_goal_book_says_what_became_of_each_goal_in_action_msgs_codes():
    book = GoalBook()
    first = book.accept(1.0, 2.0, "map", 5)
    assert book.current is first and first.status == GOAL_EXECUTING
    book.accept(3.0, 4.0, "odom", 6)
    assert first.status == GOAL_CANCELED
    book.finish(GOAL_SUCCEEDED)
    book.accept(5.0, 6.0, "map", 7)
    book.finish(GOAL_ABORTED, "no progress")
    states = decode_goal_status(encode_goal_status(book.states()))
    assert [s.status for s in states] == [GOAL_CANCELED, GOAL_SUCCEEDED, GOAL_ABORTED]
    assert len({s.goal_id for s in states}) == 3 and book.goals[-1].as_dict()["reason"] == "no progress"


@pytest.mark.parametrize("state, level", [("running", DIAGNOSTIC_OK), ("no_goal", DIAGNOSTIC_WARN),
                                          ("estop", DIAGNOSTIC_ERROR), ("aborted", DIAGNOSTIC_ERROR)])
def test_the_diagnostic_level_follows_the_state(state, level):
    d = diagnostics({"state": state, "reason": "why", "pose": [1, 2, 3]}, "policy")
    assert d.level == level and d.message == f"{state}: why" and dict(d.values)["pose"] == "[1, 2, 3]"


def test_progress_needs_less_near_the_goal():
    checker = ProgressChecker(RecoveryConfig(progress_timeout=10.0, min_progress=0.3), arrival_radius=0.15)
    assert not checker.stuck(5.0, 0.0)
    assert not checker.stuck(4.8, 9.0) and checker.stuck(4.8, 10.0)   # 0.2 m is not progress far away
    near = ProgressChecker(RecoveryConfig(progress_timeout=10.0, min_progress=0.3), arrival_radius=0.15)
    near.stuck(0.30, 0.0)
    assert not near.stuck(0.20, 9.0) and not near.stuck(0.20, 18.0)    # 10 cm is progress 0.3 m from the goal




def test_a_timeout_falls_on_the_same_scan_whatever_the_clocks_offset():
    """A lockstep sim's clock runs on across episodes; 15 s on the 0.2 s grid of scans must not
    round to 14.999... at some offsets (a served run would part from its repeat there)."""
    for k in range(500):
        start = k * 200_000_000
        checker = ProgressChecker(RecoveryConfig(progress_timeout=15.0, min_progress=0.3))
        checker.stuck(5.0, start * 1e-9)
        assert checker.stuck(5.0, (start + 15 * 10**9) * 1e-9), k
def test_open_side_points_away_from_the_wall():
    assert open_side(wall_scan(left=0.4, ahead=2.0)) == -1.0


def test_the_planner_proposes_at_start_and_keeps_an_imposed_subgoal(bundle):
    planner = SubgoalPlanner(bundle, bundle.workspace, snap=0.0)
    pose = Odom(0, 0.5, 0.5, 0.0, 0.0, 0.0)
    target, ran = planner.target(pose, (-2.5, 2.5), None)
    assert ran and math.dist(target, (0.5, 0.5)) <= bundle.task.subgoal_radius + 1e-6
    planner.impose((1.0, 0.5))
    assert planner.target(pose, (-2.5, 2.5), None) == ((1.0, 0.5), False)


def test_the_local_controller_remembers_what_was_sent(bundle):
    local = LocalController(bundle, LowFrame(ServeConfig().low_frame_span))
    beams = Beams(np.full(10, 2.0, np.float32), 0, 0)
    v, w = local.command(beams, Odom(0, 0.5, 0.5, 0.0, 0.0, 0.0), (1.0, 0.5), (-2.5, 2.5))
    assert 0.0 <= v <= 0.22 and -1.0 <= w <= 1.0
    local.sent(0.1, 0.2)
    assert local.prev_action == (0.1, 0.2)


def test_the_safety_layer_clamps_guards_and_monitors(bundle):
    layer = SafetyLayer(ServeConfig(max_v=0.2), bundle.task, Guard(stop=0.3, slow=0.6))
    layer.observe(wall_scan(ahead=3.0), 0.0)
    assert layer.policy_command(5.0, 9.0).v == pytest.approx(0.2) and layer.policy_command(-1.0, 0.0).v == 0.0
    assert layer.policy_command(math.nan, 0.0).v == 0.0
    layer.observe(wall_scan(ahead=0.2), 1.0)                # 0.264 m from the scanner: inside the guard's 0.3
    assert layer.policy_command(0.2, 0.0).v == 0.0 and layer.guard_caps >= 1
    assert layer.recovery_command(-0.1, 0.0).v == pytest.approx(-0.1)   # recoveries may reverse
    assert layer.fresh(1.0) is False                          # no odometry yet
