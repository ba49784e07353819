"""The progress checker and the recoveries: a robot that makes no progress never stands still
silently.

Progress is the distance to the goal (geodesic on the map when the server has one, else
straight) falling ``recovery.min_progress`` below its best (near the goal, half of what is left
to the arrival radius). None for ``recovery.progress_timeout`` seconds of robot time starts the
next recovery of ``recovery.behaviours`` (cycling), as Nav2's behaviour tree does after its
progress checker fails:

- ``back_up``: reverse up to ``back_up_distance`` within the free space the scan shows (the
  collision monitor checks the reverse arc; a blocked back-up ends at once);
- ``spin``: turn in place by ``spin_angle`` toward the side the scan finds most open;
- ``replan``: ask the high level for a new subgoal;
- ``map_subgoal``: follow the map's shortest path toward the goal (subgoals at the farthest
  point on it within the subgoal radius that the robot sees clearly, a new one every
  ``guided_steps``) for the rest of this goal; the high level leads again at the next goal. A
  replan without a map;
- ``map_drive``: turn to the point the map's shortest path leads to within the subgoal radius (the
  one a ``map_subgoal`` recovery would follow) and drive straight to it at ``map_drive_speed``,
  without the policy, as Nav2's drive-on-heading behaviour does on a heading; the collision monitor
  ends it where it would stop it. A replan without a map.

A robot held still away from its goal for ``blocked_timeout`` seconds (the collision monitor
stopped the policy's commands, or the policy asked for no motion) escapes at once: of a few slow
motions (reversing, turning in place, arcs either way) the monitor picks the one that ends
farthest from the scan's points and lets it through for a second (a spin when it lets none
through); escapes do not count as recoveries, the progress checker bounds them. A robot that
makes no progress within twice the reach radius of its goal (the low level learned to reach
l_b, the server stops a few centimetres inside it) makes a final approach instead: it turns to
the goal and creeps to it. After ``max_recoveries`` recoveries without progress the goal is
aborted with its reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hddpg.messages import Odom, Scan
from hddpg.task import wrap_angle
from policy_server.config import RecoveryConfig

BEHAVIOURS = ("back_up", "spin", "replan", "map_subgoal", "map_drive")
ESCAPE_SECONDS = 1.0
"""How long an escape drives the motion the collision monitor chose."""
APPROACH_SPEED, APPROACH_SECONDS = 0.05, 8.0
"""The final approach: its forward speed (m/s) and how long it may take."""
STEER_LIMIT = 0.6
"""The fastest turn (rad/s) of the final approach and a map drive as they steer to their point."""

STAMP_SLACK = 1e-6
"""Seconds a timeout may fall short by. Robot times are float seconds of nanosecond stamps, and a
timeout that spans a whole number of scan periods rounds either way by the clock's offset (a
lockstep sim's clock runs on across episodes), which would move a recovery by one step."""


def timed_out(now: float, since: float, timeout: float) -> bool:
    """Whether ``timeout`` seconds of robot time have passed from ``since`` to ``now``."""
    return now - since >= timeout - STAMP_SLACK


class ProgressChecker:
    """Whether the distance to the goal fell below its best by ``min_progress`` within the timeout
    (near the goal, by half of what is left to the arrival radius: the last centimetres count)."""

    def __init__(self, config: RecoveryConfig, arrival_radius: float = 0.0) -> None:
        self.config = config
        self.arrival_radius = arrival_radius
        self.best = math.inf
        self.since: float | None = None

    def restart(self) -> None:
        """A new goal, or a recovery just ended: the clock starts again at the next update."""
        self.best, self.since = math.inf, None

    def stuck(self, distance: float, now: float) -> bool:
        """Book the distance to the goal at robot time ``now``; True when no progress for the timeout."""
        needed = min(self.config.min_progress, max((self.best - self.arrival_radius) / 2, 0.01))
        if self.since is None or distance < self.best - needed:
            self.best, self.since = min(distance, self.best), now
        return timed_out(now, self.since, self.config.progress_timeout)


@dataclass
class Manoeuvre:
    """A driving recovery in progress."""

    name: str
    start: Odom
    direction: float
    steps_left: int
    flipped: bool = False
    fixed: tuple[float, float] = (0.0, 0.0)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Where the final approach or a map drive goes, and the distance at which it has arrived."""
    speed: float = APPROACH_SPEED
    """The forward speed of the final approach or a map drive (m/s)."""

    def command(self, pose: Odom, config: RecoveryConfig) -> tuple[float, float] | None:
        """The next command, or None when done (gone far enough, turned far enough, or out of steps)."""
        self.steps_left -= 1
        if self.steps_left < 0:
            return None
        if self.name == "escape":
            return self.fixed
        if self.name in ("approach", "map_drive"):
            gx, gy, arrival = self.target
            if math.hypot(gx - pose.x, gy - pose.y) < arrival:
                return None
            error = wrap_angle(math.atan2(gy - pose.y, gx - pose.x) - pose.yaw)
            return (self.speed if abs(error) < 0.3 else 0.0), max(-STEER_LIMIT, min(STEER_LIMIT, 2.0 * error))
        if self.name == "back_up":
            if math.hypot(pose.x - self.start.x, pose.y - self.start.y) >= config.back_up_distance:
                return None
            return -config.back_up_speed, 0.0
        if abs(wrap_angle(pose.yaw - self.start.yaw)) >= config.spin_angle - 0.05:
            return None
        return 0.0, self.direction * config.spin_speed


def open_side(scan: Scan) -> float:
    """+1 when the scan's left half (counter-clockwise from the front) is more open than its right, else -1."""
    r = np.asarray(scan.ranges, dtype=np.float64)
    r = np.where(np.isfinite(r) & (r > 0), np.minimum(r, scan.range_max), scan.range_max)
    angles = np.arctan2(np.sin(scan.angle_min + scan.angle_increment * np.arange(r.size)),
                        np.cos(scan.angle_min + scan.angle_increment * np.arange(r.size)))
    left, right = r[(angles > 0) & (angles < math.pi)], r[(angles < 0) & (angles > -math.pi)]
    return 1.0 if (left.mean() if left.size else 0.0) >= (right.mean() if right.size else 0.0) else -1.0


class Recoveries:
    """Which recovery comes next, how many were used on this goal, and the one driving now."""

    def __init__(self, config: RecoveryConfig, period: float) -> None:
        unknown = sorted(set(config.behaviours) - set(BEHAVIOURS))
        if unknown or not config.behaviours:
            raise ValueError(f"recovery.behaviours: {unknown or '[]'} is not allowed: use some of {list(BEHAVIOURS)}")
        self.config = config
        self.period = period
        self.used = 0
        self.total = 0
        self.by_kind: dict[str, int] = {}
        self.seconds = 0.0
        self.guided_seconds = 0.0  # robot time driven on the map's path after a map_subgoal recovery
        self.escapes = 0
        self.active: Manoeuvre | None = None
        self.last = ""

    def new_goal(self) -> None:
        self.used, self.active, self.last = 0, None, ""

    @property
    def exhausted(self) -> bool:
        return self.used >= self.config.max_recoveries

    def next_behaviour(self, name: str | None = None) -> str:
        """Count and name the next recovery: ``name``, else the next of the configured ones (cycling)."""
        name = name or self.config.behaviours[self.used % len(self.config.behaviours)]
        self.used += 1
        self.total += 1
        self.by_kind[name] = self.by_kind.get(name, 0) + 1
        self.last = name
        return name

    def drive(self, name: str, pose: Odom, scan: Scan) -> None:
        """Start a driving recovery (back_up, spin) from ``pose``."""
        c = self.config
        seconds = c.back_up_distance / c.back_up_speed if name == "back_up" else c.spin_angle / c.spin_speed
        self.active = Manoeuvre(name, pose, open_side(scan), int(math.ceil(2 * seconds / self.period)) + 1)

    def escape(self, motion: tuple[float, float], pose: Odom) -> None:
        """Start driving ``motion`` (the collision monitor's way out) for :data:`ESCAPE_SECONDS`."""
        self.escapes += 1
        self.last = "escape"
        self.active = Manoeuvre("escape", pose, 0.0, int(round(ESCAPE_SECONDS / self.period)), fixed=motion)

    def approach(self, goal: tuple[float, float], arrival: float, pose: Odom) -> None:
        """Start the final approach: turn to the goal and creep to it, slowly and straight."""
        self.active = Manoeuvre("approach", pose, 0.0, int(round(APPROACH_SECONDS / self.period)),
                                target=(goal[0], goal[1], arrival))

    def map_drive(self, point: tuple[float, float], arrival: float, pose: Odom) -> None:
        """Start a map drive: turn to ``point`` and drive straight to it at ``map_drive_speed``, for
        at most twice the time the turn and the drive take."""
        speed = self.config.map_drive_speed
        turn = abs(wrap_angle(math.atan2(point[1] - pose.y, point[0] - pose.x) - pose.yaw)) / STEER_LIMIT
        seconds = turn + math.hypot(point[0] - pose.x, point[1] - pose.y) / speed
        self.active = Manoeuvre("map_drive", pose, 0.0, int(math.ceil(2 * seconds / self.period)) + 1,
                                target=(point[0], point[1], arrival), speed=speed)

    def command(self, pose: Odom) -> tuple[float, float] | None:
        """The active recovery's next command (None: none active, or it just ended)."""
        if self.active is None:
            return None
        cmd = self.active.command(pose, self.config)
        if cmd is None:
            self.active = None
        else:
            self.seconds += self.period
        return cmd

    def blocked(self) -> None:
        """The collision monitor stopped the active recovery's command: a spin turns the other way
        (once), a back-up ends."""
        m = self.active
        if m is None:
            return
        if m.name == "spin" and not m.flipped:
            m.direction, m.flipped = -m.direction, True
        else:
            self.active = None

    def describe(self) -> str:
        """Why the robot is recovering, for the server's log: an escape, or the behaviour tried."""
        if self.last == "escape":
            return "held still: escape"
        return f"no progress: recovery {self.last}"

    def status(self) -> dict[str, object]:
        return {"used_on_goal": self.used, "total": self.total, "by_kind": dict(self.by_kind), "escapes": self.escapes,
                "seconds": round(self.seconds, 1), "guided_seconds": round(self.guided_seconds, 1), "active": self.active.name if self.active else None}
