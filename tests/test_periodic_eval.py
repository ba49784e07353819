"""Which checkpoint ships (issue 13, item 5): periodic deterministic evaluation during training
keeps the best checkpoint beside the last (and the checkpoint carries the best, so that a resumed
run goes on from it), and export takes either and says which in the model card."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from trainer.runtime.checkpoint import load_checkpoint


def _train(out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hddpg", "train", "--algo", "hddpg", "--episodes", "4",
                           "--max-steps", "20", "--set", "run.eval_every=2", "--set", "run.eval_episodes=2",
                           "--set", "learn.batch_size=16", "--out", str(out), "--quiet", "--json", *extra],
                          capture_output=True, text=True, timeout=300)


def test_the_best_periodic_evaluation_is_kept_beside_the_last_checkpoint(tmp_path: Path):
    out = tmp_path / "run"
    r = _train(out)
    assert r.returncode == 0, r.stderr[-2000:]
    trial = out / "trial_0"
    evaluations = [json.loads(line) for line in (trial / "evaluations.jsonl").read_text().splitlines()]
    assert [e["episode"] for e in evaluations] == [2, 4]
    assert all(e["episodes"] == 2 and e["task"] == "scenario 1" for e in evaluations)
    # Every row carries the navigation metrics, overall and per world (trainer/evaluation/nav_metrics.py).
    assert all(0.0 <= e["spl"] <= 1.0 and list(e["worlds"]) == ["paper"] for e in evaluations)
    assert all(e["worlds"]["paper"]["episodes"] == 2 and "time_to_goal_s" in e for e in evaluations)
    best = json.loads((trial / "best.json").read_text())
    assert best["episode"] in (2, 4) and evaluations[-1]["best"] == best["episode"]
    assert load_checkpoint(trial / "best.pt")["progress"]["episodes"] == best["episode"]
    assert load_checkpoint(trial / "checkpoint.pt")["progress"]["best_eval"]["episode"] == best["episode"]

    bundle = tmp_path / "bundle"
    r = subprocess.run([sys.executable, "-m", "hddpg", "export", "--checkpoint", str(trial / "best.pt"),
                        "--out", str(bundle), "--samples", "100", "--card", "hddpg train ...", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "the best of the run's periodic deterministic evaluations" in (bundle / "MODEL_CARD.md").read_text()


def test_a_collision_ranks_an_evaluation_below_an_equally_successful_one():
    from trainer.evaluation.periodic_eval import rank

    clean = {"eval_sr": 0.8, "collisions": 0, "as": -900.0}
    touched = {"eval_sr": 0.8, "collisions": 1, "as": -100.0}
    assert rank(clean) > rank(touched) and rank({**touched, "eval_sr": 0.85}) > rank(clean)


def test_eval_first_evaluates_the_starting_networks_before_the_first_episode(tmp_path: Path):
    out = tmp_path / "run"
    r = _train(out, "--set", "run.eval_first=true")
    assert r.returncode == 0, r.stderr[-2000:]
    evaluations = [json.loads(line) for line in (out / "trial_0" / "evaluations.jsonl").read_text().splitlines()]
    assert [e["episode"] for e in evaluations] == [0, 2, 4] and evaluations[0]["total_steps"] == 0
    best = json.loads((out / "trial_0" / "best.json").read_text())["episode"]
    assert load_checkpoint(out / "trial_0" / "best.pt")["progress"]["episodes"] == best

