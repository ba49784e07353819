"""The high level taught on the maze's map before the first episode (hierarchy.map_pretrain),
and the high networks' size (hierarchy.high_hidden, hierarchy.high_depth)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch
from torch import nn

from sim_bridge.maze import load_maze
from trainer.runtime.checkpoint import load_checkpoint, read_episodes
from trainer.config import TrainConfig
from trainer.algos.hddpg import HDDPGAgent
from trainer.training.map_pretrain import pretrain_on_map
from trainer.learning.td_terms import first_head
from waiting import wait_until

MAZE = load_maze("paper")


class _Stop:
    def __init__(self, signal: str | None = None) -> None:
        self.signal = signal


def _agent(**hierarchy) -> HDDPGAgent:
    torch.manual_seed(0)
    cfg = TrainConfig()
    cfg.learn.goal_distance = "geodesic"
    cfg.learn.batch_size = 64
    cfg.learn.high_gamma = 0.0  # the critic's target is the reward itself, as with far_target.yaml
    for key, value in {"subgoal_test": "line_of_sight", "high_reward": "extrinsic", **hierarchy}.items():
        setattr(cfg.hierarchy, key, value)
    return HDDPGAgent(cfg, 1, seed=0, workspace=MAZE.workspace.as_list())


def _critic_error(agent: HDDPGAgent) -> float:
    """The high critic's mean squared error on the rewards of the high buffer's transitions."""
    n, h = len(agent.high_buffer), agent.high_buffer.data
    with torch.no_grad():
        q = first_head(agent.high.critic(torch.from_numpy(h["state"][:n]), torch.from_numpy(h["subgoal"][:n])))
    return float(np.mean((q.numpy() - h["reward"][:n]) ** 2))


def test_pretraining_fills_the_high_buffer_with_the_map_and_fits_the_critic_to_it():
    agent = _agent(map_pretrain=400, map_pretrain_transitions=2000)
    seconds, finished = pretrain_on_map(agent, _Stop(), quiet=True)
    h, n = agent.high_buffer.data, len(agent.high_buffer)
    assert finished and seconds > 0 and n == 2000 and agent.high_updates == 400
    assert (h["seg_len"][:n] == 0).all(), "imagined transitions carry no segment"
    goals = h["state"][:n, 2:]
    assert len(np.unique(goals.round(3), axis=0)) > 1000, "goals are drawn over the maze, not one target"
    untrained = _agent(map_pretrain=1, map_pretrain_transitions=2000)
    untrained.high_buffer = agent.high_buffer
    assert _critic_error(agent) < 0.75 * _critic_error(untrained)


def test_a_stop_request_cuts_pretraining_short_and_says_so():
    agent = _agent(map_pretrain=50, map_pretrain_transitions=100)
    _, finished = pretrain_on_map(agent, _Stop("SIGINT"), quiet=True)
    assert not finished and len(agent.high_buffer) == 0 and agent.high_updates == 0


def test_the_high_networks_take_the_configured_width_and_depth():
    agent = _agent(high_hidden=32, high_depth=3)
    for net in (agent.high.actor.net, agent.high.critic.net):
        linear = [m for m in net if isinstance(m, nn.Linear)]
        assert len(linear) == 4 and [m.out_features for m in linear[:3]] == [32, 32, 32]
    low = [m for m in agent.low.actor.net if isinstance(m, nn.Linear)]
    assert len(low) == 3 and low[0].out_features == 250, "the low level keeps the paper's networks"


def test_a_run_pretrains_once_and_a_resumed_run_does_not_again(tmp_path: Path):
    out = tmp_path / "run"
    args = [sys.executable, "-m", "hddpg", "train", "--algo", "hddpg", "--episodes", "40", "--max-steps", "20",
            "--set", "hierarchy.subgoal_test=line_of_sight", "--set", "hierarchy.high_reward=extrinsic",
            "--set", "learn.goal_distance=geodesic", "--set", "learn.batch_size=16", "--set", "run.checkpoint_every=1",
            "--set", "hierarchy.map_pretrain=20", "--set", "hierarchy.map_pretrain_transitions=200",
            "--out", str(out), "--quiet"]
    first = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    log = out / "trial_0" / "episodes.jsonl"
    wait_until(lambda: log.exists() and len(read_episodes(log)) >= 2, "2 episodes logged", timeout=240)
    os.killpg(first.pid, signal.SIGINT)  # stopped cleanly: a checkpoint, then exit
    _, stderr = first.communicate(timeout=120)
    assert "map pretraining: 200 imagined transitions, 20 high-level updates" in stderr
    saved = load_checkpoint(out / "trial_0" / "checkpoint.pt")
    assert saved["progress"]["map_pretrained"] and saved["agent"]["high_updates"] >= 20
    assert saved["progress"]["episodes"] < 40, "stopped before the end"
    again = subprocess.run([sys.executable, "-m", "hddpg", "train", "--resume", str(out), "--quiet", "--json"],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]
    assert "map pretraining" not in again.stderr  # the checkpoint says it ran; it does not run twice
    assert json.loads(again.stdout.splitlines()[-1])["trials"][0]["episodes"] == 40


def test_a_share_of_the_imagined_goals_are_the_mazes_named_targets():
    agent = _agent(map_pretrain=1, map_pretrain_transitions=1000)
    agent.cfg.anywhere.targets = 0.5
    pretrain_on_map(agent, _Stop(), quiet=True)
    goals = agent.high_buffer.data["state"][:len(agent.high_buffer), 2:4]
    named = np.array([v for v in MAZE.targets.values()], dtype=np.float32)
    at_target = (np.abs(goals[:, None] - named[None]).max(-1) < 1e-5).any(1)
    assert 0.4 < at_target.mean() < 0.6
