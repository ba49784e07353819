"""D4PG in the paper's own sense: DDPG with two actors and two critics (not distributional D4PG).

- Acting: both actors propose an action; the one whose own critic scores it higher is executed,
  plus Ornstein-Uhlenbeck noise as in the DDPG baseline.
- Learning: each pair i is updated on its own batch against
  ``y = r + gamma * (1 - done) * min(Q1'(s', a'_i), Q2'(s', a'_i))`` where
  ``a'_i = pi'_i(s') + clip(N(0, 0.2), -0.5, 0.5)`` in normalised action space, clipped to the
  action limits (target-policy smoothing); actor i maximises Q_i(s, pi_i(s)).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from trainer.actor_critic import ActorCritic, frozen, optimise
from trainer.buffers import LOW_FIELDS
from trainer.compute import fused_update
from trainer.config import TrainConfig
from trainer.ddpg import FlatAgent, act, low_batch, low_networks, to_device


def smoothing_noise(batch: int, scale: torch.Tensor, noise: float, clip: float,
                    generator: torch.Generator) -> torch.Tensor:
    """Target-policy smoothing: clipped Gaussian noise in normalised units, scaled to (v, w)."""
    eps = torch.randn((batch, 2), generator=generator).to(scale.device)
    return torch.clamp(eps * noise, -clip, clip) * scale


def smoothed_target_action(ac: ActorCritic, next_obs: torch.Tensor, goal: torch.Tensor,
                           scale: torch.Tensor, noise: float, clip: float,
                           generator: torch.Generator) -> torch.Tensor:
    """pi'(s') plus clipped Gaussian noise (in normalised units), inside the action limits."""
    a = ac.actor_target(next_obs, goal)
    low = torch.stack([torch.zeros_like(scale[0]), -scale[1]])
    return torch.clamp(a + smoothing_noise(a.shape[0], scale, noise, clip, generator), low, scale)


def d4pg_target(pairs: tuple[ActorCritic, ActorCritic], next_obs: torch.Tensor, goal: torch.Tensor,
                next_action: torch.Tensor, reward: torch.Tensor, done: torch.Tensor,
                gamma: float) -> torch.Tensor:
    """r + gamma * (1 - done) * min over both target critics of Q'(s', a')."""
    with torch.no_grad():
        q1 = pairs[0].critic_target(next_obs, goal, next_action)
        q2 = pairs[1].critic_target(next_obs, goal, next_action)
        return reward + gamma * (1.0 - done) * torch.minimum(q1, q2)


class ChosenAction(torch.nn.Module):
    """The deterministic D4PG policy as one module (what evaluation runs and export writes as
    one graph): both actors propose, each proposal is scored by its own actor's critic, and the
    higher-scored one is the action (the first actor's on a tie)."""

    def __init__(self, actors: Sequence[torch.nn.Module], critics: Sequence[torch.nn.Module]) -> None:
        super().__init__()
        self.actors = torch.nn.ModuleList(actors)
        self.critics = torch.nn.ModuleList(critics)

    def forward(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        a1, a2 = (actor(state, goal) for actor in self.actors)
        q1, q2 = (critic(state, goal, a) for critic, a in zip(self.critics, (a1, a2)))
        return torch.where((q1 >= q2).unsqueeze(-1), a1, a2)


class D4PGAgent(FlatAgent):
    """The double-actor, double-critic baseline."""

    name = "d4pg"

    def __init__(self, cfg: TrainConfig, n_envs: int, seed: int) -> None:
        super().__init__(cfg, n_envs, seed)
        lc = cfg.learn
        self.pairs = tuple(ActorCritic(*low_networks(cfg, self.device), lc.lr_actor, lc.lr_critic) for _ in range(2))
        self.generator = torch.Generator().manual_seed(seed)
        self.fused = fused_update(cfg, self.pairs, min_over_critics=True, device=self.device)
        self.device_scale = self.scale.to(self.device)
        self.policy = ChosenAction([p.actor for p in self.pairs], [p.critic for p in self.pairs])

    def choose(self, obs: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
        """The action of the actor whose own critic values it higher."""
        return act(self.policy, obs, goal)

    def learn(self, new_steps: int) -> dict[str, float]:
        """The updates ``new_steps`` collected steps pay for (each updates both pairs)."""
        lc, nc = self.cfg.learn, self.cfg.noise
        out: dict[str, float] = {}
        for _ in range(self.due(new_steps)):
            if self.fused is not None:
                out = self._fused_step()
                self.updates += 1
                continue
            for i, pair in enumerate(self.pairs):
                b = to_device(self.buffer.tensors(self.buffer.sample_indices(lc.batch_size, self.rng), LOW_FIELDS),
                              self.device)
                with torch.no_grad():
                    a_next = smoothed_target_action(pair, b["next_obs"], b["goal"], self.device_scale,
                                                    nc.smoothing_noise, nc.smoothing_clip, self.generator)
                y = d4pg_target(self.pairs, b["next_obs"], b["goal"], a_next, b["reward"] * lc.reward_scale,
                                b["done"], lc.gamma)
                q = pair.critic(b["obs"], b["goal"], b["action"])
                critic_loss = F.mse_loss(q, y)
                optimise(pair.critic_opt, critic_loss, pair.critic, lc.max_grad_norm)
                with frozen(pair.critic):
                    action, u = pair.actor.act_and_preactivation(b["obs"], b["goal"])
                    actor_loss = -pair.critic(b["obs"], b["goal"], action).mean() + lc.preact_penalty * u.pow(2).mean()
                optimise(pair.actor_opt, actor_loss, pair.actor, lc.max_grad_norm)
                pair.soft_update(lc.tau)
                out[f"critic{i + 1}_loss"] = critic_loss.item()
                out[f"actor{i + 1}_loss"] = actor_loss.item()
            self.updates += 1
        return out

    def _fused_step(self) -> dict[str, float]:
        """Both pairs' updates as one compiled graph (the same batches and noise draws, in the same
        order, as the plain loop)."""
        lc, nc = self.cfg.learn, self.cfg.noise
        batches, noises = [], []
        for _ in self.pairs:
            b = self.buffer.tensors(self.buffer.sample_indices(lc.batch_size, self.rng), LOW_FIELDS)
            batches.append(low_batch(to_device(b, self.device), lc.reward_scale))
            noises.append(smoothing_noise(lc.batch_size, self.device_scale, nc.smoothing_noise, nc.smoothing_clip,
                                          self.generator))
        outs = self.fused(batches, noises)
        return {f"{k}{i + 1}_loss": o[f"{k}_loss"] for i, o in enumerate(outs) for k in ("critic", "actor")}

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "pairs": [p.state_dict() for p in self.pairs],
                "generator": self.generator.get_state()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        for p, s in zip(self.pairs, state["pairs"]):
            p.load_state_dict(s)
        self.generator.set_state(state["generator"])

    def policies(self) -> dict[str, torch.nn.Module]:
        """The deterministic networks to evaluate and export: both actors and the critics that
        choose between them, as one module."""
        return {"low": self.policy}
