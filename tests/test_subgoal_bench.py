"""``hddpg bench subgoals``: a checkpoint's high level scored by the geodesic progress it points to."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hddpg.config import to_dict
from sim_bridge.maze import load_maze
from trainer.algos.agent import make_agent
from trainer.runtime.checkpoint import save_atomic
from trainer.config import TrainConfig

WORKSPACE = load_maze("paper").workspace.as_list()


def _checkpoint(path: Path, algo: str) -> Path:
    """An untrained agent saved as the trainer saves one (the fields evaluation reads)."""
    cfg = TrainConfig()
    cfg.run.algo = algo
    cfg.hierarchy.subgoal_test = "line_of_sight"
    agent = make_agent(cfg, 1, 0, WORKSPACE)
    save_atomic({"agent": agent.state_dict(), "config": to_dict(cfg), "workspace": WORKSPACE, "algo": algo}, path)
    return path


def _bench(checkpoint: Path, *flags: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hddpg", "bench", "subgoals", "--checkpoint", str(checkpoint),
                           "--pairs", "12", "--draws", "4", *flags], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def hddpg_checkpoint(tmp_path_factory) -> Path:
    return _checkpoint(tmp_path_factory.mktemp("subgoals") / "checkpoint.pt", "hddpg")


def test_the_best_draw_by_the_maze_bounds_what_the_critic_picks_from_the_same_draws(hddpg_checkpoint):
    r = _bench(hddpg_checkpoint, "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["pairs"] == 12 and out["draws"] == 4 and 0.0 <= out["actor_blocked"] <= 1.0
    for chooser in ("actor", "critic", "ring"):
        s = out[chooser]
        assert -1.0 <= s["mean_progress_m"] <= 1.0  # a subgoal lies at most 1 m away
        assert 0.0 <= s["forward"] <= 1.0 and 0.0 <= s["backward"] <= 1.0
    assert out["ring"]["mean_progress_m"] >= out["critic"]["mean_progress_m"]
    assert out["ring"]["backward"] <= out["critic"]["backward"]
    assert json.loads(_bench(hddpg_checkpoint, "--json").stdout) == out  # seeded: the same pairs and draws


def test_the_table_names_each_chooser(hddpg_checkpoint):
    r = _bench(hddpg_checkpoint)
    assert r.returncode == 0, r.stderr
    assert all(label in r.stdout for label in ("high actor", "critic's best draw", "best draw (geodesic)"))


def test_a_flat_checkpoint_is_refused_by_name(tmp_path):
    r = _bench(_checkpoint(tmp_path / "ddpg.pt", "ddpg"))
    assert r.returncode != 0 and "--checkpoint" in r.stderr and "no high level" in r.stderr


def test_zero_pairs_are_refused(hddpg_checkpoint):
    r = _bench(hddpg_checkpoint, "--pairs", "0")  # the later flag wins
    assert r.returncode != 0 and "--pairs must be at least 1" in r.stderr
