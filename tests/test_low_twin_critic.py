"""HDDPG's low level with a twin critic (learn.low_critic: twin): both heads learn, against
targets smoothed with clipped noise, and the critic survives a checkpoint."""

from __future__ import annotations

import copy

import pytest
import torch

from hddpg.config import load
from hddpg.errors import ConfigError
from trainer.config import TrainConfig, config_file
from trainer.algos.hddpg import HDDPGAgent
from trainer.learning.networks import Critic, TwinCritic

from agent_episode import collision_episode

WORKSPACE = [-4.7, 4.7, -4.7, 4.7]


def _agent(low_critic: str, seed: int = 0) -> HDDPGAgent:
    cfg = load(TrainConfig, [config_file("hddpg", 1)],
               ["learn.batch_size=8", "learn.update_path=plain", f"learn.low_critic={low_critic}"])
    return HDDPGAgent(cfg, 1, seed, WORKSPACE)


def _drive(agent: HDDPGAgent, monkeypatch) -> list[torch.Tensor | None]:
    """A 12-step episode ending in a collision, learning every step; the smoothing noise of each
    low-level update."""
    noises: list[torch.Tensor | None] = []
    update = agent.low_update

    def recording(batches, target_noise=None, **kw):
        noises.extend(target_noise or [None])
        return update(batches, target_noise, **kw)

    monkeypatch.setattr(agent, "low_update", recording)
    collision_episode(agent)
    return noises


def test_both_heads_of_a_twin_low_critic_learn_against_smoothed_targets(monkeypatch):
    agent = _agent("twin")
    assert isinstance(agent.low.critic, TwinCritic)
    before = copy.deepcopy(agent.low.critic.state_dict())
    noises = _drive(agent, monkeypatch)
    assert noises and all(n is not None and n.shape == (8, 2) for n in noises)
    clip = agent.cfg.noise.smoothing_clip * agent.low.actor.scale
    assert all((n.abs() <= clip + 1e-6).all() for n in noises)
    assert torch.cat(noises).std(0).min() > 0          # noise, not a constant offset
    after = agent.low.critic.state_dict()
    for head in ("q1", "q2"):
        assert any(not torch.equal(before[k], after[k]) for k in before if k.startswith(head)), head
    restored = _agent("twin", seed=5)
    restored.load_state_dict(agent.state_dict())
    theirs = restored.low.critic.state_dict()
    assert all(torch.equal(v, theirs[k]) for k, v in after.items())


def test_the_papers_single_low_critic_learns_without_smoothing(monkeypatch):
    agent = _agent("single")
    assert type(agent.low.critic) is Critic
    assert _drive(agent, monkeypatch) and agent.low_smoothing() is None


def test_a_twin_low_critic_is_a_config_choice():
    with pytest.raises(ConfigError, match="learn.low_critic.*one of 'single', 'twin'"):
        load(TrainConfig, [config_file("hddpg", 1)], ["learn.low_critic=triple"])
