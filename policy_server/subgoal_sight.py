"""The policy server's subgoal filter on the robot's map (``sight.*`` of the serve config).

A bundle trained with ``hierarchy.subgoal_test: line_of_sight`` learned, and was evaluated, in
a closed loop where a subgoal whose straight way crosses a wall is replaced by its clear part
(:func:`hddpg.sight.clear_subgoal`). On a robot the maze's walls are the map's occupied cells,
so the server applies the same rule on the latched ``nav_msgs/msg/OccupancyGrid``: the way is
sampled every half cell against the distance from the walls' surface; a subgoal is blocked when
it lies nearer a wall than the clearance, or its way reaches a wall or comes nearer one than the
clearance and nearer than the robot already is. Outside the map counts as a wall.
"""

from __future__ import annotations

import math

import numpy as np

from policy_server.map_digest import MapDigest


class GridSight:
    """Line of sight on a digested map (the :class:`hddpg.sight.Sight` the server uses)."""

    def __init__(self, digest: MapDigest, clearance: float) -> None:
        self.clearance = float(clearance)
        self.resolution = digest.resolution
        self._distance = digest.distance_at

    def _way(self, a: tuple[float, float], b: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points every half cell from ``a`` to ``b`` (both included), which of them the way may
        not pass (a wall, or nearer one than the clearance and than the robot already is), and
        which are the clearance away from the walls (where a subgoal may lie)."""
        n = max(2, int(math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / (self.resolution / 2))) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        points = np.asarray(a) + t * (np.asarray(b) - np.asarray(a))
        d = self._distance(points)
        allowed = min(self.clearance, float(d[0]))
        return points, (d <= 0.0) | (d < allowed - 1e-9), d >= self.clearance

    def blocked(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """True when ``b`` lies nearer a wall than the clearance, or the way from ``a`` (the
        robot) to it reaches a wall or comes nearer one than both the clearance and the robot's
        own distance from the walls."""
        _, bad, roomy = self._way(a, b)
        return bool(bad.any() or not roomy[-1])

    def blocked_many(self, a: tuple[float, float], points: np.ndarray) -> np.ndarray:
        """:meth:`blocked` from ``a`` to each of the (n, 2) ``points``, shape (n,)."""
        return np.array([self.blocked(a, (float(x), float(y))) for x, y in np.reshape(points, (-1, 2))], dtype=bool)

    def clip(self, a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
        """The farthest sampled point toward ``b`` before the way is blocked that lies the
        clearance away from the walls (``a`` when there is none)."""
        points, bad, roomy = self._way(a, b)
        if not bad.any() and roomy[-1]:
            return float(b[0]), float(b[1])
        end = int(np.argmax(bad)) if bad.any() else len(points)
        ok = np.nonzero(roomy[1:end])[0]
        x, y = points[ok[-1] + 1] if ok.size else points[0]
        return float(x), float(y)
