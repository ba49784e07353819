"""The fused update computes what the plain path computes (in float64, to rounding), for DDPG on
both HDDPG levels' networks and for D4PG's coupled pairs; its Adam state is torch's own, so a
checkpoint resumes on either path; bf16 products stay close; the compiled graph is the same
function; the device option reaches every tensor; threads divide the usable cores."""

from __future__ import annotations

import copy

import pytest
import torch

from hddpg import config as cfgmod
from trainer.learning.actor_critic import ActorCritic
from trainer.learning.compute import bf16_products, device_of, thread_count, usable_cores
from trainer.config import TrainConfig, config_file
from trainer.learning.fused_update import FusedUpdate
from trainer.learning.networks import Actor, Critic, HighActor, HighCritic, TwinCritic
from trainer.learning.td_terms import Batch, Hyper, smoothed, smoothing_noise
from trainer.learning.update import td_update

B = 32
HYPER = Hyper(gamma=0.99, tau=0.005, max_grad_norm=1.0, preact_penalty=0.01)


@pytest.fixture()
def float64():
    torch.set_default_dtype(torch.float64)
    yield
    torch.set_default_dtype(torch.float32)


def _low_pair(seed: int) -> ActorCritic:
    torch.manual_seed(seed)
    return ActorCritic(Actor(16, 2, 0.22, 1.0), Critic(16, 2, 2), 1e-3, 1e-3)


def _high_pair(seed: int) -> ActorCritic:
    torch.manual_seed(seed)
    return ActorCritic(HighActor(4, 1.0, [-5, 5, -5, 5], min_distance=0.5, goal_frame=True), HighCritic(4), 1e-3, 1e-3)


def _high_pair_features(seed: int) -> ActorCritic:
    torch.manual_seed(seed)
    ws = [-5, 5, -5, 5]
    return ActorCritic(HighActor(4, 1.0, ws, min_distance=0.5, goal_frame=True, position_features=8),
                       HighCritic(4, workspace=ws, position_features=8), 1e-3, 1e-3)


def _low_batch(g: torch.Generator) -> Batch:
    def r(*shape):
        return torch.randn(*shape, generator=g)
    goal = r(B, 2)
    return Batch((r(B, 16), goal), torch.rand(B, 2, generator=g), r(B), (r(B, 16), goal),
                 (torch.rand(B, generator=g) < 0.1).to(torch.get_default_dtype()))


def _params(ac: ActorCritic) -> list[torch.Tensor]:
    return [p for m in (ac.actor, ac.critic, ac.actor_target, ac.critic_target) for p in m.parameters()]


def _max_diff(a: ActorCritic, b: ActorCritic) -> float:
    return max((p - q).abs().max().item() for p, q in zip(_params(a), _params(b)))


def _plain(ac: ActorCritic, b: Batch) -> dict[str, float]:
    return td_update([ac], [b], HYPER)[0]


@pytest.mark.parametrize("make", [_low_pair, _high_pair, _high_pair_features], ids=["low", "high", "high-features"])
def test_the_fused_update_is_the_plain_update(float64, make):
    plain = make(1)
    fused_pair = copy.deepcopy(plain)
    fused = FusedUpdate([fused_pair], HYPER, bf16=False, compile=False)
    g = torch.Generator().manual_seed(0)
    for _ in range(20):
        b = _low_batch(g)
        if make is not _low_pair:
            b = Batch((b.inputs[0][:, :4],), b.action, b.reward, (b.next_inputs[0][:, :4],), b.done)
        want = _plain(plain, b)
        got = fused([b])[0]
    assert _max_diff(plain, fused_pair) < 1e-12
    assert got == pytest.approx(want, rel=1e-9)
    # the Adam state is torch's: the plain path continues from the fused one's checkpoint
    resumed = make(2)
    resumed.load_state_dict(copy.deepcopy(fused_pair.state_dict()))  # as from a checkpoint file
    b = _low_batch(g) if make is _low_pair else Batch((torch.randn(B, 4),), torch.randn(B, 2), torch.randn(B),
                                                       (torch.randn(B, 4),), torch.zeros(B))
    _plain(resumed, b)
    fused([b])
    assert _max_diff(resumed, fused_pair) < 1e-12


def _plain_d4pg(pairs, batches, noises):
    """The D4PG loop as trainer/algos/d4pg.py wrote it before the update was generalised, for given
    batches and noise draws: the reference of both update paths."""
    from trainer.learning.actor_critic import frozen, optimise
    import torch.nn.functional as F

    for pair, b, eps in zip(pairs, batches, noises):
        with torch.no_grad():
            scale = pair.actor.scale
            low = torch.stack([torch.zeros_like(scale[0]), -scale[1]])
            a_next = torch.clamp(pair.actor_target(*b.next_inputs) + eps, low, scale)
            q1, q2 = (p.critic_target(*b.next_inputs, a_next) for p in pairs)
            y = b.reward + HYPER.gamma * (1.0 - b.done) * torch.minimum(q1, q2)
        loss = F.mse_loss(pair.critic(*b.inputs, b.action), y)
        optimise(pair.critic_opt, loss, pair.critic, HYPER.max_grad_norm)
        with frozen(pair.critic):
            action, u = pair.actor.act_and_preactivation(*b.inputs)
            actor_loss = -pair.critic(*b.inputs, action).mean() + HYPER.preact_penalty * u.pow(2).mean()
        optimise(pair.actor_opt, actor_loss, pair.actor, HYPER.max_grad_norm)
        pair.soft_update(HYPER.tau)


D4PG = Hyper(**{**HYPER.__dict__, "min_over_pairs": True})


def _against_the_loop(make_update) -> float:
    """Ten D4PG updates by the loop and by ``make_update(pairs)`` on copies of the same pairs,
    the same batches and noise draws; the largest parameter difference after them."""
    loop = (_low_pair(1), _low_pair(2))
    other = copy.deepcopy(loop)
    update = make_update(other)
    g = torch.Generator().manual_seed(0)
    scale = loop[0].actor.scale
    for _ in range(10):
        batches = [_low_batch(g), _low_batch(g)]
        noises = [smoothing_noise(B, scale, 0.2, 0.5, g) for _ in batches]
        _plain_d4pg(loop, batches, noises)
        update(batches, noises)
    return max(_max_diff(p, q) for p, q in zip(loop, other))


def test_the_general_update_is_the_d4pg_loop_bit_for_bit():
    """In float32, bit for bit: the generalised update changed no D4PG training."""
    assert _against_the_loop(lambda pairs: lambda b, n: td_update(pairs, b, D4PG, n)) == 0.0


def test_the_fused_d4pg_update_is_the_plain_loop(float64):
    assert _against_the_loop(lambda pairs: FusedUpdate(pairs, D4PG, bf16=False, compile=False)) < 1e-12


def _twin_pair(seed: int) -> ActorCritic:
    torch.manual_seed(seed)
    return ActorCritic(Actor(16, 2, 0.22, 1.0), TwinCritic(16, 2, 2), 1e-3, 1e-3)


def test_the_fused_td3_update_is_the_eager_one_with_its_delay(float64):
    eager = _twin_pair(1)
    fused_pair = copy.deepcopy(eager)
    fused = FusedUpdate([fused_pair], HYPER, bf16=False, compile=False)
    g = torch.Generator().manual_seed(0)
    for k in range(8):
        b, noise = _low_batch(g), smoothing_noise(B, eager.actor.scale, 0.2, 0.5, g)
        want = td_update([eager], [b], HYPER, [noise], update_actor=k % 2 == 1)[0]
        got = fused([b], [noise], update_actor=k % 2 == 1)[0]
        assert got == pytest.approx(want, rel=1e-9) and ("actor_loss" in got) == (k % 2 == 1)
    assert _max_diff(eager, fused_pair) < 1e-12


def test_the_smoothed_target_action_stays_inside_the_limits():
    scale = torch.tensor([0.22, 1.0])
    a = smoothed(torch.tensor([[0.21, 0.95], [0.01, -0.95]]), torch.tensor([[0.05, 0.1], [-0.05, -0.1]]), scale)
    assert torch.allclose(a, torch.tensor([[0.22, 1.0], [0.0, -1.0]]))


def test_compiled_and_bf16_updates_stay_with_the_plain_one():
    """Compiled (fp32) to float rounding; bf16 products within a few percent in the losses."""
    plain = _low_pair(1)
    compiled_pair, bf16_pair = copy.deepcopy(plain), copy.deepcopy(plain)
    compiled = FusedUpdate([compiled_pair], HYPER, bf16=False, compile=True)
    bf16 = FusedUpdate([bf16_pair], HYPER, bf16=True, compile=True)
    g = torch.Generator().manual_seed(0)
    for _ in range(5):
        b = _low_batch(g)
        want = _plain(plain, b)
        got, low = compiled([b])[0], bf16([b])[0]
    assert got["critic_loss"] == pytest.approx(want["critic_loss"], rel=1e-4)
    assert low["critic_loss"] == pytest.approx(want["critic_loss"], rel=0.05)
    assert low["q_mean"] == pytest.approx(want["q_mean"], abs=0.05)
    assert all(p.dtype == torch.float32 for p in _params(bf16_pair))  # fp32 master weights


def test_the_device_option_reaches_every_tensor_of_every_agent(tmp_path):
    from trainer.algos.agent import make_agent

    for algo in ("hddpg", "ddpg", "d4pg", "td3"):
        cfg = cfgmod.load(TrainConfig, [config_file(algo, 1)], ["run.device=cpu", "learn.update_path=plain"])
        agent = make_agent(cfg, 1, 0, [-5.0, 5.0, -5.0, 5.0])
        device = device_of(cfg.run.device)
        tensors = [t for v in vars(agent).values() for t in _tensors_of(v)]
        assert tensors and all(t.device == device for t in tensors), algo


def _tensors_of(value):
    if isinstance(value, torch.Tensor):
        yield value
    elif isinstance(value, torch.nn.Module):
        yield from value.parameters()
        yield from value.buffers()
    elif isinstance(value, ActorCritic):
        for m in (value.actor, value.critic, value.actor_target, value.critic_target):
            yield from _tensors_of(m)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _tensors_of(v)


def test_auto_compiles_only_trials_long_enough_to_pay_back():
    from trainer.learning.compute import uses_fused_update

    def cfg(*sets):
        return cfgmod.load(TrainConfig, [config_file("hddpg", 1)], list(sets))

    assert uses_fused_update(cfg("learn.update_path=auto"))            # 400 episodes x 500 steps
    assert not uses_fused_update(cfg("learn.update_path=auto", "run.episodes=4", "run.max_steps=120"))
    assert not uses_fused_update(cfg("learn.update_path=auto", "run.step_budget=3000"))
    assert not uses_fused_update(cfg())                                # the default: plain
    assert uses_fused_update(cfg("run.step_budget=3000", "learn.update_path=fused"))
    assert not uses_fused_update(cfg("learn.update_path=plain"))


def test_threads_take_this_processs_share_of_the_cores():
    assert thread_count(3) == 3
    assert thread_count(0) == max(1, usable_cores() - 1)
    assert thread_count(0, parallel=usable_cores()) == 1
    assert thread_count(0, parallel=100) == 1


def test_bf16_products_follow_the_setting_and_the_hardware():
    cpu = torch.device("cpu")
    assert bf16_products("bf16", cpu) and not bf16_products("fp32", cpu)
    from trainer.learning.compute import cpu_has_amx_bf16

    assert bf16_products("auto", cpu) == cpu_has_amx_bf16()


def test_bf16_on_a_cpu_that_emulates_it_is_warned_of(monkeypatch, caplog):
    import trainer.learning.compute

    cpu = torch.device("cpu")
    monkeypatch.setattr(trainer.learning.compute, "cpu_has_amx_bf16", lambda: False)
    with caplog.at_level("WARNING", logger="trainer"):
        assert bf16_products("bf16", cpu) and not bf16_products("auto", cpu)
    assert [r.getMessage() for r in caplog.records if "emulated" in r.getMessage()][0].startswith(
        "learn.matmul_dtype: bf16 on a CPU without AMX-BF16")
    caplog.clear()
    monkeypatch.setattr(trainer.learning.compute, "cpu_has_amx_bf16", lambda: True)
    with caplog.at_level("WARNING", logger="trainer"):
        assert bf16_products("bf16", cpu)
    assert not caplog.records
