"""A short episode fed to an agent by hand, without a sim: frames along a line, ending in a collision."""

from __future__ import annotations

import numpy as np

from hddpg.messages import Odom
from hddpg.observation import Beams
from trainer.config import TrainConfig
from trainer.runtime.env import Frame


def frame(x: float, event: str | None = None) -> Frame:
    """The robot at (x, 0) toward the goal (2, 0), every beam 1.5 m."""
    return Frame(beams=Beams(np.full(10, 1.5), 0, 0), odom=Odom(0, x, 0.0, 0.0, 0.0, 0.0), prev_action=(0.0, 0.0),
                 goal=(2.0, 0.0), spec=TrainConfig().obs.spec(), event=event)


def collision_episode(agent, steps: int = 12) -> None:
    """``steps`` steps of 5 cm in environment 0, the last a collision, learning after each."""
    agent.start_episode(0, frame(0.0))
    for k in range(steps):
        now, nxt = frame(0.05 * k), frame(0.05 * (k + 1), event="collision" if k == steps - 1 else None)
        agent.observe(0, now, agent.act(0, now), -8.0, nxt, k == steps - 1)
        agent.learn(1)
    agent.end_episode(0)
