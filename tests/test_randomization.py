"""Domain randomisation (issue 16, item 3): each training episode draws the sim's realism values,
the sim takes them with the reset, and episodes.jsonl records them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cli_run import hddpg
from hddpg.errors import ConfigError
from trainer.runtime.checkpoint import read_episodes
from trainer.config import RealismConfig
from trainer.runtime.randomization import RealismDraw


def test_a_training_run_draws_new_realism_values_each_episode_and_logs_them(tmp_path: Path):
    out = tmp_path / "run"
    r = hddpg("train", "--algo", "hddpg", "--episodes", "3", "--max-steps", "15", "--set", "learn.batch_size=16",
              "--set", "realism.randomize=true", "--out", str(out), "--quiet", "--json", timeout=300)
    assert r.returncode == 0, r.stderr
    episodes = read_episodes(out / "trial_0" / "episodes.jsonl")
    assert len(episodes) == 3
    ranges, fixed = RealismConfig().ranges, RealismConfig().fixed
    drawn = [e["realism"] for e in episodes]
    for values in drawn:
        assert set(values) == set(ranges) | set(fixed)
        assert all(ranges[k][0] <= values[k] <= ranges[k][1] for k in ranges)
        assert all(values[k] == v for k, v in fixed.items())
    for key in ranges:
        assert len({values[key] for values in drawn}) == 3, key


def test_without_the_option_nothing_is_drawn_nor_logged(tmp_path: Path):
    out = tmp_path / "plain"
    r = hddpg("train", "--algo", "ddpg", "--episodes", "1", "--max-steps", "5", "--out", str(out), "--quiet",
              "--json", timeout=300)
    assert r.returncode == 0, r.stderr
    assert "realism" not in read_episodes(out / "trial_0" / "episodes.jsonl")[0]


def test_draws_are_seeded_and_checked():
    draw = RealismDraw({"base.latency": [0.0, 0.1], "lidar.beams": [180, 220]}, {"lidar.random_phase": True})
    assert draw.draw(7) == draw.draw(7) != draw.draw(8)
    assert isinstance(draw.draw(7)["lidar.beams"], int)
    with pytest.raises(ConfigError, match="'physics.timestep' is not a realism key"):
        RealismDraw({"physics.timestep": [0.001, 0.005]}, {})
    with pytest.raises(ConfigError, match=r"realism.ranges.base.latency.*low <= high"):
        RealismDraw({"base.latency": [0.1, 0.0]}, {})
    with pytest.raises(ConfigError, match="only numeric keys"):
        RealismDraw({"lidar.dropout_value": [0, 1]}, {})
    json.dumps(draw.draw(1))  # the log and the reset request take it as JSON
