"""D4PG in the paper's own sense: DDPG with two actors and two critics (not distributional D4PG).

- Acting: both actors propose an action; the one whose own critic scores it higher is executed,
  plus Ornstein-Uhlenbeck noise as in the DDPG baseline.
- Learning: each pair i is updated on its own batch against
  ``y = r + gamma * (1 - done) * min(Q1'(s', a'_i), Q2'(s', a'_i))`` where
  ``a'_i = pi'_i(s') + clip(N(0, 0.2), -0.5, 0.5)`` in normalised action space, clipped to the
  action limits (target-policy smoothing); actor i maximises Q_i(s, pi_i(s))
  (:func:`trainer.learning.update.td_update` with ``min_over_pairs``).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch

from trainer.learning.acting import act
from trainer.learning.actor_critic import ActorCritic
from trainer.config import TrainConfig
from trainer.algos.flat_agent import FlatAgent
from trainer.learning.td_terms import configured_smoothing
from trainer.learning.update import Update


class ChosenAction(torch.nn.Module):
    """The deterministic D4PG policy as one module (what evaluation runs and export writes as
    one graph): both actors propose, each proposal is scored by its own actor's critic, and the
    higher-scored one is the action (the first actor's on a tie)."""

    def __init__(self, actors: Sequence[torch.nn.Module], critics: Sequence[torch.nn.Module]) -> None:
        super().__init__()
        self.actors = torch.nn.ModuleList(actors)
        self.critics = torch.nn.ModuleList(critics)

    def proposals(self, state: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Both actors' actions (2, B, 2) and the values their own critics give them (2, B)."""
        actions = [actor(state, goal) for actor in self.actors]
        values = [critic(state, goal, a) for critic, a in zip(self.critics, actions)]
        return torch.stack(actions), torch.stack(values)

    def forward(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        actions, values = self.proposals(state, goal)
        return torch.where((values[0] >= values[1]).unsqueeze(-1), actions[0], actions[1])


class D4PGAgent(FlatAgent):
    """The double-actor, double-critic baseline."""

    name = "d4pg"
    STATE = (*FlatAgent.STATE, "pairs", "generator")
    NETWORKS = ("pairs",)

    def __init__(self, cfg: TrainConfig, n_envs: int, seed: int, workspace: list[float]) -> None:
        super().__init__(cfg, n_envs, seed, workspace)
        lc = cfg.learn
        self.pairs = tuple(ActorCritic(*self.networks(), lc.lr_actor, lc.lr_critic)
                           for _ in range(2))
        self.generator = torch.Generator().manual_seed(seed)
        self.update = Update(cfg, self.pairs, min_over_pairs=True, device=self.device)
        self.policy = ChosenAction([p.actor for p in self.pairs], [p.critic for p in self.pairs])

    def choose(self, obs: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
        """The action of the actor whose own critic values it higher."""
        return act(self.policy, obs, goal)

    def update_step(self) -> dict[str, float]:
        """Both pairs, each on its own batch with its own smoothing noise."""
        batches = [self.sample() for _ in self.pairs]
        noises = [configured_smoothing(self.cfg, self.pairs[0].actor.scale, self.generator) for _ in self.pairs]
        outs = self.update(batches, noises)
        return {f"{k}{i + 1}_loss": o[f"{k}_loss"] for i, o in enumerate(outs) for k in ("critic", "actor")}

    def policies(self) -> dict[str, torch.nn.Module]:
        """Both actors and the critics that choose between them, as one module."""
        return {"low": self.policy}
