"""``hddpg evaluate --plot`` with the subgoals the high level chose, and ``--gif``: an animated
episode drawn with the maze renderer."""

from __future__ import annotations

from pathlib import Path

from PIL import Image

from cli_run import hddpg, one_line_error
from serving import BUNDLE
from sim_bridge.animation import animate_episode, distinct
from sim_bridge.maze import load_maze


def test_distinct_keeps_the_order_subgoals_were_chosen():
    assert distinct([None, (1, 2), (1, 2), None, (3, 4), (1, 2)]) == [(1.0, 2.0), (3.0, 4.0), (1.0, 2.0)]


def test_an_episode_animates_one_frame_per_step(tmp_path: Path):
    points = [(0.5 + 0.05 * k, 0.5) for k in range(12)]
    out = animate_episode(load_maze("paper"), points, [0.0] * 12, tmp_path / "e.gif",
                          subgoals=[None] + [(1.2, 0.5)] * 11, title="test")
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == 12 and gif.size == (504, 504)


def test_evaluate_draws_paths_with_subgoals_and_a_gif_of_a_served_episode(tmp_path: Path, monkeypatch):
    import trainer.evaluation.evaluate as evaluation

    episodes: list = []
    run_episodes = evaluation.run_episodes
    monkeypatch.setattr(evaluation, "run_episodes", lambda *a, **k: episodes.extend(run_episodes(*a, **k)) or episodes)
    plot, gif = tmp_path / "eval.png", tmp_path / "episode.gif"
    result = evaluation.evaluate(bundle=BUNDLE, episodes=1, max_steps=30, seed=1, plot=plot, gif=gif, quiet=True)
    assert result["plot"] == str(plot) and result["gif"] == str(gif) and plot.stat().st_size > 10_000
    (episode,) = episodes
    assert len(episode["subgoals"]) == 30 and len(episode["points"]) == len(episode["yaws"]) == 31
    chosen = distinct(episode["subgoals"])  # the server's policy/subgoal, as the high level chose them
    assert chosen and all(abs(x) < 5 and abs(y) < 5 for x, y in chosen)
    with Image.open(gif) as g:
        assert g.n_frames == 31  # the reset and 30 steps


def test_evaluate_never_replaces_a_gif_without_force(tmp_path: Path):
    gif = tmp_path / "episode.gif"
    gif.write_bytes(b"GIF89a")
    r = hddpg("evaluate", "--bundle", str(BUNDLE), "--episodes", "1", "--gif", str(gif))
    one_line_error(r, str(gif), "already exists", "--force")


def test_the_gif_of_an_episode_in_another_world_draws_that_world(tmp_path: Path, monkeypatch):
    import trainer.evaluation.evaluate as evaluation
    from hddpg.config import load
    from trainer.config import TrainConfig
    from trainer.worlds.world_source import named_world

    drawn: list = []
    monkeypatch.setattr(evaluation, "animate_episode", lambda maze, *a, **k: drawn.append(maze) or tmp_path / "e.gif")
    cfg = load(TrainConfig, overrides=["bridge.world=random:2:rooms"])
    record = {"seed": 1, "event": "goal", "points": [(0.0, 0.0)], "yaws": [0.0], "subgoals": [None]}
    evaluation.Evaluation(gif=tmp_path / "e.gif").draw({"eval_sr": 1.0}, [record], cfg, "test")
    (world,) = drawn
    assert world.name == named_world("random:2:rooms").name != "paper"
