"""Training over any world (issue 38, item 4): the grid's geodesic, draws, curriculum, sight and
free points, each compared with the cell picture on the paper maze, and a short training on a map."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cli_run import hddpg
from hddpg.errors import ConfigError
from hddpg.world import World
from policy_server.subgoal_sight import GridSight
from trainer.config import TrainConfig
from trainer.worlds.curriculum import Curriculum
from trainer.worlds.anywhere_draw import anywhere_draw
from trainer.worlds.episode_draw import MazeDraw
from trainer.worlds.geodesic import MazeGeodesic
from trainer.worlds.grid_geodesic import GridGeodesic
from trainer.hierarchy.imagined import FreePoints
from trainer.hierarchy.line_of_sight import LineOfSight, world_sight
from trainer.worlds.world_draw import WorldDraw
from trainer.worlds.world_source import free_space_of, load_training_world

PAPER = load_training_world("paper", "")
GRID_PAPER = replace(PAPER, maze=None)
"""The paper maze as a bare grid: what any map gives the trainer."""
TB3 = "tests/data/worlds/tb3_world.yaml"


def _clear_points(rng: np.random.Generator, n: int, clearance: float = 0.3) -> np.ndarray:
    sight = LineOfSight(PAPER.maze, clearance)
    out: list[tuple[float, float]] = []
    while len(out) < n:
        p = (float(rng.uniform(-4.9, 4.9)), float(rng.uniform(-4.9, 4.9)))
        if sight.gap(p, p) >= clearance:
            out.append(p)
    return np.array(out)


def _box_world(cells: np.ndarray) -> World:
    return World("box", cells, 0.05, (0.0, 0.0, 0.0), start=(1.0, 1.0, 0.0))


def test_the_grid_geodesic_is_within_a_few_cm_of_the_maze_one():
    """Fast marching is within 2 cm of the straight line in the open; on the paper maze, within a
    few cm of the portal geodesic for most pairs: median 6 cm, 95 % within 4 % of the distance. The
    rest is fast marching's first-order error where a way wraps a wall's end (about 0.1 m a U-turn
    at 5 cm cells)."""
    rng = np.random.default_rng(0)
    open_cells = np.zeros((200, 200), dtype=np.int8)
    open_cells[[0, -1], :] = open_cells[:, [0, -1]] = 100
    p, g = rng.uniform(0.5, 9.5, (300, 2)), rng.uniform(0.5, 9.5, (300, 2))
    assert np.abs(GridGeodesic(_box_world(open_cells))(p, g) - np.hypot(*(p - g).T)).max() < 0.02
    p, g = _clear_points(rng, 300), _clear_points(rng, 300)
    grid, maze = GridGeodesic(GRID_PAPER)(p, g), MazeGeodesic(PAPER.maze)(p, g)
    error = np.abs(grid - maze)
    assert np.median(error) < 0.08
    assert np.percentile(error / np.maximum(maze, 0.5), 95) < 0.05
    assert error.max() < 0.6


def test_the_grid_geodesic_changes_continuously_step_by_step():
    """A step of 4.4 cm (0.22 m/s for 0.2 s) changes the distance by about its length, as the
    per-step progress reward needs (no cell steps)."""
    geodesic, sight = GridGeodesic(GRID_PAPER), LineOfSight(PAPER.maze, 0.3)
    rng = np.random.default_rng(3)
    ways = 0
    for a, b in zip(_clear_points(rng, 200), _clear_points(rng, 200)):
        if math.dist(a, b) < 1.0 or sight.blocked(tuple(a), tuple(b)):
            continue
        way = a + np.linspace(0.0, 1.0, int(math.dist(a, b) / 0.044) + 1)[:, None] * (b - a)
        steps = np.abs(np.diff(geodesic(way, np.array([-2.5, 2.5]))))
        assert steps.max() < 0.044 + 0.01
        ways += 1
    assert ways > 10


@pytest.mark.parametrize("gap, through", [(0.3, False), (0.8, True)])
def test_the_grid_geodesic_passes_a_gap_only_where_the_robot_fits(gap: float, through: bool):
    cells = np.zeros((120, 120), dtype=np.int8)
    cells[[0, -1], :] = cells[:, [0, -1]] = 100
    cells[59:61, :100] = 100                                # a 0.1 m wall at y = 3, open beyond x = 5
    cells[59:61, 60:60 + round(gap / 0.05)] = 0             # its gap, from x = 3
    length = float(GridGeodesic(_box_world(cells))(np.array([[3.2, 2.0]]), np.array([3.2, 4.0]))[0])
    assert (length < 2.2) == through
    assert length < 6.0                                     # around the wall's open end otherwise


def test_the_same_draws_are_reachable_in_both_pictures():
    """The grid's draws land in cells the maze's BFS reaches; the maze's pairs in the grid's
    passable region of the start."""
    maze = PAPER.maze
    reach = maze.bfs(maze.cell_of(*maze.start[:2]))
    grid_draw = WorldDraw(PAPER, max_distance=4.0)
    space = free_space_of(PAPER)
    home = space.component(PAPER.start[:2])
    for seed in range(200):
        pair = grid_draw.draw(seed)
        for point in (pair["start"][:2], pair["goal"]):
            assert reach[maze.cell_of(*point)] >= 0
        cell_pair = MazeDraw(maze).draw(seed)
        assert space.component(cell_pair["start"][:2]) == home == space.component(cell_pair["goal"])


def test_a_world_draws_starts_the_chassis_fits_at_and_no_evaluation_jitter_moves_them():
    """An evaluation's 0.1 m start jitter moved a drawn start into a wall (a run stopped on it)."""
    from sim_bridge.simulator import MazeSim

    world = load_training_world("paper", "random:3:hall")
    draw, sim = WorldDraw(world), MazeSim(world)
    for seed in range(300):
        fields = draw.draw(10_000 + seed)
        assert fields["jitter_xy"] == 0.0
        assert not sim._pose_touches_wall(*fields["start"])


def test_a_world_draw_keeps_its_bound_and_gives_steps_per_metre():
    world = load_training_world("paper", TB3)
    draw = WorldDraw(world, max_distance=2.0, steps_per_metre=60, max_steps=600)
    geodesic = draw.geodesic
    for seed in range(50):
        pair = draw.draw(seed)
        metres = float(geodesic(np.array([pair["start"][:2]]), np.array(pair["goal"]))[0])
        assert 1.0 - 0.1 <= metres <= 2.0 + 0.1              # the cells' centres keep the bound
        assert pair["max_steps"] == min(math.ceil(60 * (metres + 1.0)), 600)
    assert draw.draw(7) == draw.draw(7)
    assert len(draw.tour(1, 5, world.start[:2])) == 5


def test_the_metre_curriculum_grows_and_resumes_and_refuses_a_cell_state():
    world = load_training_world("paper", TB3)
    draw = WorldDraw(world, max_distance=2.0, step=1.0)
    cur = Curriculum(draw, threshold=0.5, window=2)
    assert cur.book(True) is False and cur.book(True) is True and cur.bound == 3.0
    again = Curriculum(WorldDraw(world, max_distance=2.0), threshold=0.5, window=2)
    again.load(cur.state())
    assert again.bound == 3.0 and cur.state()["metres"] == 3.0
    with pytest.raises(ConfigError, match="counts cells"):
        again.load({"cells": 4, "recent": []})
    draw.bound = cur.span - 0.5
    cur.book(True), cur.book(True)
    assert cur.bound == 0                                   # spanning the world: goals anywhere


def test_the_cell_keys_stay_on_a_maze_and_are_refused_on_a_map():
    cfg = TrainConfig()
    cfg.anywhere.enabled, cfg.anywhere.max_cells = True, 2
    assert isinstance(anywhere_draw(cfg), MazeDraw)          # the paper maze's configs and checkpoints
    cfg.anywhere.max_distance = 2.0
    with pytest.raises(ConfigError, match="counts cell moves"):
        anywhere_draw(cfg)
    cfg.anywhere.max_cells = 0
    assert isinstance(anywhere_draw(cfg), WorldDraw)         # metres on the maze too, when asked
    cfg.bridge.world = TB3
    assert isinstance(anywhere_draw(cfg), WorldDraw)


def test_grid_line_of_sight_agrees_with_the_maze_one():
    """The approach of tests/test_subgoal_filter.py: the sight the trainer takes on a bare grid
    (0.40 m from centre lines, 0.35 m from the surface) against the maze's segments; and its
    batched ways give what the server's GridSight gives one at a time."""
    grid, maze = world_sight(GRID_PAPER, 0.40), world_sight(PAPER, 0.40)
    assert isinstance(maze, LineOfSight) and isinstance(grid, GridSight)
    rng = np.random.default_rng(0)
    starts = _clear_points(rng, 400, 0.45)
    angles = rng.uniform(-math.pi, math.pi, len(starts))
    ends = starts + rng.uniform(0.5, 1.0, (len(starts), 1)) * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    same = [grid.blocked(tuple(a), tuple(b)) == maze.blocked(tuple(a), tuple(b)) for a, b in zip(starts, ends)]
    assert np.mean(same) > 0.95
    served = GridSight(free_space_of(GRID_PAPER), grid.clearance)  # type: ignore[arg-type]
    for a in starts[:20]:
        ring = a + rng.uniform(-1.0, 1.0, (40, 2))
        assert list(grid.blocked_many(tuple(a), ring)) == [served.blocked(tuple(a), tuple(b)) for b in ring]


def test_free_points_on_a_map_stay_in_the_reachable_region_and_goals_come_from_a_pool():
    world = load_training_world("paper", TB3)
    sight = world_sight(world, 0.40)
    free = FreePoints(world, sight, goal_pool=32)
    space, home = free_space_of(world), free_space_of(world).component(world.start[:2])
    rng = np.random.default_rng(0)
    points = [free.point(rng) for _ in range(300)]
    assert all(space.component(p) == home and not sight.blocked(p, p) for p in points)
    goals = {free.goal(rng) for _ in range(300)}
    assert len(goals) <= 32 and all(space.component(g) == home for g in goals)


def test_training_on_a_map_with_the_metre_curriculum_and_pair_evaluation(tmp_path: Path):
    out = tmp_path / "run"
    args = ["train", "--algo", "hddpg", "--config", "trainer/configs/improved.yaml", "--config",
            "trainer/configs/maze.yaml", "--config", "trainer/configs/far_target.yaml", "--config",
            "trainer/configs/world.yaml", "--set", f"bridge.world={TB3}", "--set", "hierarchy.subgoal_test=line_of_sight",
            "--set", "hierarchy.map_pretrain=4", "--set", "hierarchy.map_pretrain_transitions=200",
            "--set", "hierarchy.imagined_goals=2", "--set", "run.eval_every=2", "--set", "run.eval_episodes=1",
            "--set", "run.torch_threads=1", "--set", "run.max_steps=60", "--episodes", "2", "--out", str(out), "--quiet"]
    done = hddpg(*args, timeout=600)
    assert done.returncode == 0, done.stderr
    episodes = [json.loads(line) for line in (out / "trial_0" / "episodes.jsonl").read_text().splitlines()]
    assert len(episodes) == 2 and all(e["max_metres"] == 2.0 for e in episodes)
    evaluation = json.loads((out / "trial_0" / "evaluations.jsonl").read_text().splitlines()[0])
    assert evaluation["task"] == "pairs" and evaluation["episodes"] == 1
