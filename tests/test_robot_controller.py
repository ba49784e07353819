"""The server on a robot (issue 35), in process: still until told, goals in map or odom through
each map -> odom source, one policy step per control period whatever the scan rate, recoveries
and an abort that says why, ROS-typed e-stop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from conftest import REPO
from hddpg.messages import (GOAL_ABORTED, GOAL_CANCELED, GOAL_SUCCEEDED, FrameTransform, encode_goal, encode_odom,
                            encode_scan, encode_tf)
from policy_server.bundle import Bundle
from policy_server.config import LocalizeConfig, MapConfig, ServeConfig
from policy_server.controller import ABORTED, HOLD_STOPS, NO_GOAL, RECOVERING, NavigationController
from policy_server.server import parse_estop
from sim_bridge.config import SimConfig
from sim_bridge.maze import load_maze
from sim_bridge.visuals import map_message

MAZE_BUNDLE = REPO / "models" / "hddpg_maze"
ROBOT_FRONT = ServeConfig().robot.footprint[1]
S1_BUNDLE = REPO / "models" / "hddpg_s1"
MAP = map_message(load_maze("paper"), SimConfig().walls.thickness)


@pytest.fixture(scope="module")
def bundle():
    return Bundle.load(S1_BUNDLE)


def _scan(stamp_ns: int, value: float = 2.0):
    return encode_scan(stamp_ns, np.full(360, value, np.float32), angle_min=0.0, angle_increment=2 * math.pi / 360,
                       range_min=0.12, range_max=3.5, scan_time=0.2)


def feed(ctl: NavigationController, t: float, x: float = 0.5, y: float = 0.5, yaw: float = 0.0):
    """One odometry message and one scan at robot time ``t`` (s), arriving at ``t``."""
    ns = int(round(t * 1e9))
    ctl.on_odom_payload(encode_odom(ns, x, y, yaw, 0.0, 0.0), t)
    return ctl.on_scan_payload(_scan(ns), t)


def test_without_a_goal_it_stands_still_and_says_it_waits_for_one(bundle):
    ctl = NavigationController(bundle, ServeConfig())
    commands = [feed(ctl, 0.2 * k) for k in range(50)]
    stops = commands[:HOLD_STOPS]
    assert all((c.v, c.w) == (0.0, 0.0) for c in stops) and commands[HOLD_STOPS:] == [None] * (50 - HOLD_STOPS)
    status = ctl.status()
    assert status["state"] == NO_GOAL and "waiting for a goal" in status["reason"] and status["goal"] is None
    assert status["holding"] is True


@pytest.mark.parametrize("hz", [5.0, 11.0, 40.0])
def test_the_policy_steps_once_per_control_period_whatever_the_scan_rate(bundle, hz):
    ctl = NavigationController(bundle, ServeConfig(), goal=(-2.5, 2.5))
    scans = int(10 * hz)
    commands = [feed(ctl, k / hz) for k in range(scans)]
    assert abs(ctl.steps - 50) <= 1                       # 10 s of scans: 50 steps of 0.2 s
    assert ctl.scans == scans and all(c is not None for c in commands)  # every scan is answered (the held command)


def test_goals_in_other_frames_are_refused_with_the_reason(bundle):
    ctl = NavigationController(bundle, ServeConfig())
    ok, reason = ctl.on_goal_payload(encode_goal(0, 1.0, 0.5, frame_id="base_link"))
    assert not ok and "'base_link'" in reason and "['map', 'odom']" in reason
    ok, reason = ctl.on_goal_payload(encode_goal(0, 1.0, 0.5, frame_id="map"))
    assert not ok and "no map -> odom" in reason


def test_a_map_goal_through_tf_static(bundle):
    ctl = NavigationController(bundle, ServeConfig(localize=LocalizeConfig(mode="never")))
    ctl.on_tf_payload(encode_tf(0, [FrameTransform("map", "odom", 1.0, 0.0)]), 0.0, static=True)
    assert ctl.on_goal_payload(encode_goal(0, -2.5, 2.5, frame_id="map"))[0]
    assert ctl.goal == (-2.5, 2.5)
    assert ctl.on_goal_payload(encode_goal(0, -3.5, 2.5, frame_id="odom"))[0]
    assert ctl.goal == pytest.approx((-2.5, 2.5))          # odom goals are placed on the map
    feed(ctl, 0.0, x=-0.5)
    assert ctl.pose.x == pytest.approx(0.5) and ctl.status()["map_odom"]["source"] == "tf_static"


def test_a_map_goal_through_the_robots_tf_which_wins_over_the_localiser(bundle):
    ctl = NavigationController(bundle, ServeConfig())
    assert ctl.on_map_payload(MAP)[0]
    ctl.on_tf_payload(encode_tf(0, [FrameTransform("map", "odom", 0.0, 1.0)]), 0.0)
    assert ctl.on_goal_payload(encode_goal(0, -2.5, 2.5, frame_id="odom"))[0]
    assert ctl.goal == pytest.approx((-2.5, 3.5)) and not ctl.localizing
    assert ctl.status()["map_odom"]["source"] == "tf"


def test_a_map_goal_through_the_servers_localiser(bundle):
    ctl = NavigationController(bundle, ServeConfig())
    assert ctl.on_map_payload(MAP)[0]
    feed(ctl, 0.0)
    assert ctl.localizing and ctl.status()["map_odom"]["source"] == "localizer"
    ok, reason = ctl.on_goal_payload(encode_goal(0, -2.5, 2.5, frame_id="map"))
    assert ok and ctl.goal == (-2.5, 2.5), reason


def test_a_new_goal_cancels_the_one_executing_and_arrival_succeeds(bundle):
    ctl = NavigationController(bundle, ServeConfig(), goal=(-2.5, 2.5))
    assert ctl.set_goal(0.6, 0.5)[0]
    feed(ctl, 0.0)
    outcomes = [g.status for g in ctl.goals.goals]
    assert outcomes == [GOAL_CANCELED, GOAL_SUCCEEDED]


def test_a_robot_that_makes_no_progress_recovers_then_aborts_with_the_reason(bundle):
    ctl = NavigationController(bundle, ServeConfig(), goal=(-2.5, 2.5))
    states, t = [], 0.0
    while ctl.state != ABORTED and t < 600.0:
        feed(ctl, t)       # the odometry never moves: every recovery fails
        states.append(ctl.state)
        t += 0.2
    assert ctl.state == ABORTED
    assert RECOVERING in states
    record = ctl.goals.goals[-1]
    assert record.status == GOAL_ABORTED and "no progress" in record.reason and "5 recoveries" in record.reason
    status = ctl.status()
    assert status["recovery"]["used_on_goal"] == 5 and set(status["recovery"]["by_kind"]) == {
        "map_subgoal", "map_drive", "back_up", "spin", "replan"}
    assert (feed(ctl, t).v, feed(ctl, t + 0.2).w) == (0.0, 0.0)   # aborted: still, ready for the next goal
    assert not ctl.holding  # answered with stops: an evaluation's episode runs on to the sim's end
    assert ctl.set_goal(-2.5, 2.5)[0] and ctl.state != ABORTED


def test_a_back_up_recovery_reverses_and_a_spin_turns():
    bundle = Bundle.load(S1_BUNDLE)
    cfg = ServeConfig()
    cfg.recovery.behaviours = ["back_up", "spin"]
    ctl = NavigationController(bundle, cfg, goal=(-2.5, 2.5))
    seen, t = set(), 0.0
    while len(seen) < 2 and t < 200.0:
        cmd = feed(ctl, t)
        if ctl.state == RECOVERING:
            seen.add("back_up" if cmd.v < 0 and cmd.w == 0 else "spin" if cmd.v == 0 and cmd.w != 0 else "?")
        t += 0.2
    assert seen == {"back_up", "spin"}


def test_a_robot_the_monitor_holds_escapes_within_the_blocked_timeout(monkeypatch):
    """A policy that drives into the wall ahead: the monitor stops it; two seconds later the
    controller drives the way out the monitor finds (away from the wall), never into it."""
    from test_collision_monitor import wall_scan

    bundle = Bundle.load(S1_BUNDLE)
    monkeypatch.setattr(bundle, "low", lambda obs, target: np.array([[0.22, 0.0]], dtype=np.float32))
    ctl = NavigationController(bundle, ServeConfig(), goal=(4.5, 0.5))
    wall = wall_scan(ahead=ROBOT_FRONT + 0.03)
    commands = []
    for k in range(20):
        ns = int(k * 0.2e9)
        ctl.on_odom_payload(encode_odom(ns, 0.5, 0.5, 0.0, 0.0, 0.0), k * 0.2)
        cmd = ctl.on_scan_payload(encode_scan(ns, wall.ranges, angle_min=wall.angle_min,
                                              angle_increment=wall.angle_increment, range_min=wall.range_min,
                                              range_max=wall.range_max, scan_time=0.2), k * 0.2)
        commands.append((cmd.v, cmd.w, ctl.state))
    assert all(v <= 0.0 for v, _, _ in commands)                     # never toward the wall
    assert any(state == RECOVERING and (v < 0 or w != 0) for v, w, state in commands)
    assert ctl.status()["recovery"]["escapes"] >= 1
    assert ctl.recoveries.describe() == "held still: escape"   # the log says why, not "no progress"


def test_the_estop_takes_std_msgs_bool_cdr_built_by_rosbags():
    store = get_typestore(Stores.ROS2_HUMBLE)
    bool_type = store.types["std_msgs/msg/Bool"]
    latch = bytes(store.serialize_cdr(bool_type(data=True), "std_msgs/msg/Bool"))
    clear = bytes(store.serialize_cdr(bool_type(data=False), "std_msgs/msg/Bool"))
    assert parse_estop(latch) is True and parse_estop(clear) is False
    assert parse_estop(b"\x00\x01\x00\x00") is None          # a header without the bool: latches
    assert parse_estop(b"\x00\x01\x00\x00\x01\x00\x00\x00\x00") is None   # too long for a Bool


def test_a_goal_field_coming_late_does_not_count_as_lost_progress(bundle):
    """The server's geodesic field comes from its map worker after the goal: the distance it
    measures then jumps (straight -> along the map), which must not start a recovery."""
    ctl = NavigationController(bundle, ServeConfig(map=MapConfig(on_disagreement="ignore")), goal=(-2.5, 2.5))
    assert ctl.on_map_payload(MAP)[0]
    ctl.request_goal_field = lambda *args: None          # the worker's answer is late
    assert ctl.set_goal(-2.5, 4.5)[0]
    for k in range(40):
        feed(ctl, 0.2 * k, x=0.5, y=0.5 + 0.02 * k)       # progress, by the straight line
    ctl.install_goal_field(ctl.goals.current.number, ctl.map.geodesic_to(-2.5, 4.5))
    for k in range(40, 160):                              # on along the map's way, 0.05 m/s
        feed(ctl, 0.2 * k, x=0.5, y=1.3 + 0.01 * (k - 40))
    assert ctl.recoveries.total == 0


def test_a_map_drive_turns_to_the_maps_way_then_drives_it_without_the_policy(bundle, monkeypatch):
    """No progress with a map: the map_drive recovery turns in place toward where the map's shortest
    way leads, then drives there straight at map_drive_speed; the low level is not asked."""
    cfg = ServeConfig(map=MapConfig(on_disagreement="ignore"))
    cfg.recovery.behaviours, cfg.recovery.progress_timeout = ["map_drive"], 1.0
    ctl = NavigationController(bundle, cfg, goal=(-2.5, 2.5))
    assert ctl.on_map_payload(MAP)[0]
    ctl.request_goal_field = lambda *args: None
    assert ctl.set_goal(-2.5, 2.5)[0]
    ctl.install_goal_field(ctl.goals.current.number, ctl.map.geodesic_to(-2.5, 2.5))
    t = 0.0
    while ctl.recoveries.active is None and t < 30.0:
        feed(ctl, t, yaw=0.0)         # the robot never moves
        t += 0.2
    drive = ctl.recoveries.active
    assert drive is not None and drive.name == "map_drive"
    px, py, _ = drive.target
    bearing = math.atan2(py - 0.5, px - 0.5)
    assert math.dist((px, py), (0.5, 0.5)) > 0.3 and (px, py) == pytest.approx(
        ctl._map_subgoal(ctl.odom), abs=1e-9)
    monkeypatch.setattr(bundle, "low", None)   # the policy must not be asked while the drive leads
    turn = feed(ctl, t, yaw=0.0)
    assert turn.v == 0.0 and math.copysign(1.0, turn.w) == math.copysign(1.0, bearing)
    ahead = feed(ctl, t + 0.2, yaw=bearing)
    assert ahead.v == pytest.approx(cfg.recovery.map_drive_speed) and abs(ahead.w) < 1e-6
    assert ctl.state == RECOVERING and ctl.status()["recovery"]["by_kind"] == {"map_drive": 1}


def test_a_map_drive_without_a_map_asks_the_high_level_again(bundle):
    cfg = ServeConfig()
    cfg.recovery.behaviours, cfg.recovery.progress_timeout = ["map_drive"], 1.0
    ctl = NavigationController(bundle, cfg, goal=(-2.5, 2.5))
    t = 0.0
    while not ctl.recoveries.total and t < 30.0:
        feed(ctl, t)
        t += 0.2
    assert ctl.recoveries.by_kind == {"map_drive": 1} and ctl.recoveries.active is None
