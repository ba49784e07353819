"""The distance to the final goal that training rewards measure (``learn.goal_distance``).

``euclidean`` is the paper's straight line. ``geodesic`` is the length of the shortest path
through the maze, as in the progress reward of embodied-navigation benchmarks (Habitat's
PointNav): a straight-line reward pays for driving toward a goal behind a wall, into a dead end,
and a geodesic one pays only for progress along a way that exists. The simulator knows the
maze, so training may measure it; the policies never see it, and the metrics (the flat score,
AS) stay Euclidean, as SPEC section 3 defines them.

Measured on the maze's portals, points on the open sides between neighbouring cells: from
a point straight to a portal of its cell (cells are convex and free, so that leg exists), along
the shortest chain of portals (straight across each cell), and from a portal of the goal's cell
straight to the goal; within the goal's cell, straight. Each open side holds five portals: a
point on a side measures the same from both cells up to the detour to its nearest portal (at most
0.2 m, and only on the step that crosses the side), so progress is paid step by step.
"""

from __future__ import annotations

import numpy as np

from hddpg.task import Measure, euclidean
from hddpg.world import World
from sim_bridge.maze import Maze
from trainer.worlds.world_source import grid_geodesic_of


PORTALS_PER_SIDE = 5
"""Portals spread along each open side (0.2 m apart in 1 m cells)."""


class MazeGeodesic:
    """Shortest-path distances through one maze's free cells."""

    def __init__(self, maze: Maze, *, per_side: int = PORTALS_PER_SIDE) -> None:
        self.maze = maze
        rows = maze.rows
        sides: dict[frozenset[int], list[int]] = {}  # an open side (its two cells) -> its portals
        points: list[tuple[float, float]] = []
        along = (np.arange(per_side) + 0.5) / per_side - 0.5  # spread over the side, off its ends
        for i in range(maze.cols):
            for j in range(rows):
                for ni, nj in maze.open_neighbours(i, j):
                    side = frozenset((i * rows + j, ni * rows + nj))
                    if side in sides:
                        continue
                    (x0, y0), (x1, y1) = maze.cell_center(i, j), maze.cell_center(ni, nj)
                    mx, my = (x0 + x1) / 2, (y0 + y1) / 2
                    sides[side] = list(range(len(points), len(points) + per_side))
                    # along the side: across the line between the two centres, one cell long
                    points += [(mx + t * (y1 - y0), my + t * (x1 - x0)) for t in along]
        self.points = np.array(points, dtype=np.float64).reshape(-1, 2)
        per_cell: list[list[int]] = [[] for _ in range(maze.cols * rows)]
        for side, ks in sides.items():
            for cell in side:
                per_cell[cell] += ks
        n = len(self.points)
        dist = np.full((n, n), np.inf)
        np.fill_diagonal(dist, 0.0)
        for ks in per_cell:  # straight across a cell between two of its portals
            for k in ks:
                dist[k, ks] = np.minimum(dist[k, ks], euclidean(self.points[ks], self.points[k]))
        for k in range(n):  # Floyd-Warshall over the portals
            np.minimum(dist, dist[:, k:k + 1] + dist[k:k + 1, :], out=dist)
        self.between = np.where(np.isfinite(dist), dist, 1e6)  # unreachable: far, but finite
        width = max(map(len, per_cell))
        self.cell_portals = np.array([ks + [-1] * (width - len(ks)) for ks in per_cell])  # -1: none

    def _cell(self, points: np.ndarray) -> np.ndarray:
        m = self.maze
        i = np.clip(np.floor((points[:, 0] - m.origin[0]) / m.cell_size).astype(int), 0, m.cols - 1)
        j = np.clip(np.floor((points[:, 1] - m.origin[1]) / m.cell_size).astype(int), 0, m.rows - 1)
        return i * m.rows + j

    def _legs(self, points: np.ndarray, portals: np.ndarray) -> np.ndarray:
        """Straight distances from each point to each of its cell's portals (inf where none)."""
        legs = np.hypot(*(points[:, None, :] - self.points[portals]).transpose(2, 0, 1))
        return np.where(portals >= 0, legs, np.inf)

    def __call__(self, points: np.ndarray, goals: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))
        g = np.broadcast_to(np.atleast_2d(np.asarray(goals, dtype=np.float64)), p.shape)
        cp, cg = self._cell(p), self._cell(g)
        qp, qg = self.cell_portals[cp], self.cell_portals[cg]               # (n, k) each
        chains = self.between[qp[:, :, None], qg[:, None, :]]              # (n, k, k)
        total = self._legs(p, qp)[:, :, None] + chains + self._legs(g, qg)[:, None, :]
        far = np.min(total.reshape(len(p), -1), axis=1)
        return np.where(cp == cg, euclidean(p, g), np.minimum(far, 1e6))


def goal_distance(kind: str, world: World) -> Measure:
    """The distance ``learn.goal_distance`` names in the training's world: geodesic through a
    cell maze's portals (as every maze-wide run trained), on the grid of any other world
    (:mod:`trainer.worlds.grid_geodesic`)."""
    if kind == "euclidean":
        return euclidean
    if kind == "geodesic":
        return MazeGeodesic(world.maze) if world.maze is not None else grid_geodesic_of(world)
    raise ValueError(f"goal distance must be 'euclidean' or 'geodesic', got {kind!r}")
