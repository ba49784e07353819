"""A curriculum over the maze (``run.anywhere_grow``): with ``run.anywhere`` and a first bound
``run.anywhere_max_cells``, goals are drawn at most that many cell moves from the start along
the maze's shortest path, and the bound grows by one move whenever the success rate of the last
``run.anywhere_window`` training episodes reaches ``run.anywhere_grow``, until it spans the
maze. Short hops first teach the low level to drive and avoid walls everywhere; longer ones then
need the high level's subgoals (HIRO's AntMaze protocol with a goal-distance curriculum)."""

from __future__ import annotations

from collections import deque

import numpy as np

from trainer.episode_draw import MazeDraw


class CellCurriculum:
    """Grows the bound of a shared :class:`MazeDraw` from the training episodes' outcomes."""

    def __init__(self, draw: MazeDraw, *, threshold: float, window: int) -> None:
        self.draw = draw
        self.threshold = threshold
        self.recent: deque[bool] = deque(maxlen=window)
        self.span = draw.span()
        """The most cell moves between two reachable cells: a bound this large is no bound."""

    @property
    def cells(self) -> int:
        """The bound in force (0: anywhere)."""
        return self.draw.max_cells

    def book(self, success: bool) -> bool:
        """Count one finished episode; True when the bound grew with it."""
        if self.cells == 0:
            return False
        self.recent.append(success)
        if len(self.recent) < self.recent.maxlen or np.mean(self.recent) < self.threshold:
            return False
        self.draw.max_cells = 0 if self.cells + 1 >= self.span else self.cells + 1
        self.recent.clear()
        return True

    def state(self) -> dict[str, object]:
        """What a checkpoint keeps to resume the curriculum where it was."""
        return {"cells": self.cells, "recent": list(self.recent)}

    def load(self, state: dict[str, object] | None) -> None:
        """Continue from :meth:`state` (None: from the configured first bound)."""
        if state:
            self.draw.max_cells = int(state["cells"])  # type: ignore[arg-type]
            self.recent.clear()
            self.recent.extend(bool(s) for s in state["recent"])  # type: ignore[union-attr]
