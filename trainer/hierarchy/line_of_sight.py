"""Subgoal testing against the maze's walls (``hierarchy.subgoal_test: line_of_sight``).

The maze-wide runs ended half their episodes in a collision, typically with the robot driving
at a subgoal on the far side of a wall: the low level cannot reach it, and the high level only
learns that from the collisions that follow. HAC tests subgoals by letting the low level try
them without noise and penalising the misses; the simulator knows the maze, so training can
test a proposal directly instead: a subgoal is *blocked* when it lies nearer a wall than the
clearance, or the straight way to it crosses a wall or comes nearer one than the clearance and
nearer than the robot already is (a robot that is too near a wall may leave along it).

The robot follows a blocked proposal's clear part instead (:func:`hddpg.sight.clear_subgoal`),
so no episode is spent driving into the wall; while training, the proposal is also stored as a
high-level transition with a penalty, terminal or, with ``hierarchy.blocked_subgoal_bootstrap``,
a step back to the same state (what the critic learns: that subgoal, from that state, costs the
penalty). The policies never see the maze. Evaluation follows the
same rule, and so does the policy server, on the robot's map (:mod:`policy_server.subgoal_sight`):
the closed loop that is measured and deployed is the one that was trained.
"""

from __future__ import annotations

import math

import numpy as np

from hddpg.sight import Sight, surface_clearance
from hddpg.world import World
from sim_bridge.maze import Maze
from trainer.hierarchy.grid_sight import BatchedGridSight
from trainer.worlds.world_source import free_space_of

BISECTIONS = 12
"""Bisection steps of :meth:`LineOfSight.clip` (the cut is within 1 m / 4096 of the clear end)."""

STEP = 0.02
"""Steps (m) back from a cut way's clear end to a point the clearance away from the walls."""


def _point_segment(points: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Distances from each of ``points`` (n, 2) to each segment ``p0 p1`` (m, 2), shape (n, m)."""
    d = p1 - p0
    length2 = np.maximum(np.einsum("mk,mk->m", d, d), 1e-12)
    rel = points[:, None, :] - p0[None, :, :]
    t = np.clip(np.einsum("nmk,mk->nm", rel, d) / length2, 0.0, 1.0)
    return np.hypot(*(rel - t[..., None] * d[None]).transpose(2, 0, 1))


def _side(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The cross product (q - p) x (r - p): which side of the line p q the point r lies on."""
    return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])


class LineOfSight:
    """Whether the straight way from the robot to a subgoal is free of the maze's walls."""

    def __init__(self, maze: Maze, clearance: float) -> None:
        walls = np.array(maze.wall_segments(), dtype=np.float64).reshape(-1, 4)
        self.p0, self.p1 = walls[:, :2], walls[:, 2:]
        self.clearance = float(clearance)

    def gap(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        """The smallest distance between the segment ``a b`` and a wall's centre line (0 where
        they meet)."""
        pa, pb = np.asarray(a, np.float64), np.asarray(b, np.float64)
        ends = _point_segment(np.stack([pa, pb]), self.p0, self.p1).min(axis=0)
        walls = np.minimum(_point_segment(self.p0, pa[None], pb[None])[:, 0],
                           _point_segment(self.p1, pa[None], pb[None])[:, 0])
        return float(np.where(self._crossings(pa, pb), 0.0, np.minimum(ends, walls)).min())

    def _crossings(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Per wall: whether the segment ``a b`` meets it."""
        return self._crossings_many(a, b[None])[0]

    def blocked(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """True when ``b`` lies nearer a wall than the clearance, or the way from ``a`` (the
        robot) to it crosses a wall or comes nearer one than both the clearance and the robot's
        own distance from the walls (a robot too near a wall may still leave along it)."""
        return self.gap(b, b) < self.clearance or self._way_blocked(a, b)

    def blocked_many(self, a: tuple[float, float], points: np.ndarray) -> np.ndarray:
        """:meth:`blocked` from ``a`` to each of the (n, 2) ``points`` at once, shape (n,)."""
        pa, pts = np.asarray(a, np.float64), np.asarray(points, np.float64).reshape(-1, 2)
        to_end = _point_segment(pts, self.p0, self.p1)                                   # (n, walls)
        starts = np.broadcast_to(pa, pts.shape)
        ends = np.minimum(_point_segment(pa[None], self.p0, self.p1), to_end)            # (n, walls)
        walls = np.minimum(_point_segment(self.p0, starts, pts), _point_segment(self.p1, starts, pts)).T
        gap = np.where(self._crossings_many(pa, pts), 0.0, np.minimum(ends, walls)).min(axis=1)
        way = (gap <= 0.0) | (gap < min(self.clearance, self.gap(a, a)) - 1e-9)
        return (to_end.min(axis=1) < self.clearance) | way

    def _crossings_many(self, a: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(n, walls): whether the segment from ``a`` to each of the (n, 2) ``points`` crosses each
        wall, each one's ends strictly on either side of the other. Touching (an end on the other
        segment, or the two on one line and overlapping) is left to the distances, which are 0
        there; counted here, a point on a wall's line, however far beyond the wall's end, would
        read as touching it."""
        b = points[:, None, :]
        return ((_side(self.p0, self.p1, a) * _side(self.p0, self.p1, b) < 0)
                & (_side(a, b, self.p0) * _side(a, b, self.p1) < 0))

    def _way_blocked(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        gap = self.gap(a, b)
        return gap <= 0.0 or gap < min(self.clearance, self.gap(a, a)) - 1e-9

    def clip(self, a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
        """The farthest point toward ``b`` (in steps of :data:`STEP`) that is not blocked: ``b``
        when nothing is, ``a`` when no point is clear."""
        if not self.blocked(a, b):
            return float(b[0]), float(b[1])
        lo, hi = 0.0, 1.0  # the way's own rule grows with its length: bisect its clear part
        for _ in range(BISECTIONS):
            mid = (lo + hi) / 2
            lo, hi = (lo, mid) if self._way_blocked(a, self._along(a, b, mid)) else (mid, hi)
        step = STEP / max(math.dist(a, b), 1e-9)
        t = lo
        while t > 0.0 and self.gap(self._along(a, b, t), self._along(a, b, t)) < self.clearance:
            t -= step  # back along the clear way to a point as far from the walls as the clearance
        return self._along(a, b, t) if t > 0.0 else (float(a[0]), float(a[1]))

    @staticmethod
    def _along(a: tuple[float, float], b: tuple[float, float], t: float) -> tuple[float, float]:
        return float(a[0] + t * (b[0] - a[0])), float(a[1] + t * (b[1] - a[1]))


def world_sight(world: World, clearance: float) -> Sight:
    """The subgoal test of ``world`` at ``clearance`` from the walls' centre lines: a cell maze's
    wall segments (as every maze-wide bundle trained), else the policy server's own rule on the
    world's grid (:class:`policy_server.subgoal_sight.GridSight`, its many ways at once), so what trains off the maze is
    what serves on a map."""
    if world.maze is not None:
        return LineOfSight(world.maze, clearance)

    return BatchedGridSight(free_space_of(world), surface_clearance(clearance))  # type: ignore[arg-type]
