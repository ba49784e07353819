"""Acting with a low-level (or flat) actor: its deterministic command for one observation,
kept inside the policy limits."""

from __future__ import annotations

import numpy as np
import torch

from trainer.config import TaskConfig


def act(actor: torch.nn.Module, obs: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
    """The actor's (v, w) for one observation (on the actor's device)."""
    device = next(actor.parameters()).device
    with torch.no_grad():
        out = actor(torch.from_numpy(obs)[None].to(device), torch.tensor([goal], dtype=torch.float32, device=device))
    return out[0].cpu().numpy().astype(np.float64)


def clip_action(action: np.ndarray, task: TaskConfig) -> np.ndarray:
    """Clip (v, w) to the policy limits [0, v_max] x [-w_max, w_max]."""
    return np.clip(action, [0.0, -task.w_max], [task.v_max, task.w_max])


def action_scale(task: TaskConfig) -> torch.Tensor:
    """(v_max, w_max): divides an action into normalised action space."""
    return torch.tensor([task.v_max, task.w_max], dtype=torch.float32)
