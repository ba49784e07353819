"""TensorBoard event files of a short real training, read back with tensorboard's own reader;
``hddpg plot`` still draws the run from its episodes.jsonl."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from cli_run import hddpg
from trainer.runtime.board import update_tag


def test_update_tags_name_the_level():
    assert update_tag("critic_loss", hierarchical=True) == "low/critic_loss"
    assert update_tag("high_q_mean", hierarchical=True) == "high/q_mean"
    assert update_tag("actor_grad_norm", hierarchical=False) == "learn/actor_grad_norm"


@pytest.mark.slow
def test_a_short_hddpg_training_writes_losses_q_norms_sigma_sr_as_and_speed(tmp_path: Path):
    out = tmp_path / "run"
    r = hddpg("train", "--algo", "hddpg", "--scenario", "1", "--episodes", "5", "--max-steps", "60",
              "--set", "learn.batch_size=16", "--set", "hierarchy.subgoal_steps=10", "--set", "hierarchy.high_warmup=4",
              "--set", "run.tensorboard_every=10", "--out", str(out), "--quiet", "--json", timeout=600)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.splitlines()[-1])["trials"][0]
    trial = out / "trial_0"
    assert list(trial.glob("events.out.tfevents.*")), "no event file in the trial folder"
    events = EventAccumulator(str(trial))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    for level in ("low", "high"):
        for name in ("critic_loss", "actor_loss", "q_mean", "critic_grad_norm", "actor_grad_norm"):
            assert f"{level}/{name}" in tags
    assert {"train/SR", "train/AS", "noise/sigma_low", "noise/sigma_high", "speed/steps_per_s",
            "episode/score", "episode/success"} <= tags
    sr = events.Scalars("train/SR")
    assert len(sr) == 5 and sr[-1].step == summary["steps"] and sr[-1].value == summary["train_sr"]
    losses = events.Scalars("low/critic_loss")
    assert 1 < len(losses) <= summary["updates"] // 10 + 1  # once every 10 updates, not per update
    assert all(s.value >= 0 for s in losses) and [s.step for s in losses] == sorted(s.step for s in losses)
    assert all(s.value > 0 for s in events.Scalars("speed/steps_per_s"))

    plot = hddpg("plot", str(out), "--out", str(tmp_path / "curves.png"))
    assert plot.returncode == 0, plot.stderr
    assert (tmp_path / "curves.png").stat().st_size > 10_000


def test_tensorboard_every_0_writes_no_event_file(tmp_path: Path):
    from trainer.runtime.board import TrainingBoard

    board = TrainingBoard(tmp_path, every=0, hierarchical=False)
    board.learned({"critic_loss": 1.0}, updates=5, steps=5)
    board.close()
    assert not list(tmp_path.iterdir())
