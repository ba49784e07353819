"""The high level's sampled subgoal search (learn.high_action_search): the critic's best of the
actor's subgoal and subgoals drawn on the ring guides the actor, on the eager and fused paths alike."""

from __future__ import annotations

import pytest
import torch

from hddpg.observation import HIGH_POSITION
from sim_bridge.maze import load_maze
from trainer.learning.actor_critic import ActorCritic
from trainer.config import TrainConfig
from trainer.learning.fused_update import FusedUpdate
from trainer.algos.hddpg import HDDPGAgent
from trainer.learning.networks import HighActor, HighCritic
from trainer.learning.td_terms import Batch, Hyper
from trainer.learning.update import td_update

MAZE = load_maze("paper")
GUIDED = Hyper(gamma=0.99, tau=0.005, max_grad_norm=1.0, preact_penalty=0.01, guide_weight=100.0)


def _pair() -> ActorCritic:
    torch.manual_seed(3)
    return ActorCritic(HighActor(4, 1.0, [-5, 5, -5, 5], min_distance=0.5, goal_frame=True), HighCritic(4),
                       1e-3, 1e-3)


def _batch(guide: torch.Tensor | None) -> Batch:
    g = torch.Generator().manual_seed(0)
    s = torch.rand(32, 4, generator=g) * 8 - 4
    return Batch((s,), s[:, :2] + 0.5, torch.randn(32, generator=g), (s + 0.1,), torch.zeros(32), guide)


def test_the_search_keeps_the_critics_best_candidate_on_the_ring():
    cfg = TrainConfig()
    cfg.learn.high_action_search = 16
    cfg.hierarchy.min_subgoal_distance = 0.5
    agent = HDDPGAgent(cfg, 1, seed=0, workspace=MAZE.workspace.as_list())
    target = torch.tensor([0.3, -0.2])
    agent.high.critic.values = lambda s, a: -(a - target).pow(2).sum(-1)   # prefers one point
    states = torch.tensor([[0.0, 0.0, 4.5, 4.5]] * 64)
    best = agent.search.best(states, 16)
    reach = (best - states[:, HIGH_POSITION]).norm(dim=-1)
    with torch.no_grad():
        own = agent.high.actor(states)
    assert ((reach >= 0.5 - 1e-5) & (reach <= 1.0 + 1e-5)).all()
    assert ((best - target).norm(dim=-1) <= (own - target).norm(dim=-1) + 1e-6).all()   # never worse than its own
    assert (best - target).norm(dim=-1).mean() < (own - target).norm(dim=-1).mean()
    assert agent.high_update.hyper.guide_weight == cfg.learn.high_search_weight


def test_a_guide_pulls_the_actor_toward_it_on_both_paths():
    guide = _batch(None).inputs[0][:, :2] + torch.tensor([0.0, -0.8])
    eager, fused_pair, unguided = _pair(), _pair(), _pair()
    fused = FusedUpdate([fused_pair], GUIDED, bf16=False, compile=False)
    for _ in range(30):
        td_update([eager], [_batch(guide)], GUIDED)
        fused([_batch(guide)])
        td_update([unguided], [_batch(None)], GUIDED)
    s = _batch(None).inputs[0]
    with torch.no_grad():
        gap = {name: (pair.actor(s) - guide).norm(dim=-1).mean().item()
               for name, pair in (("eager", eager), ("fused", fused_pair), ("unguided", unguided))}
    assert gap["eager"] == pytest.approx(gap["fused"], rel=1e-4)
    assert gap["eager"] < 0.7 * gap["unguided"]
