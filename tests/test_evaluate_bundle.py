"""``hddpg evaluate --bundle``: the shipped bundle run by ``hddpg serve`` against the sim, with the
metrics and JSON shape of a checkpoint's evaluation; ``--plot`` with either; episodes as long as
the scenario allows unless ``--max-steps`` says otherwise."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
BUNDLE = REPO / "models" / "hddpg_s1"
PNG = b"\x89PNG\r\n\x1a\n"


def hddpg(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """``python -m hddpg ARGS`` (torch on one thread), output captured."""
    return subprocess.run([sys.executable, "-m", "hddpg", *args], capture_output=True, text=True, cwd=REPO,
                          timeout=timeout, env=dict(os.environ, OMP_NUM_THREADS="1"))


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    """A DDPG checkpoint trained for one episode of at most 5 steps."""
    out = tmp_path_factory.mktemp("train") / "run"
    r = hddpg("train", "--algo", "ddpg", "--episodes", "1", "--max-steps", "5", "--set", "run.torch_threads=1",
              "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    return out / "trial_0" / "checkpoint.pt"


def test_a_bundle_is_evaluated_in_the_sim_like_a_checkpoint(checkpoint: Path, tmp_path: Path):
    b = hddpg("evaluate", "--bundle", str(BUNDLE), "--episodes", "3", "--seed", "1", "--json", "--quiet",
              "--plot", str(tmp_path / "bundle.png"))
    assert b.returncode == 0, b.stderr
    c = hddpg("evaluate", "--checkpoint", str(checkpoint), "--episodes", "2", "--seed", "1", "--json", "--quiet",
              "--plot", str(tmp_path / "checkpoint.png"))
    assert c.returncode == 0, c.stderr
    bundle, ckpt = json.loads(b.stdout), json.loads(c.stdout)
    assert set(bundle) - {"bundle"} == set(ckpt) - {"checkpoint"}
    assert bundle["bundle"] == str(BUNDLE) and bundle["algo"] == "hddpg" and bundle["scenario"] == 1
    assert bundle["episodes"] == 3 and bundle["seed"] == 1
    # The shipped bundle reaches S1 from every jittered start (its checkpoint: eval_sr 1.00 over 100).
    assert bundle["eval_sr"] >= 2 / 3 and bundle["collisions"] + bundle["timeouts"] <= 1
    assert 100 < bundle["mean_success_length"] < 400 and 3.5 < bundle["mean_path_length"] < 8
    for name in ("bundle.png", "checkpoint.png"):
        assert (tmp_path / name).read_bytes()[:8] == PNG
    assert bundle["plot"] == str(tmp_path / "bundle.png")
    # Trained with --max-steps 5, the checkpoint is evaluated with the scenario's 500 steps.
    assert ckpt["episodes"] == 2 and ckpt["mean_episode_length"] > 5
    # How they drove: the bundle's commands are its server's, the checkpoint's this process's.
    assert 0.05 < bundle["mean_speed"] <= 0.23 and bundle["mean_asked_speed"] is None is bundle["guard_capped"]
    assert 0.0 <= ckpt["mean_speed"] <= 0.23 and 0.0 <= ckpt["mean_asked_speed"] <= 0.22
    assert ckpt["guard_capped"] == 0.0  # trained without the guard


def test_max_steps_bounds_the_episodes_of_a_bundle():
    r = hddpg("evaluate", "--bundle", str(BUNDLE), "--episodes", "2", "--seed", "3", "--max-steps", "8",
              "--json", "--quiet")
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["timeouts"] == 2 and result["mean_episode_length"] == 8 and result["eval_sr"] == 0.0


def test_a_folder_without_a_manifest_is_refused_by_name(tmp_path: Path):
    r = hddpg("evaluate", "--bundle", str(tmp_path), "--episodes", "1", timeout=60)
    assert r.returncode == 2 and f"--bundle {tmp_path}: not a policy bundle (no policy.yaml)" in r.stderr


@pytest.mark.parametrize("scenario", [2, 3])
def test_the_shipped_far_target_bundles_reach_their_targets_when_served(scenario):
    """models/hddpg_s2 and hddpg_s3 (each eval_sr 1.00 over 100 episodes) drive the 13 and 14
    cell moves to S2 and S3 served by `hddpg serve`, with the collision guard and the subgoal
    filter they were trained with."""
    bundle = REPO / "models" / f"hddpg_s{scenario}"
    from policy_server.bundle import Bundle

    trained = Bundle.load(bundle).manifest.training.config
    assert trained["task"]["guard_stop"] > 0 and trained["hierarchy"]["subgoal_test"] == "line_of_sight"
    r = hddpg("evaluate", "--bundle", str(bundle), "--episodes", "2", "--seed", "5", "--json", "--quiet")
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["scenario"] == scenario and result["eval_sr"] == 1.0 and result["mean_path_length"] > 10


def test_the_shipped_maze_wide_bundle_routes_pairs_s2_and_a_tour_when_served():
    """models/hddpg_maze (0.93 of 100 pairs served, seed 1; S1-S3 1.00 each) drives random
    start/goal pairs over the maze, the 13 cell moves into the pocket of S2, and goal after goal
    on one running server."""
    bundle = str(REPO / "models" / "hddpg_maze")
    r = hddpg("evaluate", "--bundle", bundle, "--scenario", "2", "--episodes", "1", "--seed", "5", "--json", "--quiet")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["eval_sr"] == 1.0
    r = hddpg("evaluate", "--bundle", bundle, "--pairs", "3", "--seed", "1", "--json", "--quiet")
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["pairs"] == 3 and result["eval_sr"] == 1.0
    r = hddpg("evaluate", "--bundle", bundle, "--tour", "3", "--seed", "1", "--json", "--quiet")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["reached"] == 3


def test_two_served_runs_of_the_same_pairs_repeat_to_the_step(tmp_path: Path):
    """Side by side, so their timings differ: every episode (cut by the step limit while the robot
    drives, then the next reset) the same in both, to the millimetre of its path."""
    runs = []
    for name in ("a", "b"):
        out = tmp_path / f"{name}.jsonl"
        cmd = [sys.executable, "-m", "hddpg", "evaluate", "--bundle", str(REPO / "models" / "hddpg_anymap"),
               "--world", "random:2:rooms", "--pairs", "3", "--seed", "1", "--max-steps", "120",
               "--episodes-out", str(out), "--json", "--quiet"]
        runs.append((out, subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                           env=dict(os.environ, OMP_NUM_THREADS="1"))))
    for _, proc in runs:
        _, err = proc.communicate(timeout=900)
        assert proc.returncode == 0, err
    a, b = ([json.loads(line) for line in out.read_text().splitlines()] for out, _ in runs)
    assert len(a) == 3 and a == b
