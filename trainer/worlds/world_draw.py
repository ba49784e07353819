"""Episodes anywhere in any world (``anywhere.enabled`` with ``anywhere.max_distance``, or on a
world that is not a cell maze): starts and goals drawn over the free space where the robot fits
with its margin (:class:`sim_bridge.free_space.FreeSpace`'s roomy cells, a point in the middle of
one) in the region reachable from the world's start, bounded in metres of geodesic distance
(:mod:`trainer.worlds.grid_geodesic`) instead of cell moves. The same protocol as :class:`MazeDraw`:
seeded by the episode's seed, a fixed target or a share of named targets, steps for the pair's
length, tours."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hddpg.world import World
from sim_bridge.free_space import FreeSpaceError
from trainer.worlds.episode_draw import named_target
from trainer.worlds.world_source import free_space_of, grid_geodesic_of

MIN_DISTANCE = 1.0
"""A drawn goal lies at least this far (m of geodesic) from its start, where the bound allows it
(a cell move of the paper maze)."""


class WorldDraw:
    """Start and goal points over a world's roomy cells reachable from its start."""

    unit = "metres"
    """What :attr:`bound` measures (a curriculum's state names it)."""

    def __init__(self, world: World, *, max_distance: float = 0.0, step: float = 1.0,
                 steps_per_metre: float = 0.0, max_steps: int = 0, target: tuple[float, float] | None = None,
                 named: float = 0.0) -> None:
        """``max_distance``: goals at most this far (m) from the start (0: anywhere); ``step``: what
        a curriculum grows the bound by; ``steps_per_metre``: each episode may take this many steps
        per metre of its pair, plus one metre's worth, at most ``max_steps`` (0: the run's episode
        length); ``target`` and ``named`` as :class:`trainer.worlds.episode_draw.MazeDraw` takes them."""
        if world.start is None:
            raise FreeSpaceError(f"world '{world.name}' has no start to draw the reachable free space from")
        self.world = world
        self.space = free_space_of(world)
        self.geodesic = grid_geodesic_of(world)
        region = self.space.component(world.start[:2])
        self.cells = self.space.roomy_cells(region) if region else np.zeros((0, 2), dtype=np.int64)
        if len(self.cells) < 2:
            raise FreeSpaceError(f"world '{world.name}': the start {world.start[:2]} reaches no roomy free "
                                 "space to draw episodes over")
        self.bound = float(max_distance)
        self.step = float(step)
        self.steps_per_metre = steps_per_metre
        self.max_steps = max_steps
        self.target = target
        self.named = named

    def distances(self, point: tuple[float, float]) -> np.ndarray:
        """Geodesic distance (m) from ``point`` to each of :attr:`cells` (symmetric: to or from)."""
        return self.geodesic.at_cells(point, self.cells)

    def _pick(self, rng: np.random.Generator, point: tuple[float, float]) -> tuple[float, float]:
        """A point within the bound of ``point`` (at least :data:`MIN_DISTANCE` away when any is)."""
        d = self.distances(point)
        ok = np.isfinite(d) & (d >= MIN_DISTANCE) & ((d <= self.bound) if self.bound else True)
        if not ok.any():
            ok = np.isfinite(d) & (d > 0) & (d <= max(self.bound, MIN_DISTANCE))
        row, col = self.cells[np.flatnonzero(ok)[int(rng.integers(int(ok.sum())))]]
        return self.space.cell_point(rng, int(row), int(col))

    def span(self) -> float:
        """The longest geodesic (m) between two drawable points (to the target, when fixed): from
        the farthest cell from the start, the farthest from it (a double sweep)."""
        if self.target is not None:
            return float(np.max(self.distances(self.target)))
        far = self.cells[int(np.argmax(np.where(np.isfinite(d := self.distances(self.world.start[:2])), d, -1)))]
        d = self.distances(self.world.cell_center(int(far[0]), int(far[1])))
        return float(np.max(d[np.isfinite(d)]))

    def draw(self, seed: int | None) -> dict[str, Any]:
        """The reset fields ``start`` ([x, y, yaw]), ``goal`` ([x, y]) and, with steps per metre,
        ``max_steps`` of an episode; ``jitter_xy`` 0 over an evaluation's jitter (a start drawn
        with :data:`sim_bridge.free_space.MARGIN` to spare, moved 0.1 m, may put the chassis into a wall)."""
        rng = np.random.default_rng(None if seed is None else [int(seed), 0x6D617A65])
        target = self.target if self.target is not None else named_target(self.world.targets, rng, self.named)
        if target is None:
            row, col = self.cells[int(rng.integers(len(self.cells)))]
            start = self.space.cell_point(rng, int(row), int(col))
            goal = self._pick(rng, start)
        else:
            goal, start = (float(target[0]), float(target[1])), self._pick(rng, target)
        out: dict[str, Any] = {"start": [*start, float(rng.uniform(-math.pi, math.pi))], "goal": list(goal),
                               "jitter_xy": 0.0}
        if self.steps_per_metre:
            metres = float(self.geodesic(np.array([start]), np.array(goal))[0])
            steps = int(math.ceil(self.steps_per_metre * (metres + 1.0)))
            out["max_steps"] = min(steps, self.max_steps) if self.max_steps else steps
        return out

    def tour(self, seed: int, n: int, start: tuple[float, float]) -> list[tuple[float, float]]:
        """``n`` goals in turn from ``start``, each drawn within the bound of the one before."""
        rng = np.random.default_rng([int(seed), 0x746F7572])
        goals, here = [], (float(start[0]), float(start[1]))
        for _ in range(n):
            here = self._pick(rng, here)
            goals.append(here)
        return goals
