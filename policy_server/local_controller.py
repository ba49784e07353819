"""The local controller: the bundle's low level, from the scan's beams and the target to (v, w).

It builds the low-level observation with the trainer's own builder
(:func:`hddpg.observation.low_observation`) and remembers the last command as the next
observation's previous action. The subgoal and the goal are given in the low level's frame
(:mod:`hddpg.low_frame`: the map's, or one placed on the robot on a map far from its
origin). Its output is the policy's wish; the safety layer decides what is
sent.
"""

from __future__ import annotations

import numpy as np

from hddpg.messages import Odom
from hddpg.observation import Beams, low_observation
from policy_server.bundle import Bundle
from hddpg.low_frame import LowFrame

Point = tuple[float, float]


class LocalController:
    """The low level of one bundle."""

    def __init__(self, bundle: Bundle, frame: LowFrame) -> None:
        self.bundle = bundle
        self.frame = frame
        self.spec = bundle.obs_spec
        self.prev_action = (0.0, 0.0)
        self.nan_actions = 0

    def reset(self) -> None:
        """A stop: the next observation's previous action is zero."""
        self.prev_action = (0.0, 0.0)

    def command(self, beams: Beams, pose: Odom, target: Point, goal: Point) -> tuple[float, float]:
        """The low level's (v, w) toward ``target`` (0, 0 when the model gives NaN, counted)."""
        pose, target, goal = self.frame.view(pose, target, goal)
        obs = low_observation(beams, self.prev_action, pose, target, goal, self.spec)
        action = self.bundle.low(obs[None], np.array([target], dtype=np.float32))[0]
        if not np.all(np.isfinite(action)):
            self.nan_actions += 1
            return 0.0, 0.0
        return float(action[0]), float(action[1])

    def sent(self, v: float, w: float) -> None:
        """What was finally sent becomes the next observation's previous action."""
        self.prev_action = (v, w)
