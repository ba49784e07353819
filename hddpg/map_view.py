"""The map-aware high level's input (``hierarchy.map_view``): what the map says around the robot
and toward the goal, built the same way by the trainer and the policy server (numpy only).

The state is a flat float32 vector (:meth:`MapViewSpec.columns`):

- ``x, y, goal_x, goal_y``: the robot and the goal in the map frame. The networks never read them
  (nothing learned depends on absolute coordinates); the actor adds its offset to ``x, y``, and the
  trainer's bookkeeping (correction, imagined transitions) reads them as it reads the paper's state.
- ``goal_dx, goal_dy``: the goal's offset from the robot over :attr:`MapViewSpec.goal_scale`, clipped
  to [-1, 1]; ``geodesic_left``: the robot's geodesic distance to the goal over
  :attr:`MapViewSpec.left_scale`, clipped to [0, 1] (1 where no way is known).
- ``clear_R_C``: a world-aligned crop of ``size`` x ``size`` points ``cell`` apart centred on the
  robot (row R south to north, column C west to east): the distance from the walls' surface at
  each point over :attr:`MapViewSpec.clearance_cap`, clipped to [0, 1] (0 on a wall, unknown or off
  the map). A distance, not an occupancy sample: a 5 cm wall between two points still shows.
- ``geo_R_C``: at the same points, the geodesic distance to the goal minus the robot's own, over
  :attr:`MapViewSpec.geodesic_scale`, clipped to [-1, 1] (1 where the point is not traversable).

The map's layers are those the server digests (:mod:`policy_server.map_digest`): walls are occupied
cells (and unknown ones), the surface distance an exact EDT, the traversable cells those at least
``clearance`` from the walls, and the goal's field the 8-connected Dijkstra of
:func:`hddpg.grid_paths.geodesic_from` over them. :class:`MapLayers` builds them from an occupancy
grid for the trainer; the server passes its own digest's arrays, which are the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hddpg.grid_paths import geodesic_from, surface_distance

OCCUPIED = 50
"""Cells at or above this occupancy are walls (the server's rule)."""
LEFT_REACH = 0.3
"""The robot's geodesic distance is the best of the cells within this much (m) of it (field plus the
straight leg): a robot nearer a wall than the field's clearance still has one, and no cell beyond a
wall is that near (the field's cells keep 0.2 m from every wall's surface)."""
POSE_COLUMNS = ("x", "y", "goal_x", "goal_y")
SCALAR_COLUMNS = ("goal_dx", "goal_dy", "geodesic_left")
CHANNELS = ("clear", "geo")


@dataclass(frozen=True)
class MapViewSpec:
    """The crop's size and resolution and the scales of the map-aware high state.

    15 x 15 points 0.2 m apart span 2.8 m: every subgoal the high level may propose (within 1 m of
    the robot) lies inside, with 0.4 m of map around it (the subgoal test's clearance)."""

    size: int = 15
    cell: float = 0.2
    clearance_cap: float = 0.5
    geodesic_scale: float = 2.0
    goal_scale: float = 10.0
    left_scale: float = 20.0

    def __post_init__(self) -> None:
        if self.size < 3 or self.size % 2 == 0:
            raise ValueError(f"map view size must be an odd number >= 3, got {self.size}")
        if not self.cell > 0:
            raise ValueError(f"map view cell must be > 0 m, got {self.cell}")

    @property
    def columns(self) -> tuple[str, ...]:
        """The state's column names, in order."""
        crop = tuple(f"{ch}_{r:02d}_{c:02d}" for ch in CHANNELS for r in range(self.size) for c in range(self.size))
        return POSE_COLUMNS + SCALAR_COLUMNS + crop

    @property
    def dim(self) -> int:
        return len(POSE_COLUMNS) + len(SCALAR_COLUMNS) + len(CHANNELS) * self.size ** 2

    @property
    def crop_start(self) -> int:
        """Index of the crop's first column (the scalars come before it)."""
        return len(POSE_COLUMNS) + len(SCALAR_COLUMNS)

    def offsets(self) -> np.ndarray:
        """The crop points' offsets from the robot along one axis (m)."""
        return (np.arange(self.size) - self.size // 2) * self.cell

    def to_dict(self) -> dict[str, float]:
        return {"size": self.size, "cell": self.cell, "clearance_cap": self.clearance_cap,
                "geodesic_scale": self.geodesic_scale, "goal_scale": self.goal_scale, "left_scale": self.left_scale}


@dataclass(frozen=True)
class MapLayers:
    """An occupancy grid's layers the view samples: the surface distance and the traversable cells."""

    resolution: float
    origin: tuple[float, float]
    surface: np.ndarray
    """float32 [row, col]: signed distance (m) from the walls' surface, positive in free space."""
    traversable: np.ndarray
    """bool [row, col]: cells at least the clearance from the walls (the goal field runs over them)."""

    @classmethod
    def from_cells(cls, cells: np.ndarray, resolution: float, origin: tuple[float, float], *,
                   clearance: float = 0.2, unknown_is_wall: bool = True) -> "MapLayers":
        """The layers of an OccupancyGrid's cells (-1 unknown, 0-100), as the server digests them:
        the resolution rounded to the float32 an OccupancyGrid carries, so both index the same cells."""
        resolution = float(np.float32(resolution))
        walls = cells >= OCCUPIED
        if unknown_is_wall:
            walls |= cells < 0
        surface = surface_distance(walls, resolution)
        return cls(resolution, (float(origin[0]), float(origin[1])), surface, surface >= clearance)

    def cell(self, x: float, y: float) -> tuple[int, int] | None:
        """The [row, col] of a point, None off the grid."""
        col = math.floor((x - self.origin[0]) / self.resolution)
        row = math.floor((y - self.origin[1]) / self.resolution)
        rows, cols = self.surface.shape
        return (row, col) if 0 <= row < rows and 0 <= col < cols else None

    def goal_field(self, goal: tuple[float, float]) -> np.ndarray:
        """Each cell's geodesic distance (m) to ``goal`` over the traversable cells (inf where none
        leads, everywhere when the goal is off the grid): the server's ``MapDigest.geodesic_to``."""
        cell = self.cell(*goal)
        if cell is None:
            return np.full(self.surface.shape, np.inf, dtype=np.float32)
        return geodesic_from(self.traversable, self.resolution, cell)


def _sample(grid: np.ndarray, origin: tuple[float, float], resolution: float, xs: np.ndarray, ys: np.ndarray,
            outside: float) -> np.ndarray:
    """``grid`` at the world points (xs, ys) (the cell each lies in), ``outside`` off the grid."""
    col = np.floor((xs - origin[0]) / resolution).astype(np.int64)
    row = np.floor((ys - origin[1]) / resolution).astype(np.int64)
    rows, cols = grid.shape
    on = (row >= 0) & (col >= 0) & (row < rows) & (col < cols)
    return np.where(on, grid[np.clip(row, 0, rows - 1), np.clip(col, 0, cols - 1)], outside)


def _left(field: np.ndarray, origin: tuple[float, float], resolution: float, x: float, y: float) -> float:
    """The geodesic distance (m) of a robot at (x, y): the least of field plus the straight leg over
    the cells whose centres lie within :data:`LEFT_REACH` of it (inf when none has a way)."""
    r = math.ceil(LEFT_REACH / resolution)
    col, row = math.floor((x - origin[0]) / resolution), math.floor((y - origin[1]) / resolution)
    rows, cols = field.shape
    r0, r1, c0, c1 = max(row - r, 0), min(row + r + 1, rows), max(col - r, 0), min(col + r + 1, cols)
    if r0 >= r1 or c0 >= c1:
        return math.inf
    cy = origin[1] + (np.arange(r0, r1) + 0.5) * resolution
    cx = origin[0] + (np.arange(c0, c1) + 0.5) * resolution
    leg = np.hypot(cx[None, :] - x, cy[:, None] - y)
    return float(np.min(np.where(leg <= LEFT_REACH, field[r0:r1, c0:c1] + leg, np.inf)))


def high_state(surface: np.ndarray, field: np.ndarray | None, resolution: float, origin: tuple[float, float],
               position: tuple[float, float], goal: tuple[float, float], spec: MapViewSpec) -> np.ndarray:
    """The map-aware high state (:meth:`MapViewSpec.columns`) of a robot at ``position`` toward
    ``goal`` on a map with these layers: ``surface`` its surface distance, ``field`` the goal's
    geodesic field on the same grid (None: not known yet, read as no way)."""
    x, y = float(position[0]), float(position[1])
    gx, gy = float(goal[0]), float(goal[1])
    d = spec.offsets()
    xs, ys = x + d[None, :], y + d[:, None]
    clear = np.clip(_sample(surface, origin, resolution, xs, ys, -np.inf) / spec.clearance_cap, 0.0, 1.0)
    if field is None:
        geo, left = np.ones_like(clear), np.inf
    else:
        g = _sample(field, origin, resolution, xs, ys, np.inf).astype(np.float64)
        left = _left(field, origin, resolution, x, y)
        geo = np.ones_like(clear) if not math.isfinite(left) else np.where(
            np.isfinite(g), np.clip((g - left) / spec.geodesic_scale, -1.0, 1.0), 1.0)
    out = np.empty(spec.dim, dtype=np.float32)
    out[:4] = (x, y, gx, gy)
    out[4] = min(max((gx - x) / spec.goal_scale, -1.0), 1.0)
    out[5] = min(max((gy - y) / spec.goal_scale, -1.0), 1.0)
    out[6] = min(left / spec.left_scale, 1.0)
    n = spec.size ** 2
    out[spec.crop_start:spec.crop_start + n] = clear.ravel()
    out[spec.crop_start + n:] = geo.ravel()
    return out
