"""When the robot recovers, and what a recovery does to the plan and to the drive.

Two triggers (:mod:`policy_server.recovery` has the behaviours): held still away from the goal
for ``recovery.blocked_timeout`` starts an escape; no progress for ``recovery.progress_timeout``
starts the next behaviour (a final approach near the goal), and once ``max_recoveries`` are used
the goal is to be aborted. A ``map_subgoal`` recovery leaves the plan to the map's shortest way
for the rest of the goal: a new subgoal on it every ``guided_steps`` or when one is reached.
"""

from __future__ import annotations

from typing import Callable

from hddpg.messages import Odom, Scan
from hddpg.task import TaskSpec, distance
from policy_server.collision_monitor import CollisionMonitor
from policy_server.config import ServeConfig
from policy_server.planner import SubgoalPlanner
from policy_server.recovery import ProgressChecker, Recoveries, timed_out

Point = tuple[float, float]
ESCAPE_TURN, ESCAPE_ARC = 0.6, 0.5
"""The turn rates (rad/s) of the escapes tried: in place, and on arcs either way."""


class RecoverySupervisor:
    """The triggers, the behaviours' effects, and the guided plan of one server."""

    def __init__(self, config: ServeConfig, task: TaskSpec, planner: SubgoalPlanner, monitor: CollisionMonitor,
                 arrival_radius: float, map_subgoal: Callable[[Odom], Point | None]) -> None:
        self.config = config.recovery
        self.period = config.control_period
        self.task = task
        self.planner = planner
        self.monitor = monitor
        self.arrival_radius = arrival_radius
        self.map_subgoal = map_subgoal
        self.progress = ProgressChecker(config.recovery, arrival_radius)
        self.recoveries = Recoveries(config.recovery, config.control_period)
        self.blocked_since: float | None = None
        self.guided = False

    def new_goal(self) -> None:
        self.progress.restart()
        self.recoveries.new_goal()
        self.blocked_since, self.guided = None, False

    def due(self, pose: Odom, scan: Scan, goal: Point, distance_left: float, now: float) -> bool:
        """Start what falls due at this policy step; True when the goal is to be aborted."""
        if not self.config.enabled or self.recoveries.active is not None:
            return False
        if self.progress.stuck(distance_left, now):
            if self.recoveries.exhausted:
                return True
            self._next(pose, scan, goal)
        elif self.blocked_since is not None and timed_out(now, self.blocked_since, self.config.blocked_timeout):
            self._escape(pose, scan)
        return False

    def book_still(self, now: float, still: bool) -> None:
        """Remember since when the robot has been sent no motion away from the goal (the monitor
        stopped the policy's command, or the policy itself asked for none)."""
        if not still:
            self.blocked_since = None
        elif self.blocked_since is None:
            self.blocked_since = now

    def guide(self, pose: Odom) -> None:
        """While a map_subgoal recovery leads: a new subgoal on the map's way when one is due."""
        if not self.guided:
            return
        self.recoveries.guided_seconds += self.period
        p = self.planner
        if p.subgoal is None or p.steps_on_subgoal >= self.config.guided_steps or \
                distance(pose.x, pose.y, *p.subgoal) < self.task.reach_radius:
            subgoal = self.map_subgoal(pose)
            if subgoal is None:
                self.guided = False
                p.replan()
            else:
                p.impose(subgoal)

    def _escape(self, pose: Odom, scan: Scan) -> None:
        """The way out the monitor finds (a spin when there is none); escapes do not count toward
        ``max_recoveries``: the progress checker bounds them."""
        self.blocked_since = None
        s = self.config.back_up_speed
        way_out = self.monitor.escape([(-s, 0.0), (-s, ESCAPE_ARC), (-s, -ESCAPE_ARC), (0.0, ESCAPE_TURN),
                                       (0.0, -ESCAPE_TURN), (s, ESCAPE_ARC), (s, -ESCAPE_ARC)], duration=1.0)
        if way_out:
            self.recoveries.escape(way_out, pose)
        else:
            self.recoveries.drive("spin", pose, scan)

    def _next(self, pose: Odom, scan: Scan, goal: Point) -> None:
        """The next behaviour for a robot that makes no progress (the final approach near its goal)."""
        self.progress.restart()
        self.blocked_since = None
        if distance(pose.x, pose.y, *goal) < 2 * self.task.reach_radius:
            self.recoveries.next_behaviour("approach")
            self.recoveries.approach(goal, self.arrival_radius, pose)
            return
        name = self.recoveries.next_behaviour()
        point = self.map_subgoal(pose) if name in ("map_subgoal", "map_drive") else None
        if name == "map_subgoal" and point is not None:
            self.guided = True
            self.planner.replan()
            self.guide(pose)
        elif name == "map_drive" and point is not None:
            self.planner.replan()
            self.recoveries.map_drive(point, self.task.reach_radius, pose)
        elif name in ("replan", "map_subgoal", "map_drive"):
            self.planner.replan()
        else:
            self.recoveries.drive(name, pose, scan)
