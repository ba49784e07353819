"""TD3 (Fujimoto et al. 2018, https://arxiv.org/abs/1802.09477) on the flat task: one actor, a
twin critic whose smaller value is the target, target-policy smoothing, and the actor (and the
targets) updated every ``learn.policy_delay`` critic updates; Gaussian exploration noise
(``noise.gaussian_sigma`` on the normalised action). Everything else is the flat baselines'.
"""

from __future__ import annotations

import numpy as np
import torch

from trainer.learning.acting import act
from trainer.learning.actor_critic import ActorCritic
from trainer.config import TrainConfig
from trainer.algos.flat_agent import FlatAgent
from trainer.learning.noise import OUNoise
from trainer.learning.td_terms import configured_smoothing
from trainer.learning.update import Update


class GaussianNoise(OUNoise):
    """Uncorrelated action noise, ``sigma * N(0, 1)`` per call."""

    def __init__(self, size: int, sigma: float = 0.1, seed: int | None = None) -> None:
        super().__init__(size, theta=1.0, sigma=sigma, seed=seed)

    def __call__(self) -> np.ndarray:
        self.state[:] = self.sigma * self.rng.standard_normal(self.state.shape)
        return self.state.copy()


class TD3Agent(FlatAgent):
    """Twin-delayed DDPG."""

    name = "td3"
    STATE = (*FlatAgent.STATE, "ac", "generator")
    NETWORKS = ("ac",)

    def __init__(self, cfg: TrainConfig, n_envs: int, seed: int, workspace: list[float]) -> None:
        super().__init__(cfg, n_envs, seed, workspace)
        lc = cfg.learn
        self.ac = ActorCritic(*self.networks(twin=True), lc.lr_actor, lc.lr_critic)
        self.generator = torch.Generator().manual_seed(seed)
        self.update = Update(cfg, [self.ac], device=self.device)

    def exploration(self, seed: int) -> GaussianNoise:
        return GaussianNoise(2, self.cfg.noise.gaussian_sigma, seed=seed)

    def choose(self, obs: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
        return act(self.ac.actor, obs, goal)

    def update_step(self) -> dict[str, float]:
        noise = configured_smoothing(self.cfg, self.ac.actor.scale, self.generator)
        delayed = (self.updates + 1) % self.cfg.learn.policy_delay == 0
        return self.update([self.sample()], [noise], update_actor=delayed)[0]

    def policies(self) -> dict[str, torch.nn.Module]:
        return {"low": self.ac.actor}
