"""Issue 16: the policy server corrects the odometry's drift against the map (``localize``).

Wheel slip hides part of the motion from the odometry, and a server that stops where its odometry
says it arrived stops short of the goal. Matching each scan against the maze's map keeps the
pose the server uses within a few centimetres of the truth."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cli_run import hddpg, one_line_error
from conftest import REPO
from hddpg.config import load
from hddpg.messages import FrameTransform, encode_tf, encode_grid, encode_odom, encode_scan
from policy_server.bundle import Bundle
from policy_server.config import LocalizeConfig, ServeConfig
from policy_server.controller import NO_MAP, RUNNING, NavigationController
from sim_bridge.config import SimConfig
from sim_bridge.maze import load_maze
from sim_bridge.simulator import MazeSim
from sim_bridge.visuals import map_message

BUNDLE = REPO / "models" / "hddpg_s1"
PRESET = REPO / "sim_bridge" / "configs" / "realistic.yaml"
SLIPPERY = ["base.slip_std=0.06"]  # three times the preset's: ~5 % of the motion hidden from the odometry


def _drive(localize: bool, seed: int) -> tuple[str | None, list[float], list[float]]:
    """One jittered scenario-1 episode of the real sim under the preset with a slippery base,
    driven by the server's controller in process; the episode's event and, per step, how far the
    odometry and the controller's pose are from the true pose."""
    maze = load_maze("paper")
    config = load(SimConfig, [PRESET], SLIPPERY)
    sim = MazeSim(maze, config)
    goal = maze.scenario_goal(1)
    ctl = NavigationController(Bundle.load(BUNDLE), ServeConfig(localize=LocalizeConfig(mode="always" if localize else "never")), goal=goal)
    if localize:
        assert ctl.on_map_payload(map_message(maze, config.walls.thickness))[0]
    sim.reset(goal=goal, seed=seed, max_steps=400, jitter_xy=0.1, jitter_yaw=0.785)
    r, t, odom_err, pose_err = sim.observe(), 0.0, [], []
    while r.event is None:
        t += 0.2
        ctl.on_odom_payload(encode_odom(r.time_ns, r.pose.x, r.pose.y, r.pose.yaw, r.v, r.w), t)
        cmd = ctl.on_scan_payload(encode_scan(r.time_ns, r.ranges, **r.scan_fields), t)
        truth = sim.pose()
        odom_err.append(math.hypot(r.pose.x - truth.x, r.pose.y - truth.y))
        pose_err.append(math.hypot(ctl.pose.x - truth.x, ctl.pose.y - truth.y))
        r = sim.step(cmd.v, cmd.w)
    return r.event, odom_err, pose_err


@pytest.mark.parametrize("seed", [1, 2])
def test_the_localised_pose_stays_with_the_truth_where_the_odometry_drifts_away(seed):
    event, odom_err, pose_err = _drive(True, seed)
    assert max(odom_err) > 0.08  # the slip is real: the odometry ends up more than 8 cm off
    assert max(pose_err) < 0.03
    assert event == "goal"


def test_without_localisation_the_slipping_robot_stops_short_of_the_goal():
    event, odom_err, pose_err = _drive(False, 1)
    assert pose_err == odom_err and event == "timeout"


def _scan(ctl: NavigationController, stamp: int, now: float):
    ctl.on_odom_payload(encode_odom(stamp, 0.0, 0.0, 0.0, 0.0, 0.0), now)
    return ctl.on_scan_payload(encode_scan(stamp, np.full(360, 1.0, dtype=np.float32), angle_min=0.0,
                                           angle_increment=2 * math.pi / 360, range_min=0.12, range_max=3.5,
                                           scan_time=0.2), now)


def test_with_localisation_on_the_robot_waits_for_the_map_and_refuses_a_bad_one():
    ctl = NavigationController(Bundle.load(BUNDLE), ServeConfig(localize=LocalizeConfig(mode="always")),
                               goal=(-2.5, 2.5))
    cmd = _scan(ctl, 1, 0.0)
    assert ctl.state == NO_MAP and (cmd.v, cmd.w) == (0.0, 0.0)
    assert ctl.status()["localization"] == {"map": False, "active": False}
    ok, reason = ctl.on_map_payload(b"\x00\x01\x00\x00garbage")
    assert not ok and "map refused" in reason and ctl.dropped["map_refused"] == 1
    empty = encode_grid(0, np.zeros((20, 20), dtype=np.int8), resolution=0.05, origin=(-0.5, -0.5))
    ok, reason = ctl.on_map_payload(empty)
    assert not ok and "no occupied cell" in reason
    maze = load_maze("paper")
    assert ctl.on_map_payload(map_message(maze, SimConfig().walls.thickness))[0]
    _scan(ctl, 2, 0.1)
    assert ctl.state == RUNNING and ctl.status()["localization"]["map"] is True


def test_with_localisation_off_a_map_only_checks_goals():
    ctl = NavigationController(Bundle.load(BUNDLE), ServeConfig(localize=LocalizeConfig(mode="never")), goal=(-2.5, 2.5))
    ok, reason = ctl.on_map_payload(map_message(load_maze("paper"), SimConfig().walls.thickness))
    assert ok and "checking goals" in reason and "localising" not in reason and ctl.localizer is None
    _scan(ctl, 1, 0.0)
    assert ctl.state == RUNNING and ctl.status()["localization"] is None


def test_by_default_a_map_turns_the_localiser_on_unless_the_robot_localises_itself():
    ctl = NavigationController(Bundle.load(BUNDLE), ServeConfig(), goal=(-2.5, 2.5))
    _scan(ctl, 1, 0.0)
    assert ctl.state == RUNNING and not ctl.localizing  # no map: odometry alone, never a stop
    assert ctl.on_map_payload(map_message(load_maze("paper"), SimConfig().walls.thickness))[0]
    _scan(ctl, 2, 0.2)
    assert ctl.localizing and ctl.status()["map_odom"]["source"] == "localizer"
    amcl = encode_tf(3, [FrameTransform("map", "odom", 0.3, -0.2, 0.0, 0.1)])
    ctl.on_tf_payload(amcl, 0.3)
    _scan(ctl, 3, 0.4)
    assert not ctl.localizing and ctl.status()["map_odom"] == {"source": "tf", "transform": [0.3, -0.2, 0.1]}


def test_served_localisation_brings_the_slipping_robot_to_the_goal():
    """The bundle served by `hddpg serve --set localize.mode=always`, which fetches the latched
    map of the embedded sim over Zenoh."""
    args = ("evaluate", "--bundle", str(BUNDLE), "--episodes", "2", "--seed", "1", "--max-steps", "400",
            "--sim-config", str(PRESET), *(a for s in SLIPPERY for a in ("--set", s)), "--quiet", "--json")
    r = hddpg(*args, "--serve-set", "localize.mode=always", timeout=300)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["serve_set"] == ["localize.mode=always"]
    assert result["eval_sr"] == 1.0


def test_a_bad_server_key_fails_before_anything_starts():
    one_line_error(hddpg("evaluate", "--bundle", str(BUNDLE), "--serve-set", "localize.gain=7", timeout=60),
                   "localize.gain", "<= 1.0")
    one_line_error(hddpg("evaluate", "--checkpoint", "x.pt", "--serve-set", "localize.mode=always", timeout=60),
                   "--serve-set configures the servers of a served bundle")


def test_the_serve_bench_measures_the_localised_server_beside_the_plain_one():
    r = hddpg("bench", "serve", "--scans", "30", "--localize", "--json", timeout=300)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["scans"] == result["localized"]["scans"] == 30
    loc = result["localized"]["localization"]
    assert loc["map"] is True and loc["matches"] > 0 and loc["rejected"] == 0
    assert result["localized_latency_ratio_p50"] > 0
