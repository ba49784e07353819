"""The walls of a grid world as MuJoCo boxes: few boxes, and only the nearby ones in the physics.

A world's wall cells are merged into boxes: the runs of wall cells along each row, a run extended
upward while the next row holds the very same run (a straight wall of any length is one box), plus
a frame just outside the grid (off the grid is a wall). Single free cells between two wall cells
(a 1-cell gap in a wall, a scanning artefact of real maps) are sealed first, so no ray slips through.

MuJoCo computes every geom's pose at every physics step, so 1 300 static boxes (the Nav2 depot)
make a step five times slower than the paper maze's 39, and ``mj_multiRay`` pays about 20 ns per
geom in the model, near or far. So the physics holds a few wall slots that :class:`WallWindow`
moves to the boxes within :data:`WINDOW` of the robot (again whenever the robot has moved
:data:`SLACK` from where they were placed), and the lidar casts against :class:`LidarTiles`:
static models, never stepped, one per :data:`TILE` square of the grid, each holding the boxes
within the lidar's range of its square.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from hddpg.world import World

MAX_SLOTS = 128
"""At most this many wall boxes in the physics model (the nearest ones when more lie in the window)."""
MIN_SLOTS = 8
WINDOW = 0.35
"""Radius (m) around the robot within which walls must be in the physics: the chassis reaches
0.255 m from base_footprint, and the window follows every 50 ms (1.3 cm of travel)."""
SLACK = 0.2
"""The window moves once the robot is this far (m) from its centre."""
TILE = 2.0
"""Side (m) of the squares the lidar's static models cover."""
PARKED = (0.0, 0.0, -50.0)
"""Where an unused slot waits (under the floor, out of reach)."""


def sealed(walls: np.ndarray) -> np.ndarray:
    """``walls`` with every free cell between two wall cells (left and right, below and above, or
    diagonally opposite) made a wall."""
    padded = np.pad(walls, 1, constant_values=False)
    c = padded[1:-1, 1:-1]
    left, right = padded[1:-1, :-2], padded[1:-1, 2:]
    down, up = padded[:-2, 1:-1], padded[2:, 1:-1]
    dl, ur = padded[:-2, :-2], padded[2:, 2:]
    dr, ul = padded[:-2, 2:], padded[2:, :-2]
    return c | (left & right) | (down & up) | (dl & ur) | (dr & ul)


def merged_boxes(walls: np.ndarray) -> np.ndarray:
    """Wall cells as boxes ``[row0, row1, col0, col1]`` (half-open), int64 (n, 4)."""
    boxes: list[tuple[int, int, int, int]] = []
    open_runs: dict[tuple[int, int], int] = {}
    for r in range(walls.shape[0] + 1):
        if r < walls.shape[0]:
            edges = np.diff(np.concatenate(([0], walls[r].astype(np.int8), [0])))
            runs = list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))
        else:
            runs = []
        still = {run: open_runs.pop(run, r) for run in runs}
        boxes += [(r0, r, c0, c1) for (c0, c1), r0 in open_runs.items()]
        open_runs = still
    return np.array(sorted(boxes), dtype=np.int64).reshape(-1, 4)


def frame_boxes(rows: int, cols: int) -> np.ndarray:
    """Four one-cell boxes just outside a ``rows`` x ``cols`` grid, closing it."""
    return np.array([[-1, rows + 1, -1, 0], [-1, rows + 1, cols, cols + 1],
                     [-1, 0, 0, cols], [rows, rows + 1, 0, cols]], dtype=np.int64)


class WallBoxes:
    """A world's wall boxes: grid-frame centres (n, 2) and half sizes (n, 2), and their world poses;
    with ``seen`` (bool cells), only the boxes holding one of those cells."""

    def __init__(self, world: World, seen: np.ndarray | None = None) -> None:
        cells = merged_boxes(sealed(world.walls))
        if seen is not None:
            area = np.pad(seen.astype(np.int64), ((1, 0), (1, 0))).cumsum(axis=0).cumsum(axis=1)
            r0, r1, c0, c1 = cells.T
            cells = cells[area[r1, c1] - area[r0, c1] - area[r1, c0] + area[r0, c0] > 0]
        cells = np.concatenate([cells, frame_boxes(world.rows, world.cols)])
        res = world.resolution
        self.grid_centres = np.stack([cells[:, 2] + cells[:, 3], cells[:, 0] + cells[:, 1]], axis=1) * (res / 2)
        self.half = np.stack([cells[:, 3] - cells[:, 2], cells[:, 1] - cells[:, 0]], axis=1) * (res / 2)
        self.centres = world.to_world(self.grid_centres)
        self.yaw = float(world.origin[2])
        self._world = world
        self._squares: dict[tuple[int, int, float], np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.half)

    def gaps(self, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        """Distance (m) from each box to the grid-frame rectangle [low, high] (0 where they meet)."""
        gap = np.maximum(np.maximum(low - (self.grid_centres + self.half), (self.grid_centres - self.half) - high), 0.0)
        return np.hypot(gap[:, 0], gap[:, 1])

    def near(self, x: float, y: float, radius: float, limit: int) -> np.ndarray:
        """Indices of the boxes within ``radius`` of world point (x, y), the nearest ``limit``
        (looked for among those within ``radius`` of the point's metre square, cached per square)."""
        p = self._world.to_grid(np.array([[x, y]]))[0]
        key = (math.floor(p[0]), math.floor(p[1]), radius)
        if key not in self._squares:
            low = np.array(key[:2], dtype=np.float64)
            self._squares[key] = np.flatnonzero(self.gaps(low, low + 1.0) < radius)
        candidates = self._squares[key]
        gap = np.maximum(np.abs(self.grid_centres[candidates] - p) - self.half[candidates], 0.0)
        dist = np.hypot(gap[:, 0], gap[:, 1])
        inside = np.flatnonzero(dist < radius)
        if len(inside) > limit:
            inside = inside[np.argsort(dist[inside], kind="stable")[:limit]]
        return candidates[inside]

    def slots_needed(self, radius: float, where: np.ndarray) -> int:
        """The most boxes within ``radius`` of a cell of ``where`` (bool cells; each box counted over
        its bounding rectangle grown by ``radius``, a superset), within [MIN_SLOTS, MAX_SLOTS]."""
        w = self._world
        low = np.floor((self.grid_centres - self.half - radius) / w.resolution).astype(np.int64)
        high = np.ceil((self.grid_centres + self.half + radius) / w.resolution).astype(np.int64)
        cols, rows = np.clip(low[:, 0], 0, w.cols), np.clip(low[:, 1], 0, w.rows)
        cols2, rows2 = np.clip(high[:, 0], 0, w.cols), np.clip(high[:, 1], 0, w.rows)
        counts = np.zeros((w.rows + 1, w.cols + 1), dtype=np.int64)
        for r, c, sign in ((rows, cols, 1), (rows, cols2, -1), (rows2, cols, -1), (rows2, cols2, 1)):
            np.add.at(counts, (r, c), sign)
        counts = counts.cumsum(axis=0).cumsum(axis=1)[:-1, :-1]
        most = int(counts[where].max()) if where.any() else 0
        return min(max(most, MIN_SLOTS), MAX_SLOTS)

    def geoms_xml(self, height: float, indices: np.ndarray | None = None) -> str:
        """MJCF geoms (class ``wall``) of the boxes (all, or ``indices``)."""
        chosen = range(len(self)) if indices is None else indices
        return "\n".join(
            f'    <geom name="wall_{k}" class="wall" pos="{self.centres[k, 0]:.5f} {self.centres[k, 1]:.5f} '
            f'{height / 2:.4f}" size="{self.half[k, 0]:.5f} {self.half[k, 1]:.5f} {height / 2:.4f}" '
            f'euler="0 0 {self.yaw:.6f}"/>' for k in chosen)


class LidarTiles:
    """Static wall models for the lidar, one per :data:`TILE` square of the grid, built on first
    use; each holds the boxes within ``reach`` (the lidar's range) of its square."""

    def __init__(self, boxes: WallBoxes, height: float, reach: float) -> None:
        self.boxes = boxes
        self.height = height
        self.reach = reach
        self._tiles: dict[tuple[int, int], tuple[mujoco.MjModel, mujoco.MjData]] = {}

    def at(self, x: float, y: float) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The model and data of the square holding world point (x, y)."""
        x0, y0, yaw = self.boxes._world.origin
        c, s = math.cos(yaw), math.sin(yaw)
        u, v = c * (x - x0) + s * (y - y0), -s * (x - x0) + c * (y - y0)
        key = (math.floor(u / TILE), math.floor(v / TILE))
        if key not in self._tiles:
            low = np.array(key, dtype=np.float64) * TILE
            near = np.flatnonzero(self.boxes.gaps(low, low + TILE) < self.reach)
            xml = ('<mujoco><default><default class="wall"><geom type="box" group="0"/></default></default>'
                   f"<worldbody>\n{self.boxes.geoms_xml(self.height, near)}\n</worldbody></mujoco>")
            model = mujoco.MjModel.from_xml_string(xml)
            data = mujoco.MjData(model)
            mujoco.mj_kinematics(model, data)
            self._tiles[key] = (model, data)
        return self._tiles[key]


def slots_xml(count: int, yaw: float) -> str:
    """MJCF of ``count`` parked wall slots (class ``wall``) turned by the map's ``yaw``."""
    x, y, z = PARKED
    return "\n".join(f'    <geom name="wall_slot_{k}" class="wall" pos="{x} {y} {z}" size="0.01 0.01 0.01" '
                     f'euler="0 0 {yaw:.6f}"/>' for k in range(count))


class WallWindow:
    """Moves the physics model's wall slots to the boxes near the robot."""

    def __init__(self, boxes: WallBoxes, model: mujoco.MjModel, height: float) -> None:
        self.boxes = boxes
        self.model = model
        self.height = height
        names = (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(model.ngeom))
        self.slots = np.array([g for g, name in enumerate(names) if name.startswith("wall_slot_")])
        if not len(self.slots):
            raise ValueError("the physics model has no wall slots (build it with the world's slots)")
        self.centre: tuple[float, float] | None = None
        self.shown = 0
        self.overflows = 0
        """Times more boxes lay in the window than there are slots (the nearest were taken)."""

    def follow(self, x: float, y: float) -> None:
        """Place the slots around (x, y) unless the robot is still within :data:`SLACK` of the centre."""
        if self.centre is not None and math.hypot(x - self.centre[0], y - self.centre[1]) < SLACK:
            return
        self.place(x, y)

    def place(self, x: float, y: float) -> None:
        """Put the boxes within :data:`WINDOW` + :data:`SLACK` of (x, y) into the slots."""
        count = len(self.slots)
        near = self.boxes.near(x, y, WINDOW + SLACK, count + 1)
        if len(near) > count:
            self.overflows += 1
            near = near[:count]
        m, n, h = self.model, len(near), self.height / 2
        used, idle = self.slots[:n], self.slots[n:self.shown]
        m.geom_pos[used, :2] = self.boxes.centres[near]
        m.geom_pos[used, 2] = h
        m.geom_size[used, :2] = self.boxes.half[near]
        m.geom_size[used, 2] = h
        m.geom_aabb[used, 3:5] = self.boxes.half[near]
        m.geom_aabb[used, 5] = h
        m.geom_rbound[used] = np.linalg.norm(m.geom_size[used], axis=1)
        m.geom_pos[idle] = PARKED
        self.shown = n
        self.centre = (x, y)
