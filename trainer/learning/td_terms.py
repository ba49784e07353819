"""What both paths of the off-policy update share (:mod:`trainer.learning.update`, eager, and
:mod:`trainer.learning.fused_update`, compiled): a pair's minibatch, the update's constants, the terms
of its target and losses, and the target-policy smoothing noise."""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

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


def smoothing_noise(batch: int, scale: torch.Tensor, noise: float, clip: float,
                    generator: torch.Generator) -> torch.Tensor:
    """Target-policy smoothing noise: clipped Gaussian noise in normalised units, scaled to (v, w)."""
    eps = torch.randn((batch, 2), generator=generator).to(scale.device)
    return torch.clamp(eps * noise, -clip, clip) * scale


def configured_smoothing(cfg: TrainConfig, scale: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """A batch of target-policy smoothing noise as the config sets it (``learn.batch_size``,
    ``noise.smoothing_noise``, ``noise.smoothing_clip``)."""
    return smoothing_noise(cfg.learn.batch_size, scale, cfg.noise.smoothing_noise, cfg.noise.smoothing_clip, generator)
