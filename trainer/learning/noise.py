"""Exploration noise: Ornstein-Uhlenbeck action noise (the DDPG and D4PG baselines) and adaptive
parameter-space noise (HDDPG, Plappert et al. 2017, https://arxiv.org/abs/1706.01905)."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import torch
from torch import nn


class OUNoise:
    """Temporally correlated noise: ``x += theta * (mu - x) + sigma * N(0, 1)`` per call."""

    def __init__(self, size: int, theta: float = 0.15, sigma: float = 0.1, mu: float = 0.0,
                 seed: int | None = None) -> None:
        self.theta, self.sigma, self.mu = theta, sigma, mu
        self.rng = np.random.default_rng(seed)
        self.state = np.full(size, mu, dtype=np.float64)

    def reset(self) -> None:
        """Back to the mean (at an episode start)."""
        self.state[:] = self.mu

    def __call__(self) -> np.ndarray:
        self.state += self.theta * (self.mu - self.state) + self.sigma * self.rng.standard_normal(self.state.shape)
        return self.state.copy()

    def state_dict(self) -> dict[str, Any]:
        return {"state": self.state.copy(), "rng": self.rng.bit_generator.state}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        self.state[:] = d["state"]
        self.rng.bit_generator.state = d["rng"]


def perturbable(module: nn.Module) -> list[torch.Tensor]:
    """The parameters parameter noise perturbs: weights and biases of linear layers only."""
    return [p for m in module.modules() if isinstance(m, nn.Linear) for p in (m.weight, m.bias)]


class ParameterNoise:
    """Adaptive parameter-space noise for one actor (one sigma, any number of perturbed copies).

    :meth:`perturb` writes ``actor + N(0, sigma^2)`` (every linear weight and bias) into a copy
    the agent acts with for an episode; :meth:`distance` compares clean and perturbed actions
    in normalised action space, ``d = sqrt(mean((pi(s) - pi~(s))^2))``, with ``pi~`` a fresh
    :meth:`probe` of the actor as it is; :meth:`adapt` sets ``sigma *= alpha`` if ``d <= target``
    else ``sigma /= alpha``. The next :meth:`perturb` uses the adapted sigma (``last_sigma_used``
    records the one it used).
    """

    def __init__(self, sigma: float = 0.2, target: float = 0.2, alpha: float = 1.01, seed: int = 0) -> None:
        self.sigma = sigma
        self.target = target
        self.alpha = alpha
        self.generator = torch.Generator().manual_seed(seed)
        self.last_distance = math.nan
        self.last_sigma_used = math.nan

    def perturb(self, actor: nn.Module, copy_: nn.Module) -> nn.Module:
        """Make ``copy_`` = ``actor`` + noise of the current sigma to act with; returns ``copy_``."""
        self.last_sigma_used = self.sigma
        return self.probe(actor, copy_)

    @torch.no_grad()
    def probe(self, actor: nn.Module, copy_: nn.Module) -> nn.Module:
        """Make ``copy_`` = ``actor`` + noise of the current sigma, to measure what the noise does
        to the actor as it is now (Plappert et al.); returns ``copy_``."""
        copy_.load_state_dict(actor.state_dict())
        for p in perturbable(copy_):
            p.add_(torch.randn(p.shape, generator=self.generator).to(p.device) * self.sigma)
        return copy_

    @staticmethod
    @torch.no_grad()
    def distance(clean: torch.Tensor, perturbed: torch.Tensor, scale: torch.Tensor | float) -> float:
        """RMS distance of two batches of actions in normalised action space."""
        return float(torch.sqrt(torch.mean(((clean - perturbed) / scale) ** 2)))

    def adapt(self, distance: float) -> float:
        """Grow sigma when the policies are close, shrink it when far; returns the new sigma."""
        self.last_distance = distance
        self.sigma = self.sigma * self.alpha if distance <= self.target else self.sigma / self.alpha
        return self.sigma

    def state_dict(self) -> dict[str, Any]:
        return {"sigma": self.sigma, "generator": self.generator.get_state(),
                "last_distance": self.last_distance}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        self.sigma = d["sigma"]
        self.generator.set_state(d["generator"])
        self.last_distance = d["last_distance"]


def actor_copies(actor: nn.Module, n: int) -> list[nn.Module]:
    """``n`` gradient-free copies of an actor to perturb, one per environment."""
    return [copy.deepcopy(actor).requires_grad_(False) for _ in range(n)]
