"""The in-process simulator: motion, lidar geometry, events, determinism, the MJCF files."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hddpg.config import load
from sim_bridge.config import SimConfig
from sim_bridge.maze import load_maze, maze_world
from sim_bridge.model import export_mjcf
from sim_bridge.simulator import COLLISION, GOAL, TIMEOUT, MazeSim, StartPoseError

LIDAR_OFFSET = -0.064
WALL_HALF = 0.05


@pytest.fixture(scope="module")
def maze():
    return load_maze("paper")


@pytest.fixture()
def sim(maze):
    return MazeSim(maze)


def test_forward_moves_v_times_control_period_per_step(sim):
    v = 0.2
    xs = [sim.pose().x]
    for _ in range(8):
        xs.append(sim.step(v, 0.0).pose.x)
    steps = np.diff(xs)
    assert steps[0] == pytest.approx(v * 0.2, abs=0.002)  # the servo's first few ms
    assert steps[1:] == pytest.approx(v * 0.2, abs=1e-4)
    assert sim.pose().y == pytest.approx(0.5, abs=1e-9)


def test_turning_moves_w_times_control_period_per_step(sim):
    yaws = [sim.pose().yaw]
    for _ in range(5):
        yaws.append(sim.step(0.0, 0.8).pose.yaw)
    assert np.diff(yaws)[1:] == pytest.approx(0.8 * 0.2, abs=1e-3)


def _lidar_origin(x: float, y: float, yaw: float) -> tuple[float, float]:
    return x + LIDAR_OFFSET * math.cos(yaw), y + LIDAR_OFFSET * math.sin(yaw)


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2])
def test_wall_ahead_shows_at_the_right_range_in_the_right_beam(sim, yaw):
    # The start room spans x in [-3, 2], y in [-1, 3]: east wall face at 1.95, north face at 2.95.
    sim.reset(goal=(-2.5, 2.5), start=(0.5, 0.5, yaw))
    r = sim.observe()
    ox, oy = _lidar_origin(0.5, 0.5, yaw)
    east, north = (2.0 - WALL_HALF) - ox, (3.0 - WALL_HALF) - oy
    if yaw == 0.0:
        expected = {0: east, 90: north}   # front sees east, left sees north
    else:
        expected = {0: north, 270: east}  # front sees north, right sees east
    for beam, distance in expected.items():
        assert r.ranges[beam] == pytest.approx(distance, abs=2e-3), beam
    assert len(r.ranges) == 360 and r.ranges.dtype == np.float32


def test_lidar_does_not_see_the_robot(sim):
    r = sim.observe()
    assert r.min_range > 1.0  # the nearest wall at the start is the pillar, 1.4 m away


def test_no_return_reads_inf(sim):
    r = sim.observe()
    finite = r.ranges[np.isfinite(r.ranges)]
    assert np.isinf(r.ranges).sum() > 5 and finite.max() <= 3.5  # through the north door: nothing in range


def test_collision_by_contact_ends_the_episode(sim):
    events = []
    for _ in range(60):
        r = sim.step(0.22, 0.0)
        events.append(r.event)
        if r.event:
            break
    assert r.event == COLLISION and r.cause == "contact"
    assert sim.done
    x_hit = sim.pose().x
    assert x_hit + 0.077 == pytest.approx(2.0 - WALL_HALF, abs=0.01)  # the chassis front at the wall face
    after = sim.step(0.22, 0.0)
    assert after.event is None and after.pose.x == pytest.approx(x_hit, abs=1e-3)


def test_collision_by_the_lidar_rule(maze):
    sim = MazeSim(maze, load(SimConfig, overrides=["task.collision_range=0.5"]))
    for _ in range(60):
        r = sim.step(0.22, 0.0)
        if r.event:
            break
    assert (r.event, r.cause) == (COLLISION, "lidar")
    assert r.min_range < 0.5


def test_goal_reached(sim):
    sim.reset(goal=(1.2, 0.5))
    for k in range(40):
        r = sim.step(0.2, 0.0)
        if r.event:
            break
    assert r.event == GOAL
    assert 1.2 - r.pose.x < 0.2 <= 1.2 - (r.pose.x - 0.04)


def test_timeout(sim):
    sim.reset(goal=(-2.5, 2.5), max_steps=3)
    assert [sim.step(0.0, 0.0).event for _ in range(3)] == [None, None, TIMEOUT]


def test_commands_are_clipped_to_the_hardware_limits(sim):
    sim.step(5.0, 0.0)
    assert sim.step(5.0, 0.0).v == pytest.approx(0.26, abs=1e-3)


def test_start_pose_into_a_wall_is_refused_and_changes_nothing(sim):
    sim.step(0.1, 0.0)
    before = sim.pose()
    with pytest.raises(StartPoseError, match="into a wall"):
        sim.reset(goal=(0.0, 0.0), start=(1.95, 0.5, 0.0))
    assert sim.pose() == before


def _trajectory(maze, seed: int) -> list[tuple]:
    cfg = load(SimConfig, overrides=["lidar.noise_std=0.01", "odom.xy_noise_std=0.005"])
    sim = MazeSim(maze, cfg)
    out = []
    sim.reset(goal=(-2.5, 2.5), seed=seed, jitter_xy=0.1, jitter_yaw=0.7)
    for k in range(120):
        r = sim.step(0.2, math.sin(0.1 * k))
        out.append((r.pose.x, r.pose.y, r.pose.yaw, r.v, r.w, r.ranges.tobytes(), r.event))
        if r.event:
            sim.reset(goal=(-2.5, 2.5), seed=seed + k, jitter_xy=0.1, jitter_yaw=0.7)
    return out


def test_same_seed_and_commands_give_the_same_trajectory_bit_for_bit(maze):
    a, b = _trajectory(maze, 7), _trajectory(maze, 7)
    assert a == b
    assert _trajectory(maze, 8) != a


def test_scene_loads_and_steps_without_mujoco_warnings(sim):
    for k in range(300):
        if sim.step(0.22, math.sin(k)).event:
            sim.reset(goal=(-2.5, 2.5))
    assert [int(w.number) for w in sim.data.warning] == [0] * len(sim.data.warning)


def test_exported_mjcf_opens_in_mujoco(tmp_path: Path, maze):
    scene = export_mjcf(maze_world(maze, SimConfig().walls.thickness), SimConfig(), tmp_path)
    model = mujoco.MjModel.from_xml_path(str(scene))
    assert model.nu == 3
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "lidar") >= 0
    assert (tmp_path / "turtlebot3_waffle.xml").is_file()
