"""DDPG (Lillicrap et al. 2015, https://arxiv.org/abs/1509.02971): the flat baseline.

The actor sees the low-level state with the final goal in place of a subgoal; exploration is
Ornstein-Uhlenbeck noise on the normalised action (theta 0.15, sigma 0.1), as in the authors'
baseline; one critic, no target smoothing (:func:`trainer.learning.update.td_update`).
"""

from __future__ import annotations

import numpy as np
import torch

from trainer.learning.acting import act
from trainer.learning.actor_critic import ActorCritic
from trainer.config import TrainConfig
from trainer.algos.flat_agent import FlatAgent
from trainer.learning.update import Update


class DDPGAgent(FlatAgent):
    """The flat DDPG baseline."""

    name = "ddpg"
    STATE = (*FlatAgent.STATE, "ac")
    NETWORKS = ("ac",)
    """The learned networks (with their targets and optimisers) a warm start takes over."""

    def __init__(self, cfg: TrainConfig, n_envs: int, seed: int, workspace: list[float]) -> None:
        super().__init__(cfg, n_envs, seed, workspace)
        lc = cfg.learn
        self.ac = ActorCritic(*self.networks(), lc.lr_actor, lc.lr_critic)
        self.update = Update(cfg, [self.ac], device=self.device)

    def choose(self, obs: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
        return act(self.ac.actor, obs, goal)

    def update_step(self) -> dict[str, float]:
        return self.update([self.sample()])[0]

    def policies(self) -> dict[str, torch.nn.Module]:
        return {"low": self.ac.actor}
