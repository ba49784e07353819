"""What the server makes of one map, computed once and off the safety path.

A ``nav_msgs/msg/OccupancyGrid`` is first checked against the serve config's bounds
(``map.max_cells``, ``map.min_resolution``, a finite origin, frame ``map``, no rotation) from its
header alone; a map within them is digested: the walls (occupied cells, and unknown ones with
``map.unknown_is_wall``), the signed distance from their surface (an exact Euclidean distance
transform, linear in the cells), the localiser's sampled layers, and the regions a robot fits
through (``map.clearance`` from the walls). The server digests in a process of its own
(:mod:`policy_server.map_worker`), so a map of any size accepted never delays a command or an
e-stop; offline evaluation and tests digest in place.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hddpg.errors import DecodeError
from hddpg.grid_paths import components, geodesic_from, surface_distance
from hddpg.messages import Grid, decode_grid
from policy_server.config import ServeConfig

OCCUPIED = 50
"""Cells at or above this occupancy are walls (the sim publishes 0 and 100, map_server 0, 100
and -1 for unknown)."""


class MapRefused(ValueError):
    """A map outside the server's bounds, or malformed; the message says which and why."""


@dataclass(frozen=True)
class MapDigest:
    """One map, ready for the localiser, the subgoal filter, goal checks and paths."""

    stamp_ns: int
    frame_id: str
    resolution: float
    origin: tuple[float, float]
    walls: np.ndarray
    """bool [row, col]: occupied cells (and unknown ones when they count as walls)."""
    field: np.ndarray
    """float32 [row, col]: signed distance (m) from the walls' surface, positive in free space."""
    layers: np.ndarray
    """float32 [row, col, 3]: the field capped at the localiser's reach, and its x and y gradient."""
    far: float
    """The localiser's cap on the field (m)."""
    regions: np.ndarray
    """int32 [row, col]: connected regions of the cells at least ``clearance`` from the walls (0: none)."""
    clearance: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.walls.shape  # type: ignore[return-value]

    def cell(self, x: float, y: float) -> tuple[int, int] | None:
        """The [row, col] of a world point, None off the map."""
        col = math.floor((x - self.origin[0]) / self.resolution)
        row = math.floor((y - self.origin[1]) / self.resolution)
        rows, cols = self.shape
        return (row, col) if 0 <= row < rows and 0 <= col < cols else None

    def centre(self, row: int, col: int) -> tuple[float, float]:
        """The world point at the centre of a cell."""
        return (self.origin[0] + (col + 0.5) * self.resolution, self.origin[1] + (row + 0.5) * self.resolution)

    def distance_at(self, points: np.ndarray) -> np.ndarray:
        """The field at (n, 2) world points (the nearest cell; -inf off the map)."""
        j = np.floor((points[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        i = np.floor((points[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        rows, cols = self.shape
        inside = (i >= 0) & (j >= 0) & (i < rows) & (j < cols)
        return np.where(inside, self.field[np.clip(i, 0, rows - 1), np.clip(j, 0, cols - 1)], -np.inf)

    def region_near(self, x: float, y: float, reach: float) -> int:
        """The region of the robot at (x, y): its cell's, or the nearest region's within ``reach``
        (a robot may stand closer to a wall than the clearance); 0 when none is that near."""
        cell = self.cell(x, y)
        if cell is None:
            return 0
        r = max(1, int(math.ceil(reach / self.resolution)))
        rows, cols = self.shape
        i0, i1, j0, j1 = max(0, cell[0] - r), min(rows, cell[0] + r + 1), max(0, cell[1] - r), min(cols, cell[1] + r + 1)
        window = self.regions[i0:i1, j0:j1]
        if not window.any():
            return 0
        ii, jj = np.nonzero(window)
        k = int(np.argmin((ii + i0 - cell[0]) ** 2 + (jj + j0 - cell[1]) ** 2))
        return int(window[ii[k], jj[k]])

    def nearest_in(self, region: int, x: float, y: float) -> tuple[float, float] | None:
        """The centre of the cell of ``region`` nearest (x, y) (None: the region is empty)."""
        ii, jj = np.nonzero(self.regions == region)
        if ii.size == 0:
            return None
        cx = self.origin[0] + (jj + 0.5) * self.resolution
        cy = self.origin[1] + (ii + 0.5) * self.resolution
        k = int(np.argmin((cx - x) ** 2 + (cy - y) ** 2))
        return float(cx[k]), float(cy[k])

    def geodesic_to(self, x: float, y: float) -> np.ndarray:
        """Each cell's shortest distance (m) to (x, y) through the regions (inf where none leads)."""
        cell = self.cell(x, y)
        if cell is None:
            return np.full(self.shape, np.inf, dtype=np.float32)
        return geodesic_from(self.regions > 0, self.resolution, cell)


def check_bounds(payload: bytes, config: ServeConfig) -> Grid:
    """The decoded grid if the map is within the bounds (its size checked before it is decoded);
    else :class:`MapRefused` naming the bound."""
    limits = config.map
    if len(payload) > limits.max_cells + 4096:
        raise MapRefused(f"{len(payload)} bytes is more than a map of map.max_cells={limits.max_cells} cells")
    try:
        head = decode_grid(payload)
    except DecodeError as err:
        raise MapRefused(str(err)) from None
    rows, cols = head.cells.shape
    if rows * cols == 0:
        raise MapRefused(f"the grid has no cells ({cols} x {rows})")
    if rows * cols > limits.max_cells:
        raise MapRefused(f"{cols} x {rows} = {rows * cols} cells is more than map.max_cells={limits.max_cells}")
    if not (math.isfinite(head.resolution) and head.resolution >= limits.min_resolution):
        raise MapRefused(f"resolution {head.resolution} m is not a number >= map.min_resolution="
                         f"{limits.min_resolution} m")
    if not all(math.isfinite(v) for v in (*head.origin, head.yaw)):
        raise MapRefused(f"origin {list(head.origin)} (yaw {head.yaw}) is not finite")
    if abs(head.yaw) > 1e-6:
        raise MapRefused(f"origin yaw {head.yaw:.4f} rad: rotated maps are not supported (rotate the image)")
    if head.frame_id != "map":
        raise MapRefused(f"frame '{head.frame_id}': the map must be in frame 'map'")
    return head


def digest(payload: bytes, config: ServeConfig) -> MapDigest:
    """Check and digest an OccupancyGrid payload (:class:`MapRefused` when it is out of bounds)."""
    grid = check_bounds(payload, config)
    walls = grid.cells >= OCCUPIED
    if config.map.unknown_is_wall:
        walls |= grid.cells < 0
    if not walls.any():
        raise MapRefused("the grid has no occupied cell to match scans against")
    if walls.all():
        raise MapRefused("the grid has no free cell")
    field = surface_distance(walls, grid.resolution)
    far = 2.0 * config.localize.inlier_distance
    capped = np.clip(field, -far, far)
    grad_y, grad_x = np.gradient(capped, grid.resolution)
    layers = np.stack([capped, grad_x, grad_y], axis=-1).astype(np.float32)
    regions = components(field >= config.map.clearance).astype(np.int32)
    return MapDigest(grid.stamp_ns, grid.frame_id, grid.resolution, grid.origin, walls, field, layers, far,
                     regions, config.map.clearance)
