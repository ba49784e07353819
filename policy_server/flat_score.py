"""The flat score of the spec (section 3, "Metrics") toward the goal, one term per scan, until the
first collision (the lidar rule) or arrival: what the status reports as ``score``."""

from __future__ import annotations

from hddpg.messages import Odom
from hddpg.task import TaskSpec, distance, progress_reward, reached


class FlatScore:
    """The score of the way toward one goal."""

    def __init__(self, task: TaskSpec) -> None:
        self.task = task
        self.restart()

    def restart(self) -> None:
        """A new goal or a new odometry origin: the score starts again."""
        self.score, self.steps = 0.0, 0
        self._from: tuple[float, float] | None = None
        self._done = False

    def book(self, pose: Odom, goal: tuple[float, float] | None, collided: bool) -> None:
        """One scan's term at ``pose``."""
        if goal is None or self._done:
            return
        here = (pose.x, pose.y)
        if self._from is not None:
            arrived = reached(pose.x, pose.y, *goal, self.task)
            self.score += progress_reward(distance(*self._from, *goal), distance(*here, *goal),
                                          collided=collided, arrived=arrived, spec=self.task)
            self.steps += 1
            self._done = collided or arrived
        self._from = here
