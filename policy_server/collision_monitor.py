"""The collision monitor: every command checked against the raw scan and the robot's footprint.

Separate from the policy, as Nav2's ``collision_monitor`` is from its controller, and in the
spirit of its "approach" model: the command (v, w) is followed forward in time along its arc,
the footprint (``robot.footprint`` in base_footprint) carried with it, and the first moment any
scan point comes nearer the body than ``monitor.margin`` is the time to collision. A command
whose time to collision is shorter than ``monitor.time_before_collision`` is scaled down (v and
w together, so the arc stays the same) until, kept up, it would take that long; below
``monitor.min_scale`` the robot stops. Turning in place is checked the same way, so the
Waffle's rear corners (0.25 m from its wheel axis) do not swing into a wall. A robot already
nearer a point than the margin may move as long as no point comes nearer than the nearest is
now, so it can always move away, and turn where it stands if that brings nothing nearer.

The scan is the only input: no map, no pose, nothing a wrong map or a drifting odometry can
change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hddpg.messages import Scan
from policy_server.config import MonitorConfig

STEPS = 24
"""Points in time along a command's arc, over the horizon, at which the footprint is checked."""


@dataclass(frozen=True)
class Verdict:
    """What the monitor made of one command."""

    v: float
    w: float
    scale: float
    """The share of the asked command let through (1: untouched, 0: stopped)."""
    time_to_collision: float
    """Seconds along the asked command until the body would come within the margin (inf: none)."""


class CollisionMonitor:
    """Slows or stops commands that would bring the footprint into the scan's points."""

    def __init__(self, config: MonitorConfig, footprint: list[float] | tuple[float, ...], lidar_x: float) -> None:
        if len(footprint) != 4 or not (footprint[0] < footprint[1] and footprint[2] < footprint[3]):
            raise ValueError(f"robot.footprint must be [x_min, x_max, y_min, y_max] with min < max, got {footprint}")
        self.config = config
        self.box = np.asarray(footprint, dtype=np.float64)
        self.lidar_x = float(lidar_x)
        self.points = np.zeros((0, 2))
        self.checked = 0
        self.slowed = 0
        self.stopped = 0

    @property
    def on(self) -> bool:
        return self.config.enabled

    def observe(self, scan: Scan) -> None:
        """Take the newest scan's valid points (base_footprint frame) as the obstacles."""
        r = np.asarray(scan.ranges, dtype=np.float64)
        angles = scan.angle_min + scan.angle_increment * np.arange(r.size)
        lo = max(float(scan.range_min), 0.0)
        hi = float(scan.range_max) if math.isfinite(scan.range_max) and scan.range_max > 0 else math.inf
        valid = np.isfinite(r) & (r > lo) & (r <= hi)
        r, a = r[valid], angles[valid]
        self.points = np.column_stack([self.lidar_x + r * np.cos(a), r * np.sin(a)])

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Each point's distance (m) from the footprint's outline, negative inside it; points (..., 2)."""
        x_min, x_max, y_min, y_max = self.box
        dx = np.maximum(x_min - points[..., 0], points[..., 0] - x_max)
        dy = np.maximum(y_min - points[..., 1], points[..., 1] - y_max)
        outside = np.hypot(np.maximum(dx, 0.0), np.maximum(dy, 0.0))
        return np.where((dx > 0) | (dy > 0), outside, np.maximum(dx, dy))

    def _near(self, v: float, horizon: float) -> np.ndarray:
        """The scan's points a motion at speed ``v`` could reach within ``horizon``."""
        pts = self.points
        reach = abs(v) * horizon + math.hypot(*np.abs(self.box).reshape(2, 2).max(axis=0)) + self.config.margin
        return pts[np.hypot(pts[:, 0], pts[:, 1]) <= reach + 0.05]

    def clearance_along(self, v: float, w: float, horizon: float, steps: int = STEPS) -> np.ndarray:
        """The body's clearance from the nearest scan point at ``steps`` times along the arc of
        (v, w) up to ``horizon`` (inf everywhere when no point is near)."""
        pts = self._near(v, horizon)
        t = horizon * np.arange(1, steps + 1) / steps
        if pts.size == 0:
            return np.full(steps, np.inf)
        theta = w * t
        if abs(w) > 1e-9:
            cx, cy = v / w * np.sin(theta), v / w * (1.0 - np.cos(theta))
        else:
            cx, cy = v * t, np.zeros_like(t)
        # the scan's points in the body frame at each time: R(-theta) (p - c)
        px, py = pts[None, :, 0] - cx[:, None], pts[None, :, 1] - cy[:, None]
        c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
        return self.clearance(np.stack([c * px + s * py, -s * px + c * py], axis=-1)).min(axis=1)

    def allowed(self) -> float:
        """How near the body may come to the scan's points: the margin, or, when it is already
        nearer, no nearer than it is."""
        now = float(self.clearance(self.points).min()) if self.points.size else math.inf
        return min(self.config.margin, now) - 1e-4

    def time_to_collision(self, v: float, w: float, horizon: float) -> float:
        """Seconds until the command (v, w), kept up, brings the body within the margin of a scan
        point (or, when it is already within it, nearer than the nearest point is now); inf when not
        within ``horizon``."""
        if self.points.size == 0 or (v == 0.0 and w == 0.0):
            return math.inf
        hit = self.clearance_along(v, w, horizon) < self.allowed()
        return float(horizon * (np.argmax(hit) + 1) / STEPS) if hit.any() else math.inf

    def escape(self, candidates: list[tuple[float, float]], duration: float) -> tuple[float, float] | None:
        """Of the motions ``candidates``, the one the monitor lets through for ``duration`` that
        ends farthest from the scan's points (None when it lets none through)."""
        floor = self.allowed()
        best, best_end = None, -math.inf
        for v, w in candidates:
            along = self.clearance_along(v, w, duration)
            if along.min() >= floor and along[-1] > best_end:
                best, best_end = (v, w), float(along[-1])
        return best

    def check(self, v: float, w: float) -> Verdict:
        """The command as the monitor lets it through."""
        if not self.on or (v == 0.0 and w == 0.0):
            return Verdict(v, w, 1.0, math.inf)
        self.checked += 1
        horizon = self.config.time_before_collision
        ttc = self.time_to_collision(v, w, horizon)
        scale = 1.0 if ttc == math.inf else ttc / horizon
        if scale < 1.0:
            self.slowed += 1
        if scale < self.config.min_scale:
            self.stopped += 1
            scale = 0.0
        return Verdict(v * scale, w * scale, scale, ttc)

    def status(self) -> dict[str, object]:
        """Counters for the server's status."""
        return {"checked": self.checked, "slowed": self.slowed, "stopped": self.stopped}
