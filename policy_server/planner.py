"""The subgoal planner: the bundle's high level, the subgoal filter on the map, and the
recoveries' replans.

A subgoal falls due as the trainer's rule says (:func:`hddpg.task.subgoal_due`: none yet,
reached, or ``subgoal.steps`` policy steps on it). The high level proposes it from the map-frame
pose and goal (a map-aware one from the map around the robot, :mod:`hddpg.map_view`); it is
clipped to the subgoal radius and the workspace and, with a map and the filter on, replaced by its
clear part as training did (:func:`hddpg.sight.clear_subgoal`). A flat bundle has no planner: the
goal is its target.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from hddpg.messages import Odom
from hddpg.observation import high_observation
from hddpg.sight import Sight, clear_subgoal, shortest_subgoal
from hddpg.task import TaskSpec, Workspace, clip_subgoal, subgoal_due
from policy_server.bundle import Bundle

Point = tuple[float, float]


class SubgoalPlanner:
    """The current subgoal toward the goal, and how it came."""

    def __init__(self, bundle: Bundle, workspace: Workspace, snap: float) -> None:
        self.bundle = bundle
        self.task: TaskSpec = bundle.task
        self.workspace = workspace
        self.snap = snap
        self.subgoal: Point | None = None
        self.steps_on_subgoal = 0
        self.high_runs = 0
        self.cut = 0
        self.imposed = 0

    def replan(self) -> None:
        """Forget the subgoal: the high level proposes a new one at the next step."""
        self.subgoal, self.steps_on_subgoal = None, 0

    def impose(self, subgoal: Point) -> None:
        """Follow ``subgoal`` (a recovery's) for one subgoal period, then the high level again."""
        self.subgoal, self.steps_on_subgoal = subgoal, 0
        self.imposed += 1

    def target(self, pose: Odom, goal: Point, sight: Sight | None,
               map_state: Callable[[], np.ndarray | None] | None = None) -> tuple[Point, bool]:
        """The point the low level drives to at ``pose``, and whether the high level ran for it.
        A map-aware high level (``bundle.map_view``) takes ``map_state()``; until that is known (no
        map or no goal field yet) the robot holds where it stands."""
        if not self.bundle.hierarchical:
            return goal, False
        ran = False
        if subgoal_due(self.subgoal, self.steps_on_subgoal, pose.x, pose.y, self.task):
            state = high_observation(pose, goal) if self.bundle.map_view is None else map_state and map_state()
            if state is None:
                return (pose.x, pose.y), False
            proposal = self.bundle.high(state[None])[0]
            subgoal = (clip_subgoal(pose.x, pose.y, proposal, self.task, self.workspace)
                       if np.all(np.isfinite(proposal)) else (pose.x, pose.y))
            if sight is not None:
                clear = clear_subgoal(sight, (pose.x, pose.y), subgoal, shortest_subgoal(self.task.reach_radius),
                                      goal, self.task.reach_radius, self.snap)
                self.cut += clear != subgoal
                subgoal = clear
            self.subgoal, self.steps_on_subgoal = subgoal, 0
            self.high_runs += 1
            ran = True
        assert self.subgoal is not None
        return self.subgoal, ran

    def stepped(self) -> None:
        """One policy step was taken toward the subgoal."""
        self.steps_on_subgoal += 1
