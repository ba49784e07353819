"""HDDPG's low-level action noise (noise.low_action_noise: ou): a low actor whose speed head has
saturated at 0 still moves while training, evaluation stays deterministic, and the noise's state
survives a checkpoint."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hddpg.config import load
from hddpg.errors import ConfigError
from hddpg.messages import Odom
from hddpg.observation import Beams
from trainer.config import TrainConfig, config_file
from trainer.runtime.env import Frame
from trainer.algos.hddpg import HDDPGAgent

WORKSPACE = [-4.7, 4.7, -4.7, 4.7]


def _agent(noise: str, seed: int = 0) -> HDDPGAgent:
    cfg = load(TrainConfig, [config_file("hddpg", 1)], [f"noise.low_action_noise={noise}"])
    agent = HDDPGAgent(cfg, 1, seed, WORKSPACE)
    speed_head = [m for m in agent.low.actor.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        speed_head.bias[0] = -30.0  # sigmoid(-30): v = 0, whatever the parameter noise does
    return agent


def _frame(x: float = 0.0) -> Frame:
    return Frame(beams=Beams(np.full(10, 1.5), 0, 0), odom=Odom(0, x, 0.0, 0.0, 0.0, 0.0), prev_action=(0.0, 0.0),
                 goal=(2.0, 0.0), spec=TrainConfig().obs.spec())


def _speeds(agent: HDDPGAgent, steps: int = 30, *, explore: bool = True) -> np.ndarray:
    agent.start_episode(0, _frame())
    return np.array([agent.act(0, _frame(), explore=explore)[0] for _ in range(steps)])


def test_a_saturated_speed_head_moves_while_training_with_ou_noise():
    agent = _agent("ou")
    training = _speeds(agent)
    assert (training > 0.01).any(), training
    assert np.all((training >= 0.0) & (training <= agent.cfg.task.v_max))
    assert np.all(_speeds(agent, explore=False) < 1e-6)  # evaluation: the clean actor alone


def test_without_it_a_saturated_speed_head_stands_still_as_in_the_paper():
    assert np.all(_speeds(_agent("none")) < 1e-6)


def test_the_noise_resumes_from_a_checkpoint_and_older_checkpoints_load():
    agent = _agent("ou", seed=3)
    _speeds(agent, 5)
    state = agent.state_dict()
    resumed = _agent("ou", seed=99)
    resumed.load_state_dict(state)
    assert np.array_equal([agent.low_action_noise[0]() for _ in range(5)],
                          [resumed.low_action_noise[0]() for _ in range(5)])
    older = {k: v for k, v in _agent("none").state_dict().items() if k != "low_action_noise"}
    plain = _agent("none")
    plain.load_state_dict(older)
    assert plain.low_action_noise == []


def test_the_low_action_noise_is_a_config_choice():
    with pytest.raises(ConfigError, match="low_action_noise"):
        load(TrainConfig, [], ["noise.low_action_noise=gaussian"])
