"""TensorBoard event files of a training trial, written into the trial's folder.

``tensorboard --logdir runs/`` then shows every trial of every run (``hddpg_s1/trial_0``, ...).
The x axis of every scalar is the trial's environment steps.

- ``low/*`` (the flat agents: ``learn/*``) and ``high/*``: what the agent's ``learn`` returned for
  its last update (critic and actor losses, mean Q, gradient norms before clipping), logged once
  every ``every`` updates: the agents hand over numbers they computed anyway, and nothing here
  touches the networks, so logging never slows an update;
- ``train/SR``, ``train/AS``: the trial's success rate and average score so far, per episode;
- ``episode/*``: each episode's score, return, length, path length and event;
- ``noise/*``: the exploration sigmas after each episode;
- ``speed/steps_per_s``: environment steps per second since the previous episode's end;
- ``eval/*``: each periodic evaluation's eval_sr, AS, collisions and time-outs (``run.eval_every``);
- ``curriculum/max_cells``, ``curriculum/max_metres``: the curriculum's bound per episode (``anywhere.grow``; 0: none).

The writer is torch's ``SummaryWriter`` (the ``tensorboard`` package, in the ``train`` extra).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Mapping

HIGH_PREFIX = "high_"


def update_tag(key: str, hierarchical: bool) -> str:
    """The TensorBoard tag of one of ``learn``'s scalars: ``high_q_mean`` -> ``high/q_mean``,
    ``critic_loss`` -> ``low/critic_loss`` (``learn/critic_loss`` for a flat agent)."""
    if key.startswith(HIGH_PREFIX):
        return f"high/{key[len(HIGH_PREFIX):]}"
    return f"{'low' if hierarchical else 'learn'}/{key}"


class TrainingBoard:
    """The event files of one trial; ``every`` 0 writes none."""

    def __init__(self, folder: Path, *, every: int, hierarchical: bool) -> None:
        self.every = every
        self.hierarchical = hierarchical
        self._writer = None
        self._next_update = 0
        self._last: tuple[int, float] | None = None
        if every > 0:
            from torch.utils.tensorboard import SummaryWriter

            self._writer = SummaryWriter(log_dir=str(folder), flush_secs=10)

    def learned(self, scalars: Mapping[str, Any], updates: int, steps: int) -> None:
        """After ``agent.learn``: its scalars (floats or 0-d tensors), once every ``every`` updates."""
        if self._writer is None or not scalars or updates < self._next_update:
            return
        self._next_update = updates + self.every
        for key, value in scalars.items():
            self._writer.add_scalar(update_tag(key, self.hierarchical), float(value), steps)

    def episode(self, record: Mapping[str, Any], sigma: Mapping[str, float], *, average_score: float) -> None:
        """After an episode: ``record`` is its line of episodes.jsonl."""
        if self._writer is None:
            return
        w, steps = self._writer, int(record["total_steps"])
        w.add_scalar("train/SR", float(record["train_sr"]), steps)
        w.add_scalar("train/AS", average_score, steps)
        for key in ("score", "return", "steps", "path_length"):
            w.add_scalar(f"episode/{key}", float(record[key]), steps)
        for key in ("success", "collision", "timeout"):
            w.add_scalar(f"episode/{key}", float(bool(record[key])), steps)
        for key, value in sigma.items():
            w.add_scalar(f"noise/{key}", float(value), steps)
        for key in ("max_cells", "max_metres"):
            if key in record:
                w.add_scalar(f"curriculum/{key}", float(record[key]), steps)
        now = time.monotonic()
        if self._last is not None and now > self._last[1]:
            w.add_scalar("speed/steps_per_s", (steps - self._last[0]) / (now - self._last[1]), steps)
        self._last = (steps, now)

    def evaluation(self, result: Mapping[str, Any]) -> None:
        """After a periodic evaluation (:mod:`trainer.evaluation.periodic_eval`)."""
        if self._writer is None:
            return
        steps = int(result["total_steps"])
        for key, tag in (("eval_sr", "SR"), ("as", "AS"), ("collisions", "collisions"), ("timeouts", "timeouts")):
            self._writer.add_scalar(f"eval/{tag}", float(result[key]), steps)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
