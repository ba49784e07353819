"""The flat learner with the map-aware bundle's map inputs (``obs.map_view``): its networks read
the map state and no absolute coordinate, it trains over a world schedule storing the same map
state HDDPG's high level reads, resumes, and refuses to export (the server has no flat map path)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from conftest import REPO
from hddpg.map_view import MapViewSpec
from trainer.config import CONFIG_DIR, TrainConfig
from trainer.evaluation.evaluate import load_agent
from trainer.hierarchy.world_tools import world_tools
from trainer.learning.networks import FlatMapFeatures, low_networks
from trainer.runtime.checkpoint import load_checkpoint

SPEC = MapViewSpec()
LOW_DIM = 16
GOAL_COLUMNS = slice(14, 16)


def _networks(twin: bool) -> tuple[torch.nn.Module, torch.nn.Module]:
    torch.manual_seed(0)
    return low_networks(LOW_DIM + SPEC.dim, TrainConfig().task, twin=twin,
                        features=lambda: FlatMapFeatures(LOW_DIM, GOAL_COLUMNS, SPEC))


@pytest.mark.parametrize("twin", [False, True])
def test_the_flat_map_networks_read_the_map_and_never_the_goals_coordinates(twin: bool):
    actor, critic = _networks(twin)
    rng = np.random.default_rng(0)
    state = torch.from_numpy(rng.uniform(0, 1, (4, LOW_DIM + SPEC.dim)).astype(np.float32))
    goal, action = torch.zeros(4, 2), torch.full((4, 2), 0.1)
    moved = state.clone()
    moved[:, GOAL_COLUMNS] += 25.0          # the goal's map coordinates in the low-level state
    moved[:, LOW_DIM:LOW_DIM + 4] += 25.0   # the map state's absolute columns (robot, goal)
    assert torch.equal(actor(state, goal), actor(moved, goal + 25.0))
    assert torch.equal(critic(state, goal, action), critic(moved, goal + 25.0, action))
    walls = state.clone()
    walls[:, LOW_DIM + SPEC.crop_start:] = 0.0  # every point of the crop on a wall
    assert not torch.allclose(actor(state, goal), actor(walls, goal))
    assert not torch.allclose(critic(state, goal, action), critic(walls, goal, action))


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("flat_map") / "run"
    r = subprocess.run([sys.executable, "-m", "hddpg", "train", "--algo", "td3", "--config",
                        str(CONFIG_DIR / "anymap_flat.yaml"), "--episodes", "2", "--max-steps", "40",
                        "--set", "run.eval_every=0", "--set", "run.world_every=1", "--set", "learn.batch_size=16",
                        "--set", "run.torch_threads=1", "--out", str(out), "--quiet", "--json"],
                       capture_output=True, text=True, timeout=600, cwd=REPO)
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads(r.stdout.splitlines()[-1])["trials"][0]["episodes"] == 2
    return out


def test_the_flat_learner_stores_the_map_state_hddpg_reads_in_each_episodes_world(run: Path):
    ckpt = run / "trial_0" / "checkpoint.pt"
    agent, cfg = load_agent(ckpt, 1)  # it loads again
    assert cfg.obs.map_view and agent.obs_dim == LOW_DIM + SPEC.dim
    data = load_checkpoint(ckpt)["agent"]["buffer"]["data"]
    episodes = [json.loads(line) for line in (run / "trial_0" / "episodes.jsonl").read_text().splitlines()]
    first = episodes[0]["steps"]
    for k, row in ((0, 0), (1, first)):  # each episode's first transition, in its own world
        tools = world_tools(cfg, f"random:{1000 + k}:{('maze', 'rooms')[k]}", 0)
        obs = data["obs"][row]
        expected = tools.high_state(tuple(data["pose"][row][:2]), tuple(data["goal"][row]), SPEC)
        np.testing.assert_allclose(obs[LOW_DIM:], expected, atol=1e-6)  # the buffer keeps the pose in float32


def test_a_flat_map_checkpoint_is_refused_by_export_with_the_reason(run: Path, tmp_path: Path):
    r = subprocess.run([sys.executable, "-m", "hddpg", "export", "--checkpoint", str(run / "trial_0" / "checkpoint.pt"),
                        "--out", str(tmp_path / "bundle")], capture_output=True, text=True, timeout=300, cwd=REPO)
    assert r.returncode != 0
    assert "reads the map (obs.map_view) has no bundle" in r.stderr and "hddpg evaluate --checkpoint" in r.stderr
    assert not (tmp_path / "bundle").exists()
