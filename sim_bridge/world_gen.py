"""Seeded generated worlds a TurtleBot3 may meet: mazes, rooms joined by doors, halls, warehouses.

``generate(seed, kind)`` is a pure function of its arguments. Every kind draws what real maps vary
in: the wall thickness (0.05 to 0.2 m), single-cell breaks in walls (a scanning artefact; too
narrow for the robot, and sealed in the simulator's geometry), clutter (boxes that never cut the
free space in two), and unknown space (-1) beyond the outer wall, as a SLAM map has. The start and
three targets T1-T3 (scenarios 1-3, nearer to farther) are drawn from the free space reachable
from the start with the robot's clearance (:mod:`sim_bridge.free_space`), so every generated
world passes ``hddpg sim --check``.

Kinds: ``maze`` (a perfect maze with some loops, corridors 1 to 1.5 m), ``rooms`` (a floor split
into rooms, each wall with a door of 0.8 to 1.1 m), ``hall`` (an open hall with pillars and rows of
shelves), ``warehouse`` (30 x 50 m at 0.03 m: racks in rows, cross aisles and pillars).
"""

from __future__ import annotations

import math

import numpy as np
from hddpg.world import FREE, OCCUPIED, UNKNOWN, Scenario, World
from sim_bridge.free_space import FreeSpace

KINDS = ("maze", "rooms", "hall", "warehouse")
MARGIN = 0.5
"""Unknown space (m) around the outer wall."""
SPEED = 0.22 * 0.2
"""Metres per step at the policy's top speed, for the scenarios' step budgets."""


class Canvas:
    """A W x H m floor inside an outer wall, drawn in metres from its lower-left inner corner."""

    def __init__(self, width: float, height: float, resolution: float, thickness: float) -> None:
        self.resolution = resolution
        self.offset = MARGIN + thickness
        n = lambda m: int(round(m / resolution))  # noqa: E731
        self.cells = np.full((n(height + 2 * self.offset), n(width + 2 * self.offset)), UNKNOWN, dtype=np.int8)
        self.cells[n(MARGIN):-n(MARGIN), n(MARGIN):-n(MARGIN)] = OCCUPIED
        self.fill(0.0, 0.0, width, height, FREE)
        self.width, self.height, self.thickness = width, height, thickness

    def _span(self, a: float, b: float) -> slice:
        lo, hi = sorted((a, b))
        return slice(int(round((lo + self.offset) / self.resolution)), int(round((hi + self.offset) / self.resolution)))

    def fill(self, x0: float, y0: float, x1: float, y1: float, value: int = OCCUPIED) -> None:
        """Set the cells of the rectangle [x0, x1] x [y0, y1] (m) to ``value``."""
        self.cells[self._span(y0, y1), self._span(x0, x1)] = value

    def wall(self, x0: float, y0: float, x1: float, y1: float) -> None:
        """A wall of the canvas's thickness along an axis-aligned segment."""
        h = self.thickness / 2
        self.fill(min(x0, x1) - h, min(y0, y1) - h, max(x0, x1) + h, max(y0, y1) + h)

    def world(self, name: str) -> World:
        return World(name, self.cells, self.resolution, (-self.offset - self.width / 2,
                                                         -self.offset - self.height / 2, 0.0),
                     source=f"random:{name}")


def generate(seed: int, kind: str = "") -> World:
    """The world of ``seed`` (``kind`` one of :data:`KINDS`; empty: drawn from the seed)."""
    rng = np.random.default_rng(seed)
    kind = kind or str(rng.choice(KINDS[:3]))
    if kind not in KINDS:
        raise ValueError(f"world kind must be one of {', '.join(KINDS)}, got {kind!r}")
    canvas = {"maze": _maze, "rooms": _rooms, "hall": _hall, "warehouse": _warehouse}[kind](rng)
    _break_walls(canvas, rng)
    return _with_tasks(canvas.world(f"{seed}:{kind}"), rng)


def _thickness(rng: np.random.Generator) -> float:
    return float(rng.choice([0.05, 0.1, 0.15, 0.2]))


def _maze(rng: np.random.Generator) -> Canvas:
    """A perfect maze (depth-first) of 1 to 1.5 m corridors, a tenth of its inner walls removed."""
    t, corridor = _thickness(rng), float(rng.choice([1.0, 1.2, 1.5]))
    cols, rows = int(rng.integers(5, 9)), int(rng.integers(5, 9))
    pitch = corridor + t
    canvas = Canvas(cols * pitch - t, rows * pitch - t, 0.05, t)
    east = np.ones((rows, cols - 1), dtype=bool)  # wall between (r, c) and (r, c + 1)
    north = np.ones((rows - 1, cols), dtype=bool)  # wall between (r, c) and (r + 1, c)
    seen, stack = {(0, 0)}, [(0, 0)]
    while stack:
        r, c = stack[-1]
        options = [(r + dr, c + dc) for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0))
                   if 0 <= r + dr < rows and 0 <= c + dc < cols and (r + dr, c + dc) not in seen]
        if not options:
            stack.pop()
            continue
        nr, nc = options[int(rng.integers(len(options)))]
        if nr == r:
            east[r, min(c, nc)] = False
        else:
            north[min(r, nr), c] = False
        seen.add((nr, nc))
        stack.append((nr, nc))
    east &= rng.uniform(size=east.shape) > 0.1
    north &= rng.uniform(size=north.shape) > 0.1
    edge = -t / 2
    for r, c in zip(*np.nonzero(east)):
        x = (c + 1) * pitch + edge
        canvas.wall(x, r * pitch + edge, x, (r + 1) * pitch + edge)
    for r, c in zip(*np.nonzero(north)):
        y = (r + 1) * pitch + edge
        canvas.wall(c * pitch + edge, y, (c + 1) * pitch + edge, y)
    return canvas


def _rooms(rng: np.random.Generator) -> Canvas:
    """A floor split again and again (at most 5 m rooms, at least 2.5 m), a door in every split."""
    t = _thickness(rng)
    canvas = Canvas(float(rng.uniform(10, 16)), float(rng.uniform(8, 12)), 0.05, t)
    pending = [(0.0, 0.0, canvas.width, canvas.height)]
    while pending:
        x0, y0, x1, y1 = pending.pop()
        w, h = x1 - x0, y1 - y0
        if max(w, h) <= 5.0:
            continue
        door = float(rng.uniform(0.8, 1.1))
        if w >= h:
            x = float(rng.uniform(x0 + 2.5, x1 - 2.5))
            d = float(rng.uniform(y0 + 0.3, y1 - 0.3 - door))
            canvas.wall(x, y0, x, d)
            canvas.wall(x, d + door, x, y1)
            canvas.fill(x - t, d, x + t, d + door, FREE)
            pending += [(x0, y0, x, y1), (x, y0, x1, y1)]
        else:
            y = float(rng.uniform(y0 + 2.5, y1 - 2.5))
            d = float(rng.uniform(x0 + 0.3, x1 - 0.3 - door))
            canvas.wall(x0, y, d, y)
            canvas.wall(d + door, y, x1, y)
            canvas.fill(d, y - t, d + door, y + t, FREE)
            pending += [(x0, y0, x1, y), (x0, y, x1, y1)]
    _clutter(canvas, rng, int(rng.integers(4, 10)), (0.2, 0.6))
    return canvas


def _shelves(canvas: Canvas, x0: float, x1: float, depth: float, aisle: float, length: float,
             cross: float) -> None:
    """Rows of shelves along x between x0 and x1, ``aisle`` apart, broken by cross aisles."""
    y = aisle
    while y + depth + aisle <= canvas.height:
        x = x0
        while x + length <= x1:
            canvas.fill(x, y, x + length, y + depth)
            x += length + cross
        y += depth + aisle


def _pillars(canvas: Canvas, spacing: float, size: float, x_max: float) -> None:
    """Square pillars of side ``size`` on a lattice ``spacing`` apart, left of ``x_max``."""
    for x in np.arange(spacing / 2, x_max - 0.5, spacing):
        for y in np.arange(spacing / 2, canvas.height - 0.5, spacing):
            canvas.fill(x - size / 2, y - size / 2, x + size / 2, y + size / 2)


def _hall(rng: np.random.Generator) -> Canvas:
    """An open hall: pillars on a 3-4 m lattice in one half, rows of shelves in the other."""
    canvas = Canvas(float(rng.uniform(12, 20)), float(rng.uniform(10, 16)), 0.05, _thickness(rng))
    half = canvas.width / 2
    _shelves(canvas, half + 1.0, canvas.width - 1.0, float(rng.uniform(0.5, 1.0)),
             float(rng.uniform(1.2, 2.0)), float(rng.uniform(2.5, 5.0)), float(rng.uniform(1.2, 1.8)))
    _pillars(canvas, float(rng.uniform(3.0, 4.0)), float(rng.uniform(0.3, 0.5)), half)
    _clutter(canvas, rng, int(rng.integers(3, 8)), (0.1, 0.4))
    return canvas


def _warehouse(rng: np.random.Generator) -> Canvas:
    """30 x 50 m at 0.03 m: racks 1 m deep in rows 2-3 m apart, cross aisles, pillars."""
    canvas = Canvas(30.0, 50.0, 0.03, 0.2)
    _shelves(canvas, 2.0, 28.0, 1.0, float(rng.uniform(2.0, 3.0)), 10.0, 2.0)
    _pillars(canvas, 10.0, 0.4, canvas.width)
    _clutter(canvas, rng, 20, (0.2, 0.6))
    return canvas


def _main_component(canvas: Canvas) -> int:
    """Cells of the largest passable region (robot clearance) of the canvas."""
    labels = FreeSpace(canvas.world("draft")).labels
    return int(np.bincount(labels.ravel())[1:].max(initial=0))


def _clutter(canvas: Canvas, rng: np.random.Generator, count: int, sizes: tuple[float, float]) -> None:
    """Up to ``count`` boxes of sides within ``sizes``, each kept only if the largest passable
    region loses no more than the box's own inflated area (it cut nothing off)."""
    before = _main_component(canvas)
    res = canvas.resolution
    for _ in range(count):
        w, h = rng.uniform(*sizes, size=2)
        x, y = rng.uniform(0.5, canvas.width - 0.5), rng.uniform(0.5, canvas.height - 0.5)
        saved = canvas.cells.copy()
        canvas.fill(x, y, x + w, y + h)
        after = _main_component(canvas)
        allowed = (w + 0.6) * (h + 0.6) / res ** 2
        if before - after > allowed:
            canvas.cells = saved
        else:
            before = after


def _break_walls(canvas: Canvas, rng: np.random.Generator) -> None:
    """Clear a few single wall cells whose two sides along a row or a column are free (a break
    in a one-cell-thick wall, as scans leave them)."""
    c = canvas.cells
    walls, free = c == OCCUPIED, c == FREE
    across = walls.copy()
    across[:, 1:-1] &= free[:, :-2] & free[:, 2:]
    across[:, [0, -1]] = False
    along = walls.copy()
    along[1:-1] &= free[:-2] & free[2:]
    along[[0, -1]] = False
    rows, cols = np.nonzero(across | along)
    if len(rows):
        pick = rng.choice(len(rows), size=min(len(rows), int(rng.integers(3, 9))), replace=False)
        c[rows[pick], cols[pick]] = FREE


def _with_tasks(world: World, rng: np.random.Generator) -> World:
    """The world with a start and three targets T1-T3 (scenarios 1-3, nearer to farther) drawn
    from the free space reachable from the start with the robot's clearance."""
    space = FreeSpace(world)
    start = space.draw_start(rng)
    candidates = [space.draw_goal(rng, start[:2]) for _ in range(48)]
    order = sorted(candidates, key=lambda p: math.dist(p, start[:2]))
    picks = [order[int(q * (len(order) - 1))] for q in (0.35, 0.7, 1.0)]
    targets = {f"T{i + 1}": (round(p[0], 3), round(p[1], 3)) for i, p in enumerate(picks)}
    scenarios = {i + 1: Scenario(f"T{i + 1}", max(500, int(math.ceil(4 * math.dist(p, start[:2]) / SPEED / 100)) * 100))
                 for i, p in enumerate(picks)}
    return World(world.name, world.cells, world.resolution, world.origin, start=start, targets=targets,
                 scenarios=scenarios, source=world.source)

