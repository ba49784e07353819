"""The agent contract: every registered algorithm satisfies it, an unknown one is refused with
the known ones named, and an agent's state survives a save and a load."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hddpg.config import load
from hddpg.errors import ConfigError
from hddpg.messages import Odom
from hddpg.observation import Beams
from trainer.algos.agent import Agent, make_agent
from trainer.config import ALGORITHMS, ALGOS, TrainConfig, config_file
from trainer.runtime.env import Frame

WORKSPACE = [-4.7, 4.7, -4.7, 4.7]


def _agent(algo: str, seed: int = 0) -> Agent:
    cfg = load(TrainConfig, [config_file(algo, 1)], ["learn.batch_size=8", "learn.update_path=plain"])
    return make_agent(cfg, 2, seed, WORKSPACE)


def _frame(x: float, event: str | None = None) -> Frame:
    cfg = TrainConfig()
    return Frame(beams=Beams(np.full(10, 1.5), 0, 0), odom=Odom(0, x, 0.0, 0.0, 0.0, 0.0), prev_action=(0.0, 0.0),
                 goal=(2.0, 0.0), spec=cfg.obs.spec(), event=event)


def test_the_registry_is_the_config_choices_and_refuses_the_unknown():
    assert ALGOS == tuple(ALGORITHMS) == ("hddpg", "ddpg", "d4pg", "td3")
    cfg = TrainConfig()
    cfg.run.algo = "sac"
    with pytest.raises(ConfigError, match="'sac' is not an algorithm here; expected one of hddpg, ddpg, d4pg, td3"):
        make_agent(cfg, 1, 0, WORKSPACE)


@pytest.mark.parametrize("algo", ALGOS)
def test_every_algorithm_keeps_the_contract_and_its_state_round_trips(algo: str):
    agent = _agent(algo)
    assert isinstance(agent, Agent) and agent.name == algo
    # a short episode in two environments, learning as it goes
    for env in range(2):
        agent.start_episode(env, _frame(0.0))
    for k in range(12):
        for env in range(2):
            frame, nxt = _frame(0.05 * k), _frame(0.05 * (k + 1), event="collision" if k == 11 else None)
            action = agent.act(env, frame)
            assert action.shape == (2,) and 0.0 <= action[0] <= 0.22 and abs(action[1]) <= 1.0
            agent.observe(env, frame, action, -8.0, nxt, k == 11)
        agent.learn(2)
    for env in range(2):
        agent.end_episode(env)
    assert agent.updates > 0
    restored = _agent(algo, seed=5)
    restored.load_state_dict(agent.state_dict())
    assert restored.updates == agent.updates
    for name, module in agent.policies().items():
        theirs = restored.policies()[name].state_dict()
        assert all(torch.equal(v, theirs[k]) for k, v in module.state_dict().items()), name
    # the random streams continue where they were: both act the same from here on
    frame = _frame(0.3)
    for a in (agent, restored):
        a.start_episode(0, frame)
    assert np.array_equal(agent.act(0, frame), restored.act(0, frame))


@pytest.mark.parametrize("algo", ALGOS)
def test_a_checkpoint_of_the_trainer_before_the_contract_still_loads(algo: str):
    """Before agents saved their state by attribute name, the update schedules kept only their
    credit (HDDPG's as a (low, high) pair) and HDDPG did not save its adaptation counter."""
    agent = _agent(algo)
    for env in range(2):
        agent.start_episode(env, _frame(0.0))
    agent.learn(3)
    state = agent.state_dict()
    if algo == "hddpg":
        old = {k: v for k, v in state.items() if k not in ("low_schedule", "high_schedule", "steps_since_adapt")}
        old["credit"] = (state["low_schedule"]["credit"], state["high_schedule"]["credit"])
    else:
        old = {k: v for k, v in state.items() if k != "schedule"}
        old["credit"] = state["schedule"]["credit"]
    restored = _agent(algo, seed=5)
    restored.load_state_dict(old)
    assert restored.state_dict().keys() == state.keys()


def test_a_foreign_agent_state_is_refused_naming_the_checkpoint(tmp_path):
    from trainer.runtime.checkpoint import CheckpointError, restore

    with pytest.raises(CheckpointError, match=r"ckpt.pt: its agent state has no 'buffer'; it holds high, low"):
        restore(_agent("ddpg"), {"low": {}, "high": {}}, tmp_path / "ckpt.pt")


def test_the_low_critic_warmup_teaches_the_critic_and_leaves_the_actor_as_it_is():
    cfg = load(TrainConfig, [config_file("hddpg", 1)],
               ["learn.batch_size=8", "learn.update_path=plain", "learn.low_critic_warmup=1000"])
    agent = make_agent(cfg, 1, 0, WORKSPACE)
    before = {k: v.clone() for k, v in agent.low.actor.state_dict().items()}
    critic = {k: v.clone() for k, v in agent.low.critic.state_dict().items()}
    target = {k: v.clone() for k, v in agent.low.critic_target.state_dict().items()}
    agent.start_episode(0, _frame(0.0))
    for k in range(12):
        frame, nxt = _frame(0.05 * k), _frame(0.05 * (k + 1))
        agent.observe(0, frame, agent.act(0, frame), -8.0, nxt, False)
        agent.learn(1)
    assert 0 < agent.updates < 1000
    assert all(torch.equal(v, before[k]) for k, v in agent.low.actor.state_dict().items())
    assert not all(torch.equal(v, critic[k]) for k, v in agent.low.critic.state_dict().items())
    assert not all(torch.equal(v, target[k]) for k, v in agent.low.critic_target.state_dict().items())
