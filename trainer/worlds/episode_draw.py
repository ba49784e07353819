"""Episodes anywhere in the maze (``anywhere.enabled``, HIRO's AntMaze protocol): each episode
starts at the centre of a random free cell with a random yaw and drives to the centre of another
random free cell, optionally within a number of cells along the maze's shortest path (a
curriculum's stage). With a fixed ``target`` (``anywhere.to_target``) only the start is
drawn, within the bound of the target: a reverse curriculum (Florensa et al. 2017) whose last
stage holds the maze's start. Drawn from the episode's seed, so a seeded run or evaluation sees the same
pairs again. The sim's reset takes the pair as ``start`` and ``goal``. A tour
(``evaluate --tour``) draws goals one after another the same way.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim_bridge.maze import Maze

PAIR_STEPS = 1000
"""Steps a start/goal pair is given in evaluation (``evaluate --pairs``, periodic evaluation)."""


class MazeDraw:
    """Start and goal cells over the cells reachable from the maze's start."""

    unit = "cells"
    """What :attr:`bound` counts (a curriculum's state names it)."""
    step = 1
    """What a curriculum grows the bound by: one cell move."""

    def __init__(self, maze: Maze, *, max_cells: int = 0, steps_per_move: int = 0, max_steps: int = 0,
                 target: tuple[float, float] | None = None, named: float = 0.0) -> None:
        """``max_cells``: goals at most this many cell moves from the start cell (0: anywhere);
        ``steps_per_move``: each episode may take this many steps per cell move of its pair, plus
        one move's worth, at most ``max_steps`` (0: the run's episode length); ``target``: every
        episode's goal, the start drawn within ``max_cells`` moves of it (None: goals drawn too);
        ``named``: with goals drawn, the share of episodes whose goal is one of the maze's named
        targets, the start drawn within ``max_cells`` moves of it."""
        self.maze = maze
        self.target = target
        self.max_cells = max_cells
        self.named = named
        self.steps_per_move = steps_per_move
        self.max_steps = max_steps
        reach = maze.bfs(maze.cell_of(*maze.start[:2]))
        self.cells = [(int(i), int(j)) for i, j in zip(*np.nonzero(reach >= 0))]
        self._moves: dict[tuple[int, int], np.ndarray] = {}

    @property
    def bound(self) -> float:
        """The bound in force, in cell moves (0: anywhere)."""
        return self.max_cells

    @bound.setter
    def bound(self, value: float) -> None:
        self.max_cells = int(value)

    def moves(self, cell: tuple[int, int]) -> np.ndarray:
        """Cell moves along the shortest path from ``cell`` to every cell (cached)."""
        if cell not in self._moves:
            self._moves[cell] = self.maze.bfs(cell)
        return self._moves[cell]

    def goals_from(self, cell: tuple[int, int]) -> list[tuple[int, int]]:
        """The cells a goal may be drawn from when the episode starts in ``cell``."""
        d = self.moves(cell)
        return [c for c in self.cells if d[c] > 0 and (self.max_cells == 0 or d[c] <= self.max_cells)]

    def _pick(self, rng: np.random.Generator, cell: tuple[int, int]) -> tuple[int, int]:
        """A cell within the bound of ``cell``."""
        cells = self.goals_from(cell)
        return cells[int(rng.integers(len(cells)))]

    def span(self) -> int:
        """The most cell moves a pair can be apart (to the target, when it is fixed)."""
        if self.target is not None:
            return int(np.max(self.moves(self.maze.cell_of(*self.target))))
        return int(max(np.max(self.moves(c)) for c in self.cells))

    def draw(self, seed: int | None) -> dict[str, Any]:
        """The reset fields ``start`` ([x, y, yaw]) and ``goal`` ([x, y]) of an episode."""
        rng = np.random.default_rng(None if seed is None else [int(seed), 0x6D617A65])
        target = self.target if self.target is not None else named_target(self.maze.targets, rng, self.named)
        if target is None:
            start = self.cells[int(rng.integers(len(self.cells)))]
            goal = self._pick(rng, start)
            goal_point = list(self.maze.cell_center(*goal))
        else:  # the moves are symmetric: the cells within the bound of the target
            goal = self.maze.cell_of(*target)
            start = self._pick(rng, goal)
            goal_point = [float(v) for v in target]
        yaw = float(rng.uniform(-math.pi, math.pi))
        out: dict[str, Any] = {"start": [*self.maze.cell_center(*start), yaw], "goal": goal_point}
        if self.steps_per_move:
            steps = self.steps_per_move * (int(self.moves(start)[goal]) + 1)
            out["max_steps"] = min(steps, self.max_steps) if self.max_steps else steps
        return out

    def tour(self, seed: int, n: int, start: tuple[float, float]) -> list[tuple[float, float]]:
        """``n`` goals in turn from ``start``: each the centre of a random cell other than the
        previous goal's (within ``max_cells`` moves of it, if set)."""
        rng = np.random.default_rng([int(seed), 0x746F7572])
        cell, goals = self.maze.cell_of(*start), []
        for _ in range(n):
            choices = self.goals_from(cell)
            cell = choices[int(rng.integers(len(choices)))]
            goals.append(self.maze.cell_center(*cell))
        return goals


def named_target(targets: dict[str, tuple[float, float]], rng: np.random.Generator,
                 share: float) -> tuple[float, float] | None:
    """With probability ``share``, one of a world's named ``targets`` drawn uniformly
    (``anywhere.targets``); else None. Draws nothing from ``rng`` when ``share`` is 0."""
    if not share or not targets or rng.random() >= share:
        return None
    names = sorted(targets)
    x, y = targets[names[int(rng.integers(len(names)))]]
    return float(x), float(y)
