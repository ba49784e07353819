"""The geodesic distance on any world's grid (``learn.goal_distance: geodesic`` off a cell maze).

The distance from a goal is a field over the world's *traversable* cells, solved once per goal by
fast marching (``scikit-fmm``, second order: the 8-connected Dijkstra of :mod:`hddpg.grid_paths`
is off by up to 8 % along directions between its eight, 0.8 m over 10 m, where fast marching is
off by a few millimetres per metre) and cached, so a per-step reward reads two cells of a field.

Traversable: free cells at least :data:`GEODESIC_CLEARANCE` from the walls' surface that a robot
which fits at any heading (:class:`sim_bridge.free_space.FreeSpace`'s passable cells) comes within
``radius - clearance`` of. So the way hugs a wall's end as closely as the paper maze's portals do
(:mod:`trainer.worlds.geodesic`, 0.1 m from 0.1 m walls' centre lines), but never enters a slot, a dead
end or a gap narrower than the robot's swept width. A point between cells measures through the
nearest of its cell's 3 x 3 neighbourhood (field plus the straight leg), so the distance changes
continuously step by step; a point with no traversable neighbour (against a wall, off the grid)
measures through the nearest traversable cell. Unreachable: :data:`FAR`, finite, as the maze's.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
import skfmm
from scipy import ndimage

from hddpg.world import World
from sim_bridge.free_space import FreeSpace

GEODESIC_CLEARANCE = 0.05
"""How near the walls' surface (m) the way may pass: the paper maze's portals lie 0.05 m off the
surface (0.1 m from the centre lines of its 0.1 m walls)."""
FAR = 1e6
"""The distance of an unreachable point (far, but finite)."""
GOAL_RING = 1.5
"""Radius (cells) of the circle about the goal that fast marching starts from (inside it: straight)."""
CACHED_FIELDS = 512
"""Distance fields kept (one per goal; least recently used dropped first)."""
NEIGHBOURS = np.array([(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)])


class GridGeodesic:
    """Shortest-path distances (m) along one world's traversable cells, a field per goal."""

    def __init__(self, world: World, *, space: FreeSpace | None = None,
                 clearance: float = GEODESIC_CLEARANCE, cached: int = CACHED_FIELDS) -> None:
        self.world = world
        space = space or FreeSpace(world)
        res = world.resolution
        near_fit = ndimage.distance_transform_edt(~space.passable) * res <= space.radius - clearance
        traversable = near_fit & (space.clearance >= clearance)
        if not traversable.any():
            raise ValueError(f"world '{world.name}' has no cell {clearance} m from the walls near where the robot fits")
        rows, cols = np.nonzero(traversable)
        self.r0, self.c0 = max(int(rows.min()) - 1, 0), max(int(cols.min()) - 1, 0)
        r1, c1 = min(int(rows.max()) + 2, world.rows), min(int(cols.max()) + 2, world.cols)
        self.traversable = traversable[self.r0:r1, self.c0:c1]
        """The traversable cells, cropped to their bounding box (and a cell) at (r0, c0)."""
        _, (nr, nc) = ndimage.distance_transform_edt(~self.traversable, return_indices=True)
        self.nearest = np.stack([nr, nc], axis=-1)
        """Per cropped cell, the nearest traversable cell (itself when traversable)."""
        self.cached = cached
        self._fields: OrderedDict[tuple[float, float], np.ndarray] = OrderedDict()

    # ------------------------------------------------------------------ cells of the cropped grid
    def _grid(self, points: np.ndarray) -> np.ndarray:
        """(n, 2) world points as (row, col) in cells of the cropped grid, fractional."""
        g = self.world.to_grid(points) / self.world.resolution
        return np.stack([g[:, 1] - self.r0, g[:, 0] - self.c0], axis=1)

    def _snap(self, rc: np.ndarray) -> np.ndarray:
        """The nearest traversable cell (n, 2 ints) to each fractional (row, col), on or off the grid."""
        rows, cols = self.traversable.shape
        r = np.clip(np.floor(rc[:, 0]).astype(np.int64), 0, rows - 1)
        c = np.clip(np.floor(rc[:, 1]).astype(np.int64), 0, cols - 1)
        return self.nearest[r, c]

    # ------------------------------------------------------------------ fields
    def field(self, goal: tuple[float, float]) -> np.ndarray:
        """The distance (m, float32; inf where none leads) from each cropped cell's centre to ``goal``."""
        key = (round(float(goal[0]), 6), round(float(goal[1]), 6))
        if key in self._fields:
            self._fields.move_to_end(key)
            return self._fields[key]
        out = self._solve(np.array(key))
        self._fields[key] = out
        if len(self._fields) > self.cached:
            self._fields.popitem(last=False)
        return out

    def _solve(self, goal: np.ndarray) -> np.ndarray:
        rc = self._grid(goal[None])[0]
        (sr, sc), = self._snap(rc[None])
        leg = 0.0
        if not self.traversable[math.floor(min(max(rc[0], 0), self.traversable.shape[0] - 1)),
                                math.floor(min(max(rc[1], 0), self.traversable.shape[1] - 1))]:
            leg = math.hypot(rc[0] - (sr + 0.5), rc[1] - (sc + 0.5))  # from a goal off the cells, straight in
            rc = np.array([sr + 0.5, sc + 0.5])
        rows, cols = self.traversable.shape
        yy, xx = np.mgrid[0:rows, 0:cols]
        ring = np.hypot(yy + 0.5 - rc[0], xx + 0.5 - rc[1])
        phi = np.ma.MaskedArray(ring - GOAL_RING, mask=~self.traversable)
        marched = skfmm.distance(phi, dx=1.0, order=2)
        cells = np.where(np.ma.getmaskarray(marched), np.inf, np.ma.getdata(marched) + GOAL_RING)
        cells = np.where(ring < GOAL_RING, ring, cells)
        return ((np.where(self.traversable, cells, np.inf) + leg) * self.world.resolution).astype(np.float32)

    def at_cells(self, goal: tuple[float, float], cells: np.ndarray) -> np.ndarray:
        """The distance (m) from the centres of the world's (n, 2) traversable [row, col] ``cells`` to ``goal``."""
        return self.field(goal)[cells[:, 0] - self.r0, cells[:, 1] - self.c0]

    # ------------------------------------------------------------------ the measure
    def __call__(self, points: np.ndarray, goals: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))
        g = np.atleast_2d(np.asarray(goals, dtype=np.float64))
        if len(g) == 1:  # one goal (a step's reward, an imagined way): no grouping
            return self._from(self.field((g[0, 0], g[0, 1])), p)
        g = np.broadcast_to(g, p.shape)
        out = np.empty(len(p))
        unique, which = np.unique(g, axis=0, return_inverse=True)
        for k, goal in enumerate(unique):
            at = np.nonzero(which.ravel() == k)[0]
            out[at] = self._from(self.field((goal[0], goal[1])), p[at])
        return out

    def _from(self, field: np.ndarray, points: np.ndarray) -> np.ndarray:
        """``field`` at world points: through the best of each point's 3 x 3 cells, else its nearest cell."""
        rc = self._grid(points)
        rows, cols = field.shape
        cells = np.floor(rc).astype(np.int64)[:, None, :] + NEIGHBOURS[None]            # (n, 9, 2)
        on = (cells[..., 0] >= 0) & (cells[..., 1] >= 0) & (cells[..., 0] < rows) & (cells[..., 1] < cols)
        r, c = np.clip(cells[..., 0], 0, rows - 1), np.clip(cells[..., 1], 0, cols - 1)
        legs = np.hypot(rc[:, None, 0] - (r + 0.5), rc[:, None, 1] - (c + 0.5)) * self.world.resolution
        best = np.where(on, field[r, c] + legs, np.inf).min(axis=1)
        lost = ~np.isfinite(best)
        if lost.any():
            snap = self._snap(rc[lost])
            leg = np.hypot(rc[lost, 0] - (snap[:, 0] + 0.5), rc[lost, 1] - (snap[:, 1] + 0.5)) * self.world.resolution
            best[lost] = field[snap[:, 0], snap[:, 1]] + leg
        return np.minimum(best, FAR)
