"""The agent contract and the registry of algorithms.

An agent acts in, and learns from, N environments at once; the collection loop
(:mod:`trainer.runtime.collect`) drives it the same way in training and in evaluation:

    start_episode(env, frame)          a reset frame: new noise, new segment
    act(env, frame, explore=...)       the (v, w) command to send
    observe(env, frame, action, reward, next_frame, terminal, store=...)
                                       the step's outcome; returns the reward it learns from
    end_episode(env)                   the episode is over (noise adaptation, hindsight)
    learn(new_steps)                   the updates these collected steps pay for

Adding an algorithm is one module with a class that satisfies :class:`Agent` (most build on
:class:`trainer.algos.flat_agent.FlatAgent`) and one line in :data:`trainer.config.ALGORITHMS`.
"""

from __future__ import annotations

import importlib
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch

from hddpg.errors import ConfigError
from trainer.config import ALGORITHMS, TrainConfig
from trainer.runtime.env import Frame


@runtime_checkable
class Agent(Protocol):
    """What the collection loop, evaluation, checkpoints and export need from an algorithm."""

    name: str
    updates: int
    """Updates of the (low-level or flat) learner so far."""

    def start_episode(self, env: int, frame: Frame) -> None: ...

    def act(self, env: int, frame: Frame, *, explore: bool = True) -> np.ndarray: ...

    def observe(self, env: int, frame: Frame, action: np.ndarray, reward: float, nxt: Frame,
                terminal: bool, *, store: bool = True) -> float: ...

    def end_episode(self, env: int) -> None: ...

    def learn(self, new_steps: int) -> dict[str, float]: ...

    def subgoal(self, env: int) -> tuple[float, float] | None:
        """The subgoal environment ``env`` follows (None for a flat agent)."""

    def sigma(self) -> dict[str, float]:
        """The exploration noise's current scale(s), for logs."""

    def episode_stats(self, env: int) -> dict[str, float]:
        """What the agent adds to an episode's log line."""

    def compile_seconds(self) -> float:
        """Seconds spent compiling fused updates."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...

    def policies(self) -> dict[str, torch.nn.Module]:
        """The deterministic networks to evaluate and export: ``low`` (and ``high``)."""


def make_agent(cfg: TrainConfig, n_envs: int, seed: int, workspace: list[float]) -> Agent:
    """The agent of ``cfg.run.algo`` for ``n_envs`` environments in a maze of ``workspace``."""
    target = ALGORITHMS.get(cfg.run.algo)
    if target is None:
        raise ConfigError(f"run.algo: {cfg.run.algo!r} is not an algorithm here; expected one of "
                          f"{', '.join(ALGORITHMS)}")
    module, cls = target.split(":")
    return getattr(importlib.import_module(module), cls)(cfg, n_envs, seed, workspace)
