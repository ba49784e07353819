"""Where the robot fits in a world: clearance, the reachable free space, narrow passages, draws.

The robot is a disc of :data:`ROBOT_RADIUS`, the Waffle footprint's circumscribed radius about
``base_footprint`` (the point poses name, and the robot turns about): a pose with that clearance
is collision-free at any heading. A cell is *passable* with that clearance, *roomy* with
:data:`MARGIN` more; starts and goals are drawn from roomy cells, paths run over passable ones
(8-connected). A *narrow passage* is a band of passable but not roomy cells that joins two roomy
regions: the robot fits through it with less than the margin to spare.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from hddpg.grid_paths import components, surface_distance
from hddpg.world import World

FOOTPRINT = (0.281, 0.306)
"""The Waffle's footprint, length x width (m), centred 0.064 m behind base_footprint."""
ROBOT_RADIUS = math.hypot(FOOTPRINT[0] / 2 + 0.064, FOOTPRINT[1] / 2)
"""0.255 m: the farthest point of the footprint from base_footprint."""
MARGIN = 0.05
"""Clearance (m) beyond :data:`ROBOT_RADIUS` that starts and goals keep."""
GOAL_DISTANCE = 1.0
"""A drawn goal lies at least this far (m) from the start when the reachable space allows it."""
GOAL_TRIES = 64
EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class Passage:
    """A narrow passage: its narrowest point and the free width there (m)."""

    x: float
    y: float
    width: float


class FreeSpaceError(ValueError):
    """No free space where one was asked for (no start cell, no goal to draw)."""


class FreeSpace:
    """The clearance of every cell of ``world`` and what follows from it."""

    def __init__(self, world: World, radius: float = ROBOT_RADIUS, margin: float = MARGIN) -> None:
        self.world = world
        self.radius = radius
        self.margin = margin
        walls = np.pad(world.walls, 1, constant_values=True)  # off the grid is a wall
        self.clearance = surface_distance(walls, world.resolution)[1:-1, 1:-1]
        """Distance (m) from each cell's centre to the nearest wall cell's surface (< 0 in walls)."""
        self.passable = self.clearance >= radius
        self.roomy = self.clearance >= radius + margin
        self.labels = components(self.passable)
        self._roomy_by_label: dict[int, np.ndarray] = {}

    def robot_cells(self) -> np.ndarray:
        """Cells base_footprint may lie in with the chassis clear of walls: free cells within
        :data:`ROBOT_RADIUS` of a passable one (of a pose that fits at any heading)."""
        reach = int(math.ceil(self.radius / self.world.resolution))
        near = ndimage.binary_dilation(self.passable, iterations=reach) if reach else self.passable
        return near & ~self.world.walls

    def seen_walls(self) -> np.ndarray:
        """Wall cells that touch the free space the robot can be in (free cells joined side by
        side to :meth:`robot_cells`): what a lidar on the robot can ever hit."""
        labels, _ = ndimage.label(~self.world.walls)
        kept = np.unique(labels[self.robot_cells()])
        around = np.isin(labels, kept[kept > 0])
        return self.world.walls & ndimage.binary_dilation(around, EIGHT)

    def _cell(self, point: tuple[float, float]) -> tuple[int, int] | None:
        r, c = self.world.cells_of(np.array([point]))
        if 0 <= r[0] < self.world.rows and 0 <= c[0] < self.world.cols:
            return int(r[0]), int(c[0])
        return None

    @property
    def resolution(self) -> float:
        return self.world.resolution

    def distance_at(self, points: np.ndarray) -> np.ndarray:
        """The clearance (m) at (n, 2) world points (their cells'; -inf off the grid): the field a
        :class:`policy_server.subgoal_sight.GridSight` reads."""
        r, c = self.world.cells_of(np.asarray(points, dtype=np.float64))
        on = (r >= 0) & (c >= 0) & (r < self.world.rows) & (c < self.world.cols)
        out = np.full(len(r), -np.inf)
        out[on] = self.clearance[r[on], c[on]]
        return out

    def clearance_at(self, point: tuple[float, float]) -> float:
        """The clearance (m) of the cell holding ``point`` (0 off the grid)."""
        cell = self._cell(point)
        return 0.0 if cell is None else float(self.clearance[cell])

    def component(self, point: tuple[float, float]) -> int:
        """The label of the passable region holding ``point`` (0: none)."""
        cell = self._cell(point)
        return 0 if cell is None else int(self.labels[cell])

    def reachable(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """Whether a path of passable cells joins ``a`` and ``b``."""
        k = self.component(a)
        return k > 0 and k == self.component(b)

    def cell_point(self, rng: np.random.Generator, row: int, col: int) -> tuple[float, float]:
        """A point drawn in the middle half of cell (row, col)."""
        u = (col + rng.uniform(0.25, 0.75)) * self.world.resolution
        v = (row + rng.uniform(0.25, 0.75)) * self.world.resolution
        p = self.world.to_world(np.array([[u, v]]))[0]
        return float(p[0]), float(p[1])

    def draw_start(self, rng: np.random.Generator) -> tuple[float, float, float]:
        """A roomy pose in the largest passable region, with a uniform yaw."""
        sizes = np.bincount(self.labels.ravel())
        sizes[0] = 0
        allowed = self.roomy & (self.labels == int(np.argmax(sizes))) if sizes.any() else self.roomy
        if not allowed.any():
            raise FreeSpaceError(f"world '{self.world.name}' has no cell {self.radius + self.margin:.3f} m "
                                 "from every wall for a start")
        rows, cols = np.nonzero(allowed)
        k = int(rng.integers(len(rows)))
        x, y = self.cell_point(rng, int(rows[k]), int(cols[k]))
        return x, y, float(rng.uniform(-math.pi, math.pi))

    def roomy_cells(self, label: int) -> np.ndarray:
        """(row, col) of the roomy cells of passable region ``label``, (n, 2) (cached)."""
        if label not in self._roomy_by_label:
            self._roomy_by_label[label] = np.argwhere(self.roomy & (self.labels == label))
        return self._roomy_by_label[label]

    def draw_goal(self, rng: np.random.Generator, start: tuple[float, float]) -> tuple[float, float]:
        """A roomy point reachable from ``start``, at least :data:`GOAL_DISTANCE` away when there is
        one: uniform over those cells (up to :data:`GOAL_TRIES` draws), else over all reachable roomy cells."""
        k = self.component(start)
        cells = self.roomy_cells(k) if k else np.zeros((0, 2), dtype=np.int64)
        if not len(cells):
            raise FreeSpaceError(f"no roomy free space reachable from the start ({start[0]:.2f}, {start[1]:.2f}) "
                                 f"in world '{self.world.name}' to draw a goal from")
        for _ in range(GOAL_TRIES):
            row, col = cells[int(rng.integers(len(cells)))]
            point = self.cell_point(rng, int(row), int(col))
            if math.dist(point, start) >= GOAL_DISTANCE:
                return point
        return point

    def narrow_passages(self) -> list[Passage]:
        """Where two roomy regions meet through passable cells only: each roomy region floods the
        passable cells around it, one cell a round, and where two floods meet is a passage; each
        is named at its clearest meeting cell (the middle of a door), width twice that clearance."""
        grown = components(self.roomy)
        while True:
            reach = ndimage.grey_dilation(grown, footprint=EIGHT) * (self.passable & (grown == 0))
            if not reach.any():
                break
            grown = grown + reach
        high = ndimage.grey_dilation(grown, footprint=EIGHT)
        low = -ndimage.grey_dilation(np.where(grown > 0, -grown, -np.iinfo(grown.dtype).max), footprint=EIGHT)
        front = (grown > 0) & (high != low) & (low > 0)
        fronts = components(front)
        out = []
        for k, where in enumerate(ndimage.find_objects(fronts), start=1):
            values = np.where(fronts[where] == k, self.clearance[where], -np.inf)
            r, c = np.unravel_index(int(np.argmax(values)), values.shape)
            x, y = self.world.cell_center(r + where[0].start, c + where[1].start)
            out.append(Passage(x, y, 2.0 * float(values[r, c])))
        return out
