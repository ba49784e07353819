"""Issue 16, item 2: the shipped S1 bundle under 2 cm of odometry noise. The server decided the
arrival on one noisy pose and latched it: stopped just outside l_b in truth, the episode timed
out. With the arrival margin it drives on until its odometry puts it well inside l_b."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import REPO
from hddpg.config import load
from hddpg.messages import encode_odom, encode_scan
from policy_server.bundle import Bundle
from policy_server.config import ServeConfig
from policy_server.controller import GOAL_REACHED, RUNNING, NavigationController
from sim_bridge.config import SimConfig
from sim_bridge.maze import load_maze
from sim_bridge.simulator import MazeSim
from driving import drive_episode

BUNDLE = REPO / "models" / "hddpg_s1"


def _episodes(margin: float, n: int) -> list[str]:
    """``n`` seeded, jittered scenario-1 episodes of the real sim (2 cm odometry noise) driven by
    the server's controller in process, one scan and one odometry message per step."""
    maze = load_maze("paper")
    sim = MazeSim(maze, load(SimConfig, [], ["odom.xy_noise_std=0.02"]))
    bundle = Bundle.load(BUNDLE)
    goal = maze.scenario_goal(1)
    events = []
    for k in range(n):
        ctl = NavigationController(bundle, ServeConfig(arrival_margin=margin), goal=goal)
        sim.reset(goal=goal, seed=1 + k, jitter_xy=0.1, jitter_yaw=0.785)
        events.append(drive_episode(ctl, sim).event)
    return events


def test_two_centimetres_of_odometry_noise_no_longer_stop_the_robot_short_of_the_goal():
    assert _episodes(ServeConfig().arrival_margin, 12) == ["goal"] * 12
    assert "timeout" in _episodes(0.0, 12)  # the old rule: a stop outside l_b in truth


@pytest.mark.parametrize("distance,state", [(0.18, RUNNING), (0.14, GOAL_REACHED)])
def test_the_server_stops_only_inside_the_arrival_radius(distance, state):
    bundle = Bundle.load(BUNDLE)
    goal = (-2.5, 2.5)
    ctl = NavigationController(bundle, ServeConfig(), goal=goal)
    assert ctl.arrival_radius == pytest.approx(bundle.task.reach_radius - 0.05)
    x, y = goal[0] + distance, goal[1]
    ctl.on_odom_payload(encode_odom(1, x, y, math.pi, 0.0, 0.0), 0.0)
    ctl.on_scan_payload(encode_scan(2, np.full(360, 3.0, dtype=np.float32), angle_min=0.0,
                                    angle_increment=2 * math.pi / 360, range_min=0.12, range_max=3.5,
                                    scan_time=0.2), 0.01)
    assert ctl.state == state
