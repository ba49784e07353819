"""Issue 36, the map rows: maps beyond the bounds refused (never a crash, never a long digest on
the safety path), goals checked against the map, and a map that disagrees with the scans."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import REPO
from driving import drive_episode
from hddpg.messages import decode_grid, encode_grid, encode_odom, encode_scan
from policy_server.bundle import Bundle
from policy_server.config import MapConfig, ServeConfig
from policy_server.controller import MAP_MISMATCH, RUNNING, NavigationController
from policy_server.map_digest import MapRefused, digest
from sim_bridge.config import SimConfig
from sim_bridge.maze import load_maze
from sim_bridge.simulator import MazeSim
from sim_bridge.visuals import map_message

BUNDLE = REPO / "models" / "hddpg_s1"
MAZE = load_maze("paper")
MAP = map_message(MAZE, SimConfig().walls.thickness)


@pytest.fixture(scope="module")
def bundle():
    return Bundle.load(BUNDLE)


def _grid(rows: int, cols: int, resolution: float, origin=(-5.1, -5.1), yaw: float = 0.0) -> bytes:
    cells = np.zeros((rows, cols), dtype=np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    return encode_grid(0, cells, resolution=resolution, origin=origin, yaw=yaw)


@pytest.mark.parametrize("payload, words", [
    (_grid(204, 204, 0.001), "map.min_resolution"),
    (_grid(204, 204, 1e-6), "map.min_resolution"),
    (_grid(3000, 3000, 0.05), "map.max_cells"),
    (_grid(204, 204, 0.05, origin=(math.nan, 0.0)), "not finite"),
    (_grid(204, 204, 0.05, origin=(math.inf, 0.0)), "not finite"),
    (_grid(204, 204, 0.05, yaw=0.5), "rotated maps"),
    (encode_grid(0, np.zeros((20, 20), np.int8), resolution=0.05, origin=(0, 0)), "no occupied cell"),
    (b"\x00\x01\x00\x00garbage", "nav_msgs/msg/OccupancyGrid"),
])
def test_maps_beyond_the_bounds_are_refused_with_the_reason_and_counted(bundle, payload, words):
    with pytest.raises(MapRefused, match=words.replace(".", r"\.")):
        digest(payload, ServeConfig())
    ctl = NavigationController(bundle, ServeConfig(), goal=(-2.5, 2.5))
    ok, reason = ctl.on_map_payload(payload)
    assert not ok and words in reason and ctl.dropped["map_refused"] == 1 and ctl.map is None


def test_the_largest_accepted_map_digests_with_an_exact_distance_field():
    cfg = ServeConfig()
    side = int(math.isqrt(cfg.map.max_cells))
    m = digest(_grid(side, side, 0.05, origin=(0.0, 0.0)), cfg)
    assert m.shape == (side, side)
    centre = m.distance_at(np.array([[side * 0.025, side * 0.025]]))[0]
    assert centre == pytest.approx(side * 0.025 - 0.05 - 0.025, abs=0.03)   # to the border wall's surface


@pytest.mark.parametrize("goal", [(2.0, 0.5), (2.0, 1.5), (3.0, 0.5)])
def test_a_goal_inside_a_wall_is_refused(bundle, goal):
    ctl = NavigationController(bundle, ServeConfig())
    assert ctl.on_map_payload(MAP)[0]
    ok, reason = ctl.set_goal(*goal)
    assert not ok and ("occupied" in reason or "from a wall" in reason) and ctl.goal is None


def test_a_goal_too_near_a_wall_or_unreachable_is_refused_or_moved_when_asked(bundle):
    ctl = NavigationController(bundle, ServeConfig())
    assert ctl.on_map_payload(MAP)[0]
    ok, reason = ctl.set_goal(1.88, 0.5)          # 0.08 m from the wall's surface at x = 1.95
    assert not ok and "nearer than map.clearance" in reason
    closed = np.zeros((100, 100), dtype=np.int8)
    closed[0, :] = closed[-1, :] = closed[:, 0] = closed[:, -1] = 100
    closed[:, 50] = 100                              # two rooms, no door
    room = encode_grid(0, closed, resolution=0.05, origin=(0.0, 0.0))
    ctl = NavigationController(bundle, ServeConfig())
    assert ctl.on_map_payload(room)[0]
    feed(ctl, 0.0, 1.0, 2.5)
    ok, reason = ctl.set_goal(4.0, 2.5)
    assert not ok and "not reachable" in reason
    moved = NavigationController(bundle, ServeConfig(map=MapConfig(goal_policy="nearest")))
    assert moved.on_map_payload(room)[0]
    feed(moved, 0.0, 1.0, 2.5)
    ok, reason = moved.set_goal(4.0, 2.5)
    assert ok and "moved from" in reason and moved.goal[0] < 2.5


def feed(ctl, t, x, y, yaw=0.0, ranges=None):
    ns = int(t * 1e9)
    ctl.on_odom_payload(encode_odom(ns, x, y, yaw, 0.0, 0.0), t)
    r = np.full(360, 2.0, np.float32) if ranges is None else ranges
    return ctl.on_scan_payload(encode_scan(ns, r, angle_min=0.0, angle_increment=2 * math.pi / 360,
                                           range_min=0.12, range_max=3.5, scan_time=0.2), t)


def _true_scans(n: int):
    sim = MazeSim(MAZE, SimConfig())
    sim.reset(goal=MAZE.scenario_goal(2), seed=0)
    r = sim.observe()
    out = []
    for _ in range(n):
        out.append((r.pose, r.ranges))
        r = sim.step(0.0, 0.3)
    return out


@pytest.mark.parametrize("change, agrees", [("none", True), ("x+1", False), ("y-1", False), ("mirrored", False),
                                            ("turned", False)])
def test_a_map_moved_mirrored_or_turned_is_caught_and_the_robot_stops(bundle, change, agrees):
    g = decode_grid(MAP)
    cells, (ox, oy) = g.cells, g.origin
    cells = {"mirrored": cells[:, ::-1], "turned": np.rot90(cells)}.get(change, cells)
    ox, oy = {"x+1": (ox + 1.0, oy), "y-1": (ox, oy - 1.0)}.get(change, (ox, oy))
    shifted = encode_grid(0, np.ascontiguousarray(cells), resolution=g.resolution, origin=(ox, oy))
    ctl = NavigationController(bundle, ServeConfig(), goal=(-2.5, 4.5))
    assert ctl.on_map_payload(shifted)[0] or not agrees
    states = []
    for k, (pose, ranges) in enumerate(_true_scans(40)):
        states.append(feed(ctl, 0.2 * k, pose.x, pose.y, pose.yaw, ranges).reason)
    assert (states[-1] != MAP_MISMATCH) == agrees
    if not agrees:
        assert ctl.status()["map"]["disagrees"] and ctl.status()["reason"].startswith("the scans disagree")
    else:
        assert states[-1] == RUNNING or states[-1] == "recovering"


@pytest.mark.parametrize("goal, words", [((2.0, 0.5), "inside a wall"), ((1.8, 0.5), "from a wall")])
def test_the_sims_reset_refuses_a_goal_in_or_beside_a_wall(goal, words):
    from sim_bridge.simulator import GoalPoseError

    sim = MazeSim(MAZE, SimConfig())
    before = sim.episode
    with pytest.raises(GoalPoseError, match=words):
        sim.reset(goal=goal, seed=0)
    assert sim.episode == before                      # the refused reset left the sim as it was
    sim.reset(goal=(1.5, 0.5), seed=0)                # an open goal is taken


def test_the_sims_reset_refuses_a_goal_no_way_leads_to():
    from hddpg.world import World
    from sim_bridge.simulator import GoalPoseError

    cells = np.zeros((100, 100), dtype=np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    cells[:, 50] = 100                                # two rooms, no door
    world = World(name="two_rooms", cells=cells, resolution=0.05, origin=(0.0, 0.0, 0.0), start=(1.0, 2.5, 0.0))
    sim = MazeSim(world, SimConfig())
    with pytest.raises(GoalPoseError, match="not reachable"):
        sim.reset(goal=(4.0, 2.5), seed=0)


def test_the_s1_bundle_drives_to_the_open_goal_beside_the_wall_without_touching_it(bundle):
    """The probe's row: the S1 bundle sent to (1.5, 0.5), 0.45 m from the wall at x = 2, collided;
    with the collision monitor it stops short of the wall or reaches the goal, never a contact."""
    sim = MazeSim(MAZE, SimConfig())
    ctl = NavigationController(bundle, ServeConfig(), goal=(1.5, 0.5))
    assert ctl.on_map_payload(MAP)[0]
    sim.reset(goal=(1.5, 0.5), seed=0, max_steps=300)
    assert drive_episode(ctl, sim).event != "collision"
