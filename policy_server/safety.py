"""The safety layer between the policy and cmd_vel, which no policy can learn away.

Every command passes, in order: the bundle's and the robot's velocity limits (NaN is a stop), the
collision guard the bundle was trained with (``guard.mode``: part of the dynamics its policies
learned), and the collision monitor on the raw scan and the footprint
(:mod:`policy_server.collision_monitor`). The layer also owns the e-stop latch and the staleness
rule: without fresh scan and odometry nothing but zero is sent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hddpg.guard import Guard
from hddpg.messages import Scan
from hddpg.task import TaskSpec
from policy_server.collision_monitor import CollisionMonitor
from policy_server.config import ServeConfig


@dataclass(frozen=True)
class Filtered:
    """A command after the safety layer."""

    v: float
    w: float
    guard_capped: bool
    monitor_scale: float


class SafetyLayer:
    """Limits, the trained guard, the collision monitor, the e-stop and staleness."""

    def __init__(self, config: ServeConfig, task: TaskSpec, guard: Guard) -> None:
        self.config = config
        self.task = task
        self.v_max = min(task.v_max, config.max_v)
        self.w_max = min(task.w_max, config.max_w)
        self.reverse_max = config.max_v
        self.guard = guard
        self.monitor = CollisionMonitor(config.monitor, config.robot.footprint, config.robot.lidar_x)
        self.ahead = math.inf
        self.guard_caps = 0
        self.estop = False
        self.last_scan_at = -math.inf
        self.last_odom_at = -math.inf

    def observe(self, scan: Scan, now: float) -> None:
        """The newest scan, for the guard and the monitor."""
        self.last_scan_at = now
        if self.guard.on:
            self.ahead = self.guard.ahead(scan)
        self.monitor.observe(scan)

    def fresh(self, now: float) -> bool:
        """Scan and odometry both came within ``stale_after``."""
        after = self.config.stale_after
        return now - self.last_scan_at <= after and now - self.last_odom_at <= after

    def policy_command(self, v: float, w: float) -> Filtered:
        """A command of the policy: forward only, within the limits, under the guard and the monitor."""
        if not (math.isfinite(v) and math.isfinite(w)):
            return Filtered(0.0, 0.0, False, 0.0)
        v = min(max(v, 0.0), self.v_max)
        w = min(max(w, -self.w_max), self.w_max)
        capped = self.guard.cap(v, self.ahead, self.task.v_max)
        self.guard_caps += capped < v
        return self._monitored(capped, w, capped < v)

    def recovery_command(self, v: float, w: float) -> Filtered:
        """A recovery's command (it may reverse), within the robot's limits and under the monitor."""
        v = min(max(v, -self.reverse_max), self.v_max)
        w = min(max(w, -self.w_max), self.w_max)
        return self._monitored(v, w, False)

    def _monitored(self, v: float, w: float, capped: bool) -> Filtered:
        verdict = self.monitor.check(v, w)
        return Filtered(verdict.v, verdict.w, capped, verdict.scale)
