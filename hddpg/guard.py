"""The collision guard (``task.guard_stop``): a cap on the forward speed from the scan's points
in the robot's path ahead, as a robot base's collision monitor has (Nav2's slow-down and stop
zones).

A point of the scan lies in the path when it is ahead of the scanner and at most ``half_width``
to either side of its axis. With the nearest such point ``ahead`` metres away, the forward speed
is capped at 0 from ``stop`` in, and rises linearly to the full speed at ``slow``. The turn rate
is left alone, so a stopped robot can still turn away. The trainer applies the guard when it
sends a command, so it is part of the environment the policies learn in; the policy server
applies the one its bundle was trained with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Mapping

import numpy as np

from hddpg.messages import Scan


@lru_cache(maxsize=64)
def _directions(n: int, angle_min: float, increment: float) -> tuple[np.ndarray, np.ndarray]:
    angles = angle_min + increment * np.arange(n, dtype=np.float64)
    return np.cos(angles), np.sin(angles)


@dataclass(frozen=True)
class Guard:
    """Where the forward speed is capped (metres, from the scanner)."""

    stop: float = 0.0
    """The cap is 0 when the nearest point in the path is this close (0: no guard)."""
    slow: float = 0.5
    """The cap is the full speed from this distance on."""
    half_width: float = 0.2
    """Half the width of the path watched."""

    def __post_init__(self) -> None:
        if self.stop < 0 or self.half_width <= 0:
            raise ValueError(f"guard: stop must be >= 0 and half_width > 0 (got {self.stop}, {self.half_width})")
        if self.on and self.slow <= self.stop:
            raise ValueError(f"guard: slow ({self.slow} m) must lie beyond stop ({self.stop} m)")

    @property
    def on(self) -> bool:
        return self.stop > 0.0

    def ahead(self, scan: Scan) -> float:
        """How far ahead the nearest point of ``scan`` in the path lies (inf: none)."""
        r = np.asarray(scan.ranges, dtype=np.float64)
        cos, sin = _directions(len(r), float(scan.angle_min), float(scan.angle_increment))
        valid = np.isfinite(r) & (r > 0.0)
        r = np.where(valid, r, 0.0)
        forward, side = r * cos, np.abs(r * sin)
        in_path = valid & (forward > 0.0) & (side <= self.half_width)
        return float(forward[in_path].min()) if in_path.any() else math.inf

    def cap(self, v: float, ahead: float, v_max: float) -> float:
        """``v`` under the cap for a nearest point ``ahead`` metres away in the path."""
        if not self.on:
            return v
        share = min(max((ahead - self.stop) / (self.slow - self.stop), 0.0), 1.0)
        return min(v, share * v_max)


def trained_guard(config: Mapping[str, Any]) -> Guard:
    """The guard of a training config (a bundle's or checkpoint's ``task`` block; none when absent)."""
    task = config.get("task", {})
    return Guard(stop=float(task.get("guard_stop", 0.0)), slow=float(task.get("guard_slow", 0.5)),
                 half_width=float(task.get("guard_half_width", 0.2)))
