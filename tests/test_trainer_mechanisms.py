"""Each learning mechanism of the trainer, with exact expectations (no bridge needed)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch

from hddpg.messages import Odom
from hddpg.observation import Beams, ObservationSpec, low_observation
from trainer.learning.actor_critic import ActorCritic, UpdateSchedule, optimise
from trainer.learning.buffers import HighBuffer, ReplayBuffer, Segment, low_spec
from trainer.config import TrainConfig
from trainer.hierarchy.correction import candidate_subgoals, off_policy_correction, rebuild_low_obs
from trainer.learning.networks import TwinCritic, low_actor, low_networks
from trainer.learning.td_terms import Batch, Hyper
from trainer.learning.update import td_update
from trainer.runtime.env import Frame
from trainer.algos.hddpg import HDDPGAgent
from trainer.learning.networks import Actor, Critic, HighActor
from trainer.learning.noise import OUNoise, ParameterNoise, perturbable

SPEC = ObservationSpec()
WS = [-4.7, 4.7, -4.7, 4.7]
SCALE = torch.tensor([0.22, 1.0])


def _frame(x, y, yaw, goal=(-2.5, 2.5), prev=(0.0, 0.0), event=None, beams=1.0):
    b = Beams(np.full(10, beams), 0, 0)
    return Frame(beams=b, odom=Odom(0, x, y, yaw, 0.0, 0.0), prev_action=prev, goal=goal, spec=SPEC,
                 event=event)


# ---------------------------------------------------------------- networks
def test_xavier_uniform_weights_and_small_biases():
    torch.manual_seed(0)
    actor = Actor(16, 2, 0.22, 1.0)
    for layer in [m for m in actor.modules() if isinstance(m, torch.nn.Linear)]:
        bound = math.sqrt(6.0 / (layer.in_features + layer.out_features))
        assert layer.weight.abs().max() <= bound
        assert layer.weight.abs().max() > 0.9 * bound
        assert torch.all(layer.bias == 0.01)


def test_actor_heads_respect_the_policy_limits():
    actor = Actor(16, 2, 0.22, 1.0)
    with torch.no_grad():
        out = actor(torch.randn(1000, 16) * 50, torch.randn(1000, 2) * 50)
    assert out[:, 0].min() >= 0 and out[:, 0].max() <= 0.22
    assert out[:, 1].abs().max() <= 1.0


def test_high_actor_proposes_within_the_radius_and_the_workspace():
    actor = HighActor(4, 1.0, WS)
    for p in actor.parameters():
        torch.nn.init.normal_(p, std=3.0)
    state = torch.cat([torch.rand(2000, 2) * 9.4 - 4.7, torch.zeros(2000, 2)], dim=1)
    with torch.no_grad():
        sub = actor(state)
    assert torch.linalg.vector_norm(sub - state[:, :2], dim=1).max() <= 1.0 + 1e-5
    assert sub.min() >= -4.7 and sub.max() <= 4.7


def test_critic_has_a_branch_per_input():
    critic = Critic(16, 2, 2)
    assert (critic.state.out_features, critic.goal.out_features, critic.action.out_features) == (125, 125, 125)
    assert critic(torch.zeros(5, 16), torch.zeros(5, 2), torch.zeros(5, 2)).shape == (5,)


# ---------------------------------------------------------------- DDPG machinery
def test_target_networks_move_by_tau():
    ac = ActorCritic(Actor(16, 2, 0.22, 1.0), Critic(16, 2), 1e-3, 1e-3)
    with torch.no_grad():
        for p in list(ac.actor.parameters()) + list(ac.critic.parameters()):
            p.add_(1.0)
    before = [p.clone() for p in ac.actor_target.parameters()]
    online = [p.clone() for p in ac.actor.parameters()]
    ac.soft_update(0.005)
    for b, o, t in zip(before, online, ac.actor_target.parameters()):
        assert torch.allclose(t, 0.995 * b + 0.005 * o, atol=1e-7)


def test_gradient_norms_are_clipped():
    critic = Critic(16, 2)
    opt = torch.optim.SGD(critic.parameters(), lr=0.0)
    loss = critic(torch.randn(64, 16), torch.randn(64, 2), torch.randn(64, 2)).pow(2).mean() * 1e6
    before = optimise(opt, loss, critic, max_norm=1.0)
    after = torch.linalg.vector_norm(torch.stack([p.grad.norm() for p in critic.parameters()]))
    assert before > 100.0
    assert after == pytest.approx(1.0, rel=1e-4)


def test_ddpg_update_uses_the_bellman_target():
    torch.manual_seed(0)
    ac = ActorCritic(Actor(16, 2, 0.22, 1.0), Critic(16, 2), 1e-3, 1e-3)
    obs, goal, act = torch.randn(8, 16), torch.randn(8, 2), torch.rand(8, 2) * SCALE
    reward, done = torch.randn(8), torch.tensor([0.0, 1.0] * 4)
    with torch.no_grad():
        expected = reward + 0.99 * (1 - done) * ac.critic_target(obs, goal, ac.actor_target(obs, goal))
        q = ac.critic(obs, goal, act)
    out = td_update([ac], [Batch((obs, goal), act, reward, (obs, goal), done)],
                    Hyper(gamma=0.99, tau=0.005, max_grad_norm=1e9, preact_penalty=0.0))[0]
    assert out["critic_loss"] == pytest.approx(float(((q - expected) ** 2).mean()), rel=1e-5)


def _answering(critic: torch.nn.Module, value: float) -> None:
    """Make a (target) critic answer ``value`` everywhere."""
    last = critic.head[-1]
    torch.nn.init.zeros_(last.weight)
    torch.nn.init.constant_(last.bias, value)


def test_d4pg_target_takes_the_minimum_over_both_pairs_critics():
    cfg = TrainConfig()
    pairs = tuple(ActorCritic(*low_networks(16, cfg.task), 1e-3, 1e-3) for _ in range(2))
    for pair, value in zip(pairs, (5.0, -3.0)):  # target critics answer 5 and -3 everywhere
        _answering(pair.critic_target, value)
    _answering(pairs[0].critic, 0.0)
    b = Batch((torch.randn(4, 16), torch.randn(4, 2)), torch.rand(4, 2), torch.ones(4),
              (torch.randn(4, 16), torch.randn(4, 2)), torch.tensor([0.0, 0.0, 1.0, 0.0]))
    loss = td_update(pairs, [b, b], Hyper(0.9, 0.005, 1e9, 0.0, min_over_pairs=True),
                     update_actor=False)[0]["critic_loss"]
    y = torch.tensor([1 - 2.7, 1 - 2.7, 1.0, 1 - 2.7])
    assert loss == pytest.approx(float((y ** 2).mean()), rel=1e-6)


def test_td3_target_takes_the_smaller_twin_and_both_heads_learn():
    cfg = TrainConfig()
    ac = ActorCritic(low_actor(16, cfg.task), TwinCritic(16, 2), 1e-3, 1e-3)
    _answering(ac.critic_target.q1, 5.0)
    _answering(ac.critic_target.q2, -3.0)
    _answering(ac.critic.q1, 0.0)
    _answering(ac.critic.q2, 0.0)
    b = Batch((torch.randn(4, 16), torch.randn(4, 2)), torch.rand(4, 2), torch.ones(4),
              (torch.randn(4, 16), torch.randn(4, 2)), torch.tensor([0.0, 0.0, 1.0, 0.0]))
    before = copy.deepcopy(ac.actor.state_dict())
    out = td_update([ac], [b], Hyper(0.9, 0.005, 1e9, 0.0), update_actor=False)[0]
    y = torch.tensor([1 - 2.7, 1 - 2.7, 1.0, 1 - 2.7])
    assert out["critic_loss"] == pytest.approx(2 * float((y ** 2).mean()), rel=1e-6)  # both heads regress to y
    assert "actor_loss" not in out  # the delayed actor kept still
    assert all(torch.equal(before[k], v) for k, v in ac.actor.state_dict().items())


def test_update_schedule_pays_fractional_ratios():
    s = UpdateSchedule(0.25)
    assert [s.due(1) for _ in range(8)] == [0, 0, 0, 1, 0, 0, 0, 1]
    assert UpdateSchedule(1.0).due(3) == 3


# ---------------------------------------------------------------- noise
def test_ou_noise_is_mean_reverting_and_resets():
    ou = OUNoise(2, theta=0.15, sigma=0.1, seed=1)
    xs = np.array([ou() for _ in range(5000)])
    assert abs(xs.mean()) < 0.05 and 0.1 < xs.std() < 0.3
    ou.reset()
    assert list(ou.state) == [0.0, 0.0]


def test_parameter_noise_sigma_grows_when_close_and_shrinks_when_far():
    pn = ParameterNoise(sigma=0.2, target=0.2, alpha=1.01)
    assert pn.adapt(0.1) == pytest.approx(0.202)
    assert pn.adapt(0.2) == pytest.approx(0.20402)
    assert pn.adapt(0.5) == pytest.approx(0.202)


def test_parameter_noise_perturbs_linear_layers_with_the_current_sigma():
    actor = Actor(16, 2, 0.22, 1.0)
    copy_ = copy.deepcopy(actor)
    pn = ParameterNoise(sigma=0.05, seed=3)
    pn.perturb(actor, copy_)
    diffs = torch.cat([(a - b).flatten() for a, b in zip(perturbable(copy_), perturbable(actor))])
    assert diffs.std().item() == pytest.approx(0.05, rel=0.05)


def test_the_adapted_sigma_is_the_one_used_to_perturb():
    cfg = TrainConfig()
    agent = HDDPGAgent(cfg, 1, seed=0, workspace=WS)
    agent.start_episode(0, _frame(0.5, 0.5, 0.0))
    assert agent.low_noise.last_sigma_used == 0.2
    for _ in range(300):  # fill the buffers a little so the distance can be measured
        agent.low_buffer.add(obs=np.random.rand(16).astype(np.float32), goal=(0.0, 0.0),
                             action=(0.1, 0.0), reward=0.0, next_obs=np.zeros(16, np.float32),
                             done=0.0, pose=(0.0, 0.0, 0.0))
    agent.end_episode(0)
    new = agent.sigma()["sigma_low"]
    assert new in (pytest.approx(0.2 * 1.01), pytest.approx(0.2 / 1.01))
    agent.start_episode(0, _frame(0.5, 0.5, 0.0))
    assert agent.low_noise.last_sigma_used == new
    diffs = torch.cat([(a - b).flatten() for a, b in
                       zip(perturbable(agent.low_copies[0]), perturbable(agent.low.actor))])
    assert diffs.std().item() == pytest.approx(new, rel=0.05)



def test_the_sigma_adapts_to_what_the_noise_does_not_to_what_the_actor_learned():
    cfg = TrainConfig()
    cfg.noise.param_sigma = 0.001
    agent = HDDPGAgent(cfg, 1, seed=0, workspace=WS)
    agent.start_episode(0, _frame(0.5, 0.5, 0.0))  # the copy acted with: sigma 0.001
    for _ in range(300):
        agent.low_buffer.add(obs=np.random.rand(16).astype(np.float32), goal=(0.5, 0.5),
                             action=(0.1, 0.0), reward=0.0, next_obs=np.zeros(16, np.float32),
                             done=0.0, pose=(0.0, 0.0, 0.0))
    with torch.no_grad():  # as if the episode's updates had moved the actor far
        for p in agent.low.actor.parameters():
            p.add_(0.3 * torch.randn_like(p))
    agent.end_episode(0)
    sigma = agent.sigma()["sigma_low"]
    assert sigma == pytest.approx(0.001 * 1.01)  # a fresh probe at 0.001 is close: sigma grows
    assert agent.low_noise.last_sigma_used == 0.001  # probing does not count as acting

# ---------------------------------------------------------------- hierarchy
def test_hierarchical_rewards_and_segments():
    cfg = TrainConfig()
    agent = HDDPGAgent(cfg, 1, seed=0, workspace=WS)
    f0 = _frame(0.0, 0.0, 0.0)
    agent.start_episode(0, f0)
    agent.act(0, f0)
    agent.segments[0].subgoal = (1.0, 0.0)
    agent.segments[0].start_state = f0.high_obs
    f1 = _frame(0.1, 0.0, 0.0)
    r1 = agent.observe(0, f0, np.array([0.2, 0.0]), 0.0, f1, False)
    assert r1 == pytest.approx(20 * 0.1)
    f2 = _frame(0.05, 0.0, 0.0)
    assert agent.observe(0, f1, np.array([0.0, 0.0]), 0.0, f2, False) == -8
    f3 = _frame(0.85, 0.0, 0.0)  # within 0.2 m of the subgoal: reached
    assert agent.observe(0, f2, np.array([0.2, 0.0]), 0.0, f3, False) == 100
    assert len(agent.high_buffer) == 1 and agent.segments[0].needs_subgoal
    h = agent.high_buffer.data
    assert h["reward"][0] == pytest.approx(0.4 * (2.0 - 8 + 100))
    assert h["done"][0] == 0.0 and h["seg_len"][0] == 3
    low = agent.low_buffer.data
    assert list(low["done"][:3]) == [0.0, 0.0, 1.0]  # reaching the subgoal ends the low episode
    # a collision closes the segment with r^h = -500
    agent.act(0, f3)
    agent.segments[0].subgoal = (1.5, 0.0)
    f4 = _frame(0.9, 0.0, 0.0, event="collision")
    assert agent.observe(0, f3, np.array([0.2, 0.0]), 0.0, f4, True) == -500
    assert h["reward"][1] == pytest.approx(-500 + 0.4 * -500) and h["done"][1] == 1.0


def test_a_new_subgoal_after_100_steps():
    agent = HDDPGAgent(TrainConfig(), 1, seed=0, workspace=WS)
    f = _frame(0.0, 0.0, 0.0)
    agent.start_episode(0, f)
    agent.act(0, f)
    agent.segments[0].subgoal = (0.0, 0.9)
    for k in range(100):
        assert not agent.segments[0].needs_subgoal
        agent.observe(0, f, np.array([0.0, 0.0]), 0.0, f, False)
    assert agent.segments[0].needs_subgoal and agent.high_buffer.data["seg_len"][0] == 100


# ---------------------------------------------------------------- off-policy correction
def _segment_under(actor, subgoal, poses, goal=(-2.5, 2.5)):
    """A segment whose actions the actor took toward ``subgoal`` from ``poses``."""
    obs, acts = [], []
    for i, (x, y, yaw) in enumerate(poses):
        prev = (0.1, 0.05 * i)
        o = low_observation(Beams(np.linspace(0.5, 3.5, 10), 0, 0), prev, Odom(0, x, y, yaw, 0, 0),
                            subgoal, goal, SPEC)
        obs.append(o)
        with torch.no_grad():
            acts.append(actor(torch.from_numpy(o)[None], torch.tensor([subgoal], dtype=torch.float32))[0].numpy())
    return np.array(obs), np.array(poses, np.float32), np.array(acts)


def test_rebuilt_states_match_the_observation_builder():
    actor = Actor(16, 2, 0.22, 1.0)
    poses = [(0.1 * i, 0.05 * i, 0.3 * i) for i in range(6)]
    obs, pose, _ = _segment_under(actor, (1.0, 1.0), poses)
    other = (-0.5, 0.7)
    rebuilt = rebuild_low_obs(torch.from_numpy(obs)[None], torch.from_numpy(pose)[None],
                              torch.tensor([[[1.0, 1.0], list(other)]]), SPEC)
    assert torch.allclose(rebuilt[0, 0], torch.from_numpy(obs), atol=1e-5)
    direct, _, _ = _segment_under(actor, other, poses)
    assert torch.allclose(rebuilt[0, 1], torch.from_numpy(direct), atol=1e-5)


def test_candidates_include_original_and_achieved_and_stay_in_the_region():
    g = torch.Generator().manual_seed(0)
    start, end, orig = torch.tensor([[0.0, 0.0]]), torch.tensor([[0.6, 0.3]]), torch.tensor([[-0.5, 0.5]])
    c = candidate_subgoals(orig, start, end, radius=1.0, low=torch.tensor([-4.7, -4.7]),
                           high=torch.tensor([4.7, 4.7]), n_random=8, generator=g)
    assert c.shape == (1, 10, 2)
    assert torch.allclose(c[0, 0], orig[0]) and torch.allclose(c[0, 1], end[0])
    assert torch.linalg.vector_norm(c[0], dim=1).max() <= 1.0 + 1e-6


def test_correction_recovers_the_subgoal_that_generated_the_segment():
    torch.manual_seed(1)
    actor = Actor(16, 2, 0.22, 1.0)
    true_goal, stale = (0.8, 0.4), (-0.6, 0.6)
    poses = [(0.08 * i, 0.04 * i, 0.1 * i) for i in range(12)]
    _, pose, acts = _segment_under(actor, true_goal, poses)
    stale_obs, _, _ = _segment_under(actor, stale, poses)  # what the buffer stored, with the old subgoal
    seg = Segment(obs=torch.from_numpy(stale_obs)[None], pose=torch.from_numpy(pose)[None],
                  action=torch.from_numpy(acts.astype(np.float32))[None], mask=torch.ones(1, 12),
                  offset=torch.zeros(1, 2))
    best, scores = off_policy_correction(
        actor, seg, torch.tensor([stale]), torch.tensor([[0.0, 0.0]]), torch.tensor([true_goal]),
        radius=1.0, low=torch.tensor([-4.7, -4.7]), high=torch.tensor([4.7, 4.7]), scale=SCALE,
        spec=SPEC, generator=torch.Generator().manual_seed(0))
    assert best[0].tolist() == pytest.approx(list(true_goal), abs=1e-6)
    assert scores[0, 1] == pytest.approx(0.0, abs=1e-6)   # the achieved position explains it all
    assert scores[0].max() > scores[0, 0]                   # better than the stale original


def test_correction_normalises_each_action_dimension():
    """A v error of 0.22 m/s weighs as much as a w error of 1 rad/s."""
    actor = Actor(16, 2, 0.22, 1.0)
    obs, pose, acts = _segment_under(actor, (0.5, 0.5), [(0.0, 0.0, 0.0)])
    from trainer.hierarchy.correction import segment_log_likelihood
    for delta in ([0.22, 0.0], [0.0, 1.0]):
        seg = Segment(obs=torch.from_numpy(obs)[None], pose=torch.from_numpy(pose)[None],
                      action=torch.from_numpy((acts + delta).astype(np.float32))[None], mask=torch.ones(1, 1),
                      offset=torch.zeros(1, 2))
        s = segment_log_likelihood(actor, seg, torch.tensor([[[0.5, 0.5]]]), SCALE, SPEC)
        assert s.item() == pytest.approx(-0.5, abs=1e-5)



@pytest.mark.parametrize("high_gamma", [0.0, 0.5])
def test_the_high_level_discounts_with_its_own_gamma(high_gamma):
    cfg = TrainConfig()
    cfg.learn.high_gamma = high_gamma
    agent = HDDPGAgent(cfg, 1, seed=0, workspace=WS)
    assert (agent.low_update.hyper.gamma, agent.high_update.hyper.gamma) == (0.99, high_gamma)
    g = torch.Generator().manual_seed(0)
    s, a, r = torch.randn(32, 4, generator=g), torch.rand(32, 2, generator=g), torch.randn(32, generator=g)
    twins = [copy.deepcopy(agent.high) for _ in range(2)]
    for twin in twins:  # the same segments, each twin with other next states
        nxt = torch.randn(32, 4, generator=g)
        td_update([twin], [Batch((s,), a, r, (nxt,), torch.zeros(32))], agent.high_update.hyper)
    same = all(torch.equal(p, q) for p, q in zip(twins[0].critic.parameters(), twins[1].critic.parameters()))
    assert same == (high_gamma == 0.0)  # undiscounted by 0, the target is the segment's own reward

def test_relabels_are_cached_and_refreshed_after_max_age():
    cfg = TrainConfig()
    cfg.correction.max_age = 5
    agent = HDDPGAgent(cfg, 1, seed=0, workspace=WS)
    f = _frame(0.0, 0.0, 0.0)
    agent.start_episode(0, f)
    for _ in range(3):
        agent.act(0, f)
        agent.observe(0, f, np.array([0.1, 0.0]), 0.0, _frame(0.0, 0.0, 0.0, event="timeout"), False)
        agent.segments[0].needs_subgoal = True
    pos = np.array([0, 1, 2])
    agent.correction.subgoals(pos)
    assert agent.relabelled == 3
    agent.correction.subgoals(pos)
    assert agent.relabelled == 3           # cached
    agent.high_updates += 6
    agent.correction.subgoals(pos)
    assert agent.relabelled == 6           # older than max_age: recomputed


def test_high_buffer_reads_segments_back_from_the_low_buffer():
    low = ReplayBuffer(8, low_spec(16))
    ids = [low.add(obs=np.full(16, k, np.float32), goal=(0, 0), action=(k, -k), reward=0.0,
                   next_obs=np.zeros(16, np.float32), done=0.0, pose=(k, 0, 0)) for k in range(5)]
    high = HighBuffer(4, 4, max_segment=6)
    high.add_transition(low, ids[1:4], state=np.zeros(4), subgoal=(1.0, 1.0), reward=1.0,
                        next_state=np.zeros(4), done=0.0)
    seg = high.segments(np.array([0]), low)
    assert seg.mask[0].tolist() == [1, 1, 1, 0, 0, 0]
    assert seg.action[0, :3, 0].tolist() == [1, 2, 3]
    for k in range(10):  # wrap the low ring: the segment is no longer resident
        low.add(obs=np.zeros(16, np.float32), goal=(0, 0), action=(0, 0), reward=0.0,
                next_obs=np.zeros(16, np.float32), done=0.0, pose=(0, 0, 0))
    assert not low.resident(high.data["seg_first"][0])
