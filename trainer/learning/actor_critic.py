"""What every DDPG-family learner shares: an actor, a critic, their targets and optimisers,
gradient-norm-clipped optimiser steps and soft target updates."""

from __future__ import annotations

import contextlib
import copy
from typing import Any, Iterator

import torch
from torch import nn


class ActorCritic:
    """An actor and a critic with target copies and Adam optimisers."""

    def __init__(self, actor: nn.Module, critic: nn.Module, lr_actor: float, lr_critic: float) -> None:
        self.actor = actor
        self.critic = critic
        self.actor_target = copy.deepcopy(actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(actor.parameters(), lr=lr_actor, foreach=True)
        self.critic_opt = torch.optim.Adam(critic.parameters(), lr=lr_critic, foreach=True)
        self._online = list(actor.parameters()) + list(critic.parameters())
        self._target = list(self.actor_target.parameters()) + list(self.critic_target.parameters())

    def soft_update(self, tau: float) -> None:
        """theta' <- (1 - tau) * theta' + tau * theta, for both targets."""
        with torch.no_grad():
            torch._foreach_lerp_(self._target, self._online, tau)

    def state_dict(self) -> dict[str, Any]:
        return {name: getattr(self, name).state_dict() for name in
                ("actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt")}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name, value in state.items():
            getattr(self, name).load_state_dict(value)


def optimise(optimiser: torch.optim.Optimizer, loss: torch.Tensor, module: nn.Module,
             max_norm: float) -> float:
    """One optimiser step on ``loss`` with the gradient norm clipped to ``max_norm``;
    returns the gradient norm before clipping."""
    optimiser.zero_grad(set_to_none=True)
    loss.backward()
    norm = torch.nn.utils.clip_grad_norm_(module.parameters(), max_norm, foreach=True)
    optimiser.step()
    return float(norm)


@contextlib.contextmanager
def frozen(module: nn.Module) -> Iterator[None]:
    """Stop gradients into ``module``'s parameters (the critic, during the actor's update)."""
    params = [p for p in module.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


class UpdateSchedule:
    """Turns collected steps into a whole number of updates at a fractional ratio
    (``learn.updates_per_step``; 1.0 = one update per step, as in the paper)."""

    def __init__(self, ratio: float) -> None:
        self.ratio = ratio
        self.credit = 0.0

    def due(self, new_steps: int) -> int:
        """Updates owed for ``new_steps`` more collected steps."""
        self.credit += new_steps * self.ratio
        n = int(self.credit)
        self.credit -= n
        return n

    def state_dict(self) -> dict[str, float]:
        return {"credit": self.credit}

    def load_state_dict(self, state: dict[str, float]) -> None:
        self.credit = float(state["credit"])
