"""Anywhere in the maze: seeded start/goal draws over the free cells, training on them (on a maze
of the user's own), and ``hddpg evaluate --pairs`` of a served bundle."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from serving import BUNDLE
from sim_bridge.maze import load_maze, maze_world, parse_maze
from test_maze import SMALL  # a maze of one's own: two by two cells
from trainer.runtime.checkpoint import read_episodes
from trainer.worlds.episode_draw import MazeDraw


def test_draws_are_seeded_reachable_and_within_the_cell_limit():
    maze = load_maze("paper")
    draw = MazeDraw(maze)
    assert len(draw.cells) == 92  # the paper maze's cells reachable from its start (8 are walled in)
    pairs = [draw.draw(seed) for seed in range(200)]
    assert pairs[:20] == [draw.draw(seed) for seed in range(20)]  # the same seed, the same pair
    starts = {tuple(p["start"][:2]) for p in pairs}
    assert len(starts) > 60 and len({tuple(p["goal"]) for p in pairs}) > 60
    for p in pairs:
        start, goal = maze.cell_of(*p["start"][:2]), maze.cell_of(*p["goal"])
        assert start != goal and -math.pi <= p["start"][2] <= math.pi
        assert tuple(p["start"][:2]) == maze.cell_center(*start)  # at cell centres, off the walls
    near = MazeDraw(maze, max_cells=2)
    for seed in range(100):
        p = near.draw(seed)
        start, goal = maze.cell_of(*p["start"][:2]), maze.cell_of(*p["goal"])
        assert 1 <= near.moves(start)[goal] <= 2


@pytest.mark.parametrize("algo", ["hddpg", "ddpg", "d4pg"])
def test_training_anywhere_on_a_maze_of_ones_own(tmp_path: Path, algo: str):
    """anywhere.enabled draws starts and goals over a small maze of one's own, for HDDPG and the
    baselines alike."""
    maze_file = tmp_path / "own.yaml"
    maze_file.write_text(SMALL)
    maze = parse_maze(SMALL)
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "hddpg", "train", "--algo", algo, "--episodes", "6",
                        "--max-steps", "40", "--set", f"bridge.maze={maze_file}", "--set", "anywhere.enabled=true",
                        "--set", "learn.batch_size=16", "--out", str(out), "--quiet", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    episodes = read_episodes(out / "trial_0" / "episodes.jsonl")
    assert len(episodes) == 6 and json.loads(r.stdout.splitlines()[-1])["trials"][0]["updates"] > 0
    pairs = {(tuple(e["start"][:2]), tuple(e["goal"])) for e in episodes}
    assert len(pairs) > 2  # not the scenario's one start and goal
    for e in episodes:
        assert maze.cell_of(*e["start"][:2]) != maze.cell_of(*e["goal"])
        assert all(0.0 < v < 2.0 for v in (*e["start"][:2], *e["goal"]))


def _evaluate_bundle(*args: str) -> dict:
    """``hddpg evaluate --bundle`` of the shipped bundle with ``args``; its JSON result."""
    r = subprocess.run([sys.executable, "-m", "hddpg", "evaluate", "--bundle", str(BUNDLE), *args, "--quiet", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout)


def test_evaluate_pairs_of_a_served_bundle_with_a_picture(tmp_path: Path):
    plot = tmp_path / "pairs.png"
    result = _evaluate_bundle("--pairs", "3", "--seed", "4", "--max-steps", "60", "--plot", str(plot))
    assert result["pairs"] == result["episodes"] == 3 and "scenario" not in result
    assert result["collisions"] + result["timeouts"] + round(result["eval_sr"] * 3) == 3
    assert plot.stat().st_size > 10_000


def test_evaluate_pairs_within_a_number_of_cell_moves():
    result = _evaluate_bundle("--pairs", "2", "--pair-cells", "2", "--seed", "4", "--max-steps", "30")
    assert result["pairs"] == 2 and result["pair_cells"] == 2
    r = subprocess.run([sys.executable, "-m", "hddpg", "evaluate", "--bundle", str(BUNDLE), "--pair-cells", "2"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--pair-cells bounds the pairs of --pairs N" in r.stderr


def test_a_reset_without_a_goal_ends_only_on_collision_or_time_out():
    from sim_bridge.reset import ResetError, parse_reset

    maze = maze_world(load_maze("paper"), 0.1)
    req = parse_reset(b'{"goal": null, "max_steps": 3000}', maze, 1)
    assert req.goal is None and req.max_steps == 3000 and req.scenario is None
    with pytest.raises(ResetError, match=r"'goal' must be \[x, y\] or null, got 'S2'"):
        parse_reset(b'{"goal": "S2"}', maze, 1)


def test_a_tour_sends_goal_after_goal_to_one_running_server(tmp_path: Path):
    plot = tmp_path / "tour.png"
    result = _evaluate_bundle("--tour", "3", "--seed", "2", "--max-steps", "40", "--plot", str(plot))
    assert result["tour"] == 3 and len(result["goals"]) == 3
    assert sum(result[k] for k in ("reached", "stopped_short", "aborted", "collision", "no_outcome", "not_tried")) == 3
    maze = load_maze("paper")
    assert MazeDraw(maze).tour(2, 3, maze.start[:2]) == [tuple(g["goal"]) for g in result["goals"]]
    # 40 steps (8 m at most) per goal: each goal tried ended within them, reached or without an outcome
    tried = [g for g in result["goals"] if g["outcome"] != "not_tried"]
    assert tried and all(0 < g["steps"] <= 40 for g in tried)
    assert plot.stat().st_size > 10_000
