"""Distances and ways on the map toward the goal: what the progress checker measures and where a
``map_subgoal`` recovery leads.

The goal's geodesic field (:meth:`policy_server.map_digest.MapDigest.geodesic_to`) gives each cell's
distance to the goal through the cells the robot fits through; the robot itself may stand nearer
a wall than that clearance, so its distance is the smallest within a few cells of it.
"""

from __future__ import annotations

import math

import numpy as np

from hddpg.messages import Odom
from hddpg.sight import Sight
from policy_server.map_digest import MapDigest

NEAR_CELLS = 3
"""The robot's distance is the field's smallest within this many cells of it."""
CANDIDATES = 400
"""Points along the way a map subgoal tries, nearest the goal first."""


def geodesic_left(m: MapDigest, field: np.ndarray, pose: Odom) -> float | None:
    """The distance left to the goal along the map from ``pose`` (None off the map or off its ways)."""
    cell = m.cell(pose.x, pose.y)
    if cell is None:
        return None
    i, j = cell
    window = field[max(0, i - NEAR_CELLS): i + NEAR_CELLS + 1, max(0, j - NEAR_CELLS): j + NEAR_CELLS + 1]
    near = float(window.min()) if window.size else math.inf
    return near if math.isfinite(near) else None


def map_subgoal(m: MapDigest, field: np.ndarray, pose: Odom, radius: float, sight: Sight) -> tuple[float, float] | None:
    """The point within ``radius`` of the robot nearest the goal along the map that the robot sees
    clearly (None when there is none)."""
    cell = m.cell(pose.x, pose.y)
    if cell is None:
        return None
    r = int(radius / m.resolution)
    i0, j0 = max(0, cell[0] - r), max(0, cell[1] - r)
    window = field[i0: cell[0] + r + 1, j0: cell[1] + r + 1]
    ii, jj = np.nonzero(np.isfinite(window))
    if ii.size == 0:
        return None
    xs = m.origin[0] + (jj + j0 + 0.5) * m.resolution
    ys = m.origin[1] + (ii + i0 + 0.5) * m.resolution
    inside = np.hypot(xs - pose.x, ys - pose.y) <= radius
    order = np.argsort(window[ii, jj][inside])
    for k in order[:CANDIDATES]:
        p = (float(xs[inside][k]), float(ys[inside][k]))
        if not sight.blocked((pose.x, pose.y), p):
            return p
    return None
