"""Means for the far targets and the maze-wide policy: the geodesic goal distance the training
rewards may measure (``learn.goal_distance``) and the growing cell curriculum
(``anywhere.grow``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from hddpg.task import euclidean
from sim_bridge.maze import load_maze
from test_maze import SMALL
from trainer.runtime.checkpoint import read_episodes
from trainer.worlds.curriculum import Curriculum
from trainer.worlds.episode_draw import MazeDraw
from trainer.worlds.geodesic import MazeGeodesic


def test_the_geodesic_distance_follows_the_maze_not_the_straight_line():
    maze = load_maze("paper")
    geo = MazeGeodesic(maze)
    start = np.array([maze.start[:2]])
    for name in ("S1", "S2", "S3"):
        goal = np.array([maze.targets[name]])
        d = float(geo(start, goal)[0])
        # longer than the straight line (a wall is in the way of each), at most the cell path
        assert float(euclidean(start, goal)[0]) + 0.1 < d <= maze.path_length(name) * maze.cell_size
        if name != "S1":  # the far targets lie far around the walls
            assert d > 1.8 * float(euclidean(start, goal)[0])
    assert abs(float(geo(np.array([[-2.4, 2.5]]), np.array([[-2.5, 2.5]]))[0]) - 0.1) < 1e-12  # one cell: straight


def test_the_geodesic_distance_changes_little_step_by_step():
    """Progress is paid per 0.1 s step (about 2 cm): between two nearby points with no wall between
    them the distance changes by the step's length at most, within a cell, and by at most the
    detour to the nearest portal (0.2 m with five per side) more where the step crosses a side."""
    maze = load_maze("paper")
    geo = MazeGeodesic(maze)
    rng = np.random.default_rng(0)
    p = rng.uniform(-4.9, 4.9, (4000, 2))
    q = p + rng.normal(0.0, 0.02, p.shape)
    free = np.array([not maze.crosses_wall(tuple(a), tuple(b)) for a, b in zip(p, q)])
    goal = np.array([maze.targets["S3"]])
    excess = (np.abs(geo(p, goal) - geo(q, goal)) - euclidean(p, q))[free]
    same_cell = np.array([maze.cell_of(*a) == maze.cell_of(*b) for a, b in zip(p, q)])[free]
    assert np.all(excess[same_cell] <= 1e-9)
    assert np.all(excess <= 0.2 + 1e-9) and np.mean(excess > 1e-9) < 0.02


def test_the_cell_curriculum_grows_on_success_and_resumes_where_it_was():
    draw = MazeDraw(load_maze("paper"), max_cells=2)
    cur = Curriculum(draw, threshold=0.5, window=4)
    assert [cur.book(s) for s in (True, False, False, False)] == [False] * 4  # 1 of 4: stays at 2
    assert cur.book(True) is False and cur.book(True) is True and cur.bound == 3  # 3 of the last 4
    saved = cur.state()
    again = Curriculum(MazeDraw(load_maze("paper"), max_cells=2), threshold=0.5, window=4)
    again.load(saved)
    assert again.bound == 3 and again.state() == saved
    draw.max_cells = cur.span - 1
    for _ in range(4):
        cur.book(True)
    assert cur.bound == 0  # spanning the maze: goals anywhere, and no more growth
    assert cur.book(True) is False


def test_training_with_the_curriculum_and_the_geodesic_reward(tmp_path: Path):
    maze_file = tmp_path / "own.yaml"
    maze_file.write_text(SMALL)
    out = tmp_path / "run"
    for algo in ("hddpg", "ddpg"):
        r = subprocess.run([sys.executable, "-m", "hddpg", "train", "--algo", algo, "--episodes", "4",
                            "--max-steps", "30", "--set", f"bridge.maze={maze_file}", "--set", "anywhere.enabled=true",
                            "--set", "anywhere.max_cells=1", "--set", "anywhere.grow=0.5",
                            "--set", "anywhere.window=2", "--set", "learn.goal_distance=geodesic",
                            "--set", "learn.batch_size=16", "--out", str(out / algo), "--quiet", "--json"],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
        assert json.loads(r.stdout.splitlines()[-1])["trials"][0]["updates"] > 0
        episodes = read_episodes(out / algo / "trial_0" / "episodes.jsonl")
        assert len(episodes) == 4 and all(e["max_cells"] in (0, 1, 2) for e in episodes)


def test_a_pair_gets_steps_for_its_own_length():
    maze = load_maze("paper")
    draw = MazeDraw(maze, steps_per_move=60, max_steps=600)
    for seed in range(50):
        p = draw.draw(seed)
        moves = int(draw.moves(maze.cell_of(*p["start"][:2]))[maze.cell_of(*p["goal"])])
        assert p["max_steps"] == min(60 * (moves + 1), 600)
    assert "max_steps" not in MazeDraw(maze).draw(1)  # the run's episode length for every pair


def test_a_reverse_curriculum_draws_starts_around_a_fixed_target():
    maze = load_maze("paper")
    s2 = maze.targets["S2"]
    draw = MazeDraw(maze, max_cells=3, target=s2)
    around = maze.bfs(maze.cell_of(*s2))
    for seed in range(60):
        p = draw.draw(seed)
        assert p["goal"] == list(s2)
        assert 0 < around[maze.cell_of(*p["start"][:2])] <= 3
    start_cell = maze.cell_of(*maze.start[:2])
    assert draw.span() == int(around.max()) >= around[start_cell] == maze.path_length("S2")
    cur = Curriculum(draw, threshold=0.5, window=2)
    draw.max_cells = cur.span - 1
    cur.book(True), cur.book(True)
    assert cur.bound == 0  # the last stage: any start, the maze's own among them
    assert any(maze.cell_of(*draw.draw(seed)["start"][:2]) == start_cell for seed in range(400))


def test_training_toward_the_scenario_target_evaluates_the_scenario(tmp_path: Path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "hddpg", "train", "--algo", "hddpg", "--scenario", "2",
                        "--episodes", "4", "--max-steps", "30", "--set", "anywhere.enabled=true",
                        "--set", "anywhere.to_target=true", "--set", "anywhere.max_cells=2",
                        "--set", "run.eval_every=2", "--set", "run.eval_episodes=1",
                        "--set", "learn.batch_size=16", "--out", str(out), "--quiet", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    episodes = read_episodes(out / "trial_0" / "episodes.jsonl")
    assert [e["goal"] for e in episodes] == [[-2.5, 4.5]] * 4
    evaluations = [json.loads(line) for line in (out / "trial_0" / "evaluations.jsonl").read_text().splitlines()]
    assert [e["task"] for e in evaluations] == ["scenario 2"] * 2
    # the card of its bundle says how the episodes were drawn and where the figures were measured
    metrics = tmp_path / "served.json"
    metrics.write_text(json.dumps({"bundle": "b", "scenario": 2, "episodes": 100, "seed": 1, "eval_sr": 0.93,
                                   "as": 1.0, "mean_episode_length": 300, "collisions": 2, "timeouts": 5}))
    r = subprocess.run([sys.executable, "-m", "hddpg", "export", "--checkpoint", str(out / "trial_0" / "best.pt"),
                        "--out", str(tmp_path / "bundle"), "--samples", "100", "--metrics", str(metrics),
                        "--card", "hddpg train ...", "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    card = (tmp_path / "bundle" / "MODEL_CARD.md").read_text()
    assert "to the scenario's target (a reverse curriculum, `anywhere.to_target`)" in card
    assert "eval_sr 0.93 over 100 deterministic episodes of scenario 2" in card
    assert "served by `hddpg serve` against `hddpg sim`" in card


def test_a_reverse_curriculum_without_draws_over_the_maze_is_refused(tmp_path: Path):
    r = subprocess.run([sys.executable, "-m", "hddpg", "train", "--scenario", "2", "--set",
                        "anywhere.to_target=true", "--out", str(tmp_path / "run")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "needs anywhere.enabled: true" in r.stderr
    assert not (tmp_path / "run").exists()


def test_a_periodic_evaluation_draws_uniformly_whatever_the_training_draws():
    from trainer.config import TrainConfig
    from trainer.evaluation.periodic_eval import evaluation_config

    cfg = TrainConfig()
    cfg.anywhere.enabled, cfg.anywhere.max_cells, cfg.anywhere.targets = True, 3, 0.5
    out = evaluation_config(cfg)
    assert (out.anywhere.enabled, out.anywhere.max_cells, out.anywhere.targets) == (True, 0, 0.0)
    assert cfg.anywhere.max_cells == 3  # the training's own config is left as it was


def test_a_share_of_the_pairs_drives_to_the_mazes_named_targets():
    from trainer.config import TrainConfig
    from trainer.evaluation.periodic_eval import evaluation_config

    maze = load_maze("paper")
    targets = {tuple(v) for v in maze.targets.values()}
    uniform = MazeDraw(maze, max_cells=4)
    mixed = MazeDraw(maze, max_cells=4, named=0.5)
    share = [np.mean([tuple(d.draw(seed)["goal"]) in targets for seed in range(400)]) for d in (uniform, mixed)]
    assert share[0] < 0.1 and 0.4 < share[1] < 0.65  # 3 of the maze's cells, or half the episodes and then some
    for seed in range(100):  # a named target's start lies within the bound of it, never on it
        pair = mixed.draw(seed)
        start, goal = maze.cell_of(*pair["start"][:2]), maze.cell_of(*pair["goal"])
        assert 1 <= mixed.moves(goal)[start] <= 4
    cfg = TrainConfig()
    cfg.anywhere.enabled, cfg.anywhere.targets = True, 0.5
    assert evaluation_config(cfg).anywhere.targets == 0.0  # evaluations stay uniform
