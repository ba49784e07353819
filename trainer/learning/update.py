"""The one off-policy actor-critic update every algorithm here calls (DDPG, D4PG, TD3 and both
levels of HDDPG), generalised the way Stable-Baselines3 writes DDPG as a setting of TD3.

For each actor-critic pair, on its own batch:

1. target: ``y = r + gamma * (1 - done) * min Q'(s', a')`` with ``a' = pi'(s')`` plus the
   optional target-policy smoothing noise, clipped to the actor's limits; the minimum is over the
   critic's heads (a twin critic, TD3) and, with ``min_over_pairs``, over every pair's target
   critic (D4PG);
2. critic: minimise the sum over its heads of ``(Q(s, a) - y)^2``;
3. actor (when ``update_actor``: TD3 delays it): maximise the first head of ``Q(s, pi(s))``,
   minus ``preact_penalty`` times the mean square of the heads' inputs (0 in the paper; a small
   value keeps sigmoid and tanh out of saturation, where their gradient vanishes), minus
   ``guide_weight`` times the squared distance to the batch's ``guide`` actions where it has
   them (the high level's sampled search, ``learn.high_action_search``);
4. both targets move by ``tau`` (with the actor's step).

Both gradient norms are clipped to ``max_grad_norm``. Pairs are updated one after another, so a
later pair's target sees the earlier pair's moved target critic. :class:`Update` runs this
eager path or its compiled twin (:mod:`trainer.fused_update`, the same mathematics as one graph).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import torch
import torch.nn.functional as F

from trainer.actor_critic import ActorCritic, frozen, optimise
from trainer.compute import bf16_products, uses_fused_update
from trainer.config import TrainConfig


@dataclass(frozen=True)
class Batch:
    """One pair's minibatch: what the actor takes (``(obs, goal)`` or ``(state,)``), the action,
    the (scaled) reward, the next inputs and the done flag."""

    inputs: tuple[torch.Tensor, ...]
    action: torch.Tensor
    reward: torch.Tensor
    next_inputs: tuple[torch.Tensor, ...]
    done: torch.Tensor
    guide: torch.Tensor | None = None
    """Actions the actor is also pulled toward (the best of a sampled search), or None."""

    @classmethod
    def low(cls, fields: dict[str, torch.Tensor], reward_scale: float, device: torch.device) -> "Batch":
        """The low-level (or flat) batch from sampled buffer fields (``LOW_FIELDS``)."""
        b = to_device(fields, device)
        return cls((b["obs"], b["goal"]), b["action"], b["reward"] * reward_scale, (b["next_obs"], b["goal"]),
                   b["done"])

    @classmethod
    def high(cls, fields: dict[str, torch.Tensor], reward_scale: float, device: torch.device) -> "Batch":
        """The high-level batch: state, (corrected) subgoal, reward, next state, done."""
        b = to_device(fields, device)
        return cls((b["state"],), b["subgoal"], b["reward"] * reward_scale, (b["next_state"],), b["done"],
                   b.get("guide"))


def to_device(fields: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    """Sampled (and relabelled) buffer fields on the learning device."""
    return {k: v.to(device, non_blocking=True) for k, v in fields.items()}


@dataclass(frozen=True)
class Hyper:
    """The update's constants."""

    gamma: float
    tau: float
    max_grad_norm: float
    preact_penalty: float
    min_over_pairs: bool = False  # D4PG: the target is the minimum over every pair's target critic
    guide_weight: float = 0.0


def guide_loss(action: torch.Tensor, guide: torch.Tensor | None, weight: float) -> torch.Tensor | float:
    """The actor's pull toward its batch's guide actions: ``weight`` times the mean squared distance."""
    if guide is None or weight == 0.0:
        return 0.0
    return weight * (action - guide).pow(2).sum(-1).mean()


def lowest(q: torch.Tensor) -> torch.Tensor:
    """A critic's value: its only head, or the minimum over its heads (B, H) -> (B,)."""
    return q.amin(-1) if q.dim() == 2 else q


def first_head(q: torch.Tensor) -> torch.Tensor:
    """The head the actor follows: the first of a multi-head critic (TD3's Q1)."""
    return q[..., 0] if q.dim() == 2 else q


def head_loss(q: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """The critic's loss: the mean squared error of each head, summed over heads."""
    if q.dim() == 1:
        return F.mse_loss(q, target)
    return sum(F.mse_loss(q[:, h], target) for h in range(q.shape[1]))  # type: ignore[return-value]


def smoothed(action: torch.Tensor, noise: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """A target action plus smoothing noise, back inside [0, v_max] x [-w_max, w_max]."""
    low = torch.stack([torch.zeros_like(scale[0]), -scale[1]])
    return torch.clamp(action + noise, low, scale)


def td_update(pairs: Sequence[ActorCritic], batches: Sequence[Batch], hyper: Hyper,
              target_noise: Sequence[torch.Tensor | None] | None = None, *, update_actor: bool = True
              ) -> list[dict[str, float]]:
    """One update of each pair on its batch, eagerly (module docstring); per pair its losses,
    gradient norms and mean Q (the actor's entries only when it was updated)."""
    noise = list(target_noise) if target_noise is not None else [None] * len(pairs)
    outs = []
    for ac, b, eps in zip(pairs, batches, noise):
        with torch.no_grad():
            next_action = ac.actor_target(*b.next_inputs)
            if eps is not None:
                next_action = smoothed(next_action, eps, ac.actor.scale)
            critics = [p.critic_target for p in pairs] if hyper.min_over_pairs else [ac.critic_target]
            values = [lowest(c(*b.next_inputs, next_action)) for c in critics]
            next_q = values[0] if len(values) == 1 else torch.stack(values).amin(0)
            target = b.reward + hyper.gamma * (1.0 - b.done) * next_q
        q = ac.critic(*b.inputs, b.action)
        critic_loss = head_loss(q, target)
        out = {"critic_loss": critic_loss.item(), "q_mean": q.mean().item(),
               "critic_grad_norm": optimise(ac.critic_opt, critic_loss, ac.critic, hyper.max_grad_norm)}
        if update_actor:
            with frozen(ac.critic):
                action, u = ac.actor.act_and_preactivation(*b.inputs)
                actor_loss = -first_head(ac.critic(*b.inputs, action)).mean()
                if hyper.preact_penalty > 0.0:
                    actor_loss = actor_loss + hyper.preact_penalty * u.pow(2).mean()
                actor_loss = actor_loss + guide_loss(action, b.guide, hyper.guide_weight)
            out["actor_grad_norm"] = optimise(ac.actor_opt, actor_loss, ac.actor, hyper.max_grad_norm)
            out["actor_loss"] = actor_loss.item()
            ac.soft_update(hyper.tau)
        outs.append(out)
    return outs


def configured_smoothing(cfg: TrainConfig, scale: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """A batch of target-policy smoothing noise as the config sets it (``learn.batch_size``,
    ``noise.smoothing_noise``, ``noise.smoothing_clip``)."""
    return smoothing_noise(cfg.learn.batch_size, scale, cfg.noise.smoothing_noise, cfg.noise.smoothing_clip, generator)


def smoothing_noise(batch: int, scale: torch.Tensor, noise: float, clip: float,
                    generator: torch.Generator) -> torch.Tensor:
    """Target-policy smoothing noise: clipped Gaussian noise in normalised units, scaled to (v, w)."""
    eps = torch.randn((batch, 2), generator=generator).to(scale.device)
    return torch.clamp(eps * noise, -clip, clip) * scale


class Update:
    """The update of a learner's pairs, eager or fused and compiled (``learn.update_path``,
    :mod:`trainer.compute`)."""

    def __init__(self, cfg: TrainConfig, pairs: Sequence[ActorCritic], *, min_over_pairs: bool = False,
                 device: torch.device, gamma: float | None = None, guide_weight: float = 0.0) -> None:
        """``gamma``: the discount, if not ``learn.gamma``; ``guide_weight``: the pull toward a
        batch's guide actions."""
        lc = cfg.learn
        self.pairs = list(pairs)
        self.hyper = Hyper(gamma=lc.gamma if gamma is None else gamma, tau=lc.tau, max_grad_norm=lc.max_grad_norm,
                           preact_penalty=lc.preact_penalty, min_over_pairs=min_over_pairs, guide_weight=guide_weight)
        self.fused = None
        if uses_fused_update(cfg):
            from trainer.fused_update import FusedUpdate

            self.fused = FusedUpdate(self.pairs, self.hyper, bf16=bf16_products(lc.matmul_dtype, device), compile=True)

    def __call__(self, batches: Sequence[Batch], target_noise: Sequence[torch.Tensor | None] | None = None,
                 *, update_actor: bool = True) -> list[dict[str, float]]:
        if self.fused is not None:
            return self.fused(batches, target_noise, update_actor=update_actor)
        return td_update(self.pairs, batches, self.hyper, target_noise, update_actor=update_actor)

    @property
    def compile_s(self) -> float:
        """Seconds spent compiling (0 on the eager path)."""
        return self.fused.compile_s if self.fused is not None else 0.0
