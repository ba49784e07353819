"""Whether the scans agree with the map: a map of another place, or one moved, rotated or
mirrored, must not be driven on.

Each scan's endpoints are placed on the map at the robot's pose; the share lying within the
localiser's inlier distance of a wall's surface is the scan's agreement. Over the last
``map.agreement_window`` scans the mean agreement below ``map.min_agreement`` means the map
disagrees with the world (the serve config's ``map.on_disagreement`` says what the server does
then); it agrees again once the mean is back above it.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from hddpg.messages import Odom, Scan
from policy_server.config import MapConfig
from policy_server.localizer import beam_endpoints
from policy_server.map_digest import MapDigest

MIN_POINTS = 20
"""A scan with fewer valid endpoints says nothing about the map."""


class MapAgreement:
    """The scans' running agreement with one map."""

    def __init__(self, digest: MapDigest, config: MapConfig, lidar_x: float, inlier: float = 0.1) -> None:
        self.map = digest
        self.config = config
        self.lidar_x = lidar_x
        self.inlier = inlier
        self.shares: deque[float] = deque(maxlen=config.agreement_window)
        self.disagrees = False
        self.mismatches = 0

    def book(self, pose: Odom, scan: Scan) -> None:
        """Add one scan taken at the map-frame ``pose``."""
        ends = beam_endpoints(scan, self.lidar_x)
        if len(ends) < MIN_POINTS:
            return
        bx, by = ends[::2, 0], ends[::2, 1]
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        points = np.column_stack([pose.x + c * bx - s * by, pose.y + s * bx + c * by])
        d = self.map.distance_at(points)
        self.shares.append(float(np.mean(np.abs(d) <= self.inlier)))
        if len(self.shares) == self.shares.maxlen:
            was = self.disagrees
            self.disagrees = float(np.mean(self.shares)) < self.config.min_agreement
            self.mismatches += self.disagrees and not was

    def status(self) -> dict[str, object]:
        return {"agreement": round(float(np.mean(self.shares)), 3) if self.shares else None,
                "disagrees": self.disagrees, "mismatches": self.mismatches}
