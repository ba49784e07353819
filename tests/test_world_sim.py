"""The simulator on any world: thin walls and one-cell gaps stop the lidar and the robot, the map it
publishes is the file's grid, the generic check, drawn goals, and the seeded generator."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cdr_visual_types import OccupancyGrid, yaw
from conftest import connect
from hddpg import keys
from hddpg.world import FREE, OCCUPIED, UNKNOWN, World, load_map, load_world
from hddpg.zenoh_link import declare_latched_subscriber
from sim_bridge.free_space import FreeSpace
from sim_bridge.maze import maze_world, parse_maze
from sim_bridge.process import BridgeProcess
from sim_bridge.simulator import COLLISION, DRAW_GOAL, MazeSim
from sim_bridge.world_checks import world_checks
from sim_bridge.world_gen import generate
from waiting import wait_until

DATA = Path(__file__).parent / "data"
WALL_X = 1.0
"""The thin wall of :func:`_room` runs along x = 1.0 .. 1.05 m."""
START_X = 0.4


def _room(gap: bool = False) -> World:
    """A 3 x 2 m room of free cells in unknown space, a one-cell wall across it at x = 1 m, with a
    one-cell gap in that wall where the robot's forward beam crosses it when ``gap``."""
    cells = np.full((44, 64), UNKNOWN, dtype=np.int8)
    cells[2:-2, 2:-2] = FREE
    cells[2:-2, 22] = OCCUPIED  # x in [1.0, 1.05)
    if gap:
        cells[22, 22] = FREE  # y in [1.0, 1.05): the forward beam runs along y = 1.025
    return World("room", cells, 0.05, (-0.1, -0.1, 0.0), start=(START_X, 1.025, 0.0))


@pytest.mark.parametrize("gap", [False, True])
def test_a_one_cell_wall_stops_the_lidar_and_the_robot(gap: bool):
    sim = MazeSim(_room(gap))
    front = float(sim.observe().ranges[0])
    lidar_x = START_X - 0.064
    assert front == pytest.approx(WALL_X - lidar_x, abs=0.06)  # the wall, not the far side of the room
    for _ in range(100):
        r = sim.step(0.22, 0.0)
        if r.event:
            break
    assert r.event == COLLISION and r.cause == "contact"
    front_edge = r.pose.x - 0.064 + 0.1405
    assert front_edge < WALL_X + 0.02  # stopped at the wall, not through it


def test_the_published_grid_is_the_maps_own_and_the_walls_are_sealed():
    world = _room(gap=True)
    assert world.cells[22, 22] == FREE  # the map keeps its gap; only the geometry seals it
    sim = MazeSim(world)
    ranges = sim.observe().ranges
    assert np.isfinite(ranges).all()  # unknown space is a wall: the room is closed


def test_a_reset_without_a_goal_draws_a_reachable_one_from_its_seed():
    world = load_map(DATA / "maps" / "tb3_world.yaml").with_start((-2.0, -0.5, 0.0))
    sim = MazeSim(world)
    space = FreeSpace(world)
    goals = []
    for seed in (3, 3, 4):
        sim.reset(goal=DRAW_GOAL, seed=seed)
        goals.append(sim.goal)
    assert goals[0] == goals[1] != goals[2]
    for g in goals:
        assert space.reachable((-2.0, -0.5), g) and space.clearance_at(g) >= space.radius + space.margin
        assert math.dist(g, (-2.0, -0.5)) >= 1.0


@pytest.mark.parametrize("name", ["tb3_world", "nav2_depot"])
def test_the_real_worlds_pass_the_check(name: str):
    checks, passages = world_checks(load_world(DATA / "worlds" / f"{name}.yaml"))
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]
    assert not passages


def test_the_check_names_a_narrow_passage_and_an_unreachable_target():
    cells = np.full((40, 80), FREE, dtype=np.int8)
    cells[:, 38:42] = OCCUPIED
    cells[18:29, 38:42] = FREE  # a 0.55 m door: the robot (0.51 m) fits, the margin (0.61 m) does not
    world = World("two rooms", cells, 0.05, (0.0, 0.0, 0.0), start=(0.8, 1.0, 0.0),
                  targets={"east": (3.2, 1.0)})
    checks, passages = world_checks(world)
    assert all(c.ok for c in checks)
    assert len(passages) == 1 and passages[0].x == pytest.approx(2.0, abs=0.1)
    assert passages[0].y == pytest.approx(1.175, abs=0.1) and 0.51 <= passages[0].width < 0.61
    cells[18:29, 38:42] = OCCUPIED
    cells[20:26, 38:42] = FREE  # 0.3 m: too narrow for the robot
    checks, _ = world_checks(World("shut", cells, 0.05, (0.0, 0.0, 0.0), start=(0.8, 1.0, 0.0),
                                   targets={"east": (3.2, 1.0)}))
    assert [c.name for c in checks if not c.ok] == ["targets reachable from the start"]


def test_any_maze_passes_the_generic_check():
    maze = parse_maze("name: small\norigin: [0, 0]\nstart: {x: 0.5, y: 0.5}\ntargets: {A: [2.5, 0.5]}\n"
                      "layout: |\n  +--+--+--+\n  |        |\n  +--+--+--+\n")
    checks, _ = world_checks(maze_world(maze, 0.1))
    assert all(c.ok for c in checks)


@pytest.mark.parametrize("seed, kind", [(1, "maze"), (2, "rooms"), (3, "hall"), (11, "")])
def test_generated_worlds_are_seeded_and_pass_the_check(seed: int, kind: str):
    world = generate(seed, kind)
    again = generate(seed, kind)
    assert np.array_equal(world.cells, again.cells) and world.start == again.start
    assert world.targets == again.targets and len(world.targets) == 3
    other = generate(seed + 100, kind)
    assert world.start != other.start and world.targets != other.targets
    checks, _ = world_checks(world)
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]
    assert (world.cells == UNKNOWN).any()  # unknown space beyond the outer wall, as a SLAM map has


def test_check_and_show_from_the_command_line(tmp_path: Path):
    out = tmp_path / "w.png"
    r = subprocess.run([sys.executable, "-m", "hddpg", "sim", "--world", "random:5:rooms", "--check",
                        "--show", str(out), "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = [json.loads(line) for line in r.stdout.splitlines()]
    assert lines[0]["ok"] and lines[0]["world"] == "5:rooms" and out.stat().st_size > 10_000
    r = subprocess.run([sys.executable, "-m", "hddpg", "sim", "--map", str(DATA / "maps" / "tb3_world.yaml"),
                        "--start", "40,0,0", "--check"], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "--start 40.0,0.0 lies off world 'tb3_world'" in r.stderr


def test_the_sim_publishes_the_maps_own_grid_on_map():
    path = DATA / "maps" / "tb3_world.yaml"
    world = load_map(path)
    with BridgeProcess(world=str(path)) as bridge:
        session = connect(bridge.endpoint)
        got: dict[str, bytes] = {}
        sub = declare_latched_subscriber(session, keys.join("sim", "map"),
                                         lambda s: got.setdefault("map", s.payload.to_bytes()))
        try:
            wait_until(lambda: "map" in got, "the latched map")
            grid = OccupancyGrid.deserialize(got["map"])
            assert grid.header.frame_id == "map" and grid.info.resolution == pytest.approx(0.05)
            assert (grid.info.width, grid.info.height) == (384, 384)
            assert (grid.info.origin.position.x, grid.info.origin.position.y) == (-10.0, -10.0)
            assert yaw(grid.info.origin.orientation) == pytest.approx(0.0)
            assert np.array_equal(np.asarray(grid.data, dtype=np.int8), world.cells.ravel())
        finally:
            sub.undeclare()
            session.close()
