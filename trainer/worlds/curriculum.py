"""A curriculum over the world (``anywhere.grow``): with ``anywhere.enabled`` and a first bound
(``anywhere.max_cells`` cell moves on a maze, or ``anywhere.max_distance`` metres of
geodesic on any world), goals are drawn within the bound of the start, and the bound grows by one
step (a cell move, or ``anywhere.grow_distance`` metres) whenever the success rate of the last
``anywhere.window`` training episodes reaches ``anywhere.grow``, until it spans the world.
Short hops first teach the low level to drive and avoid walls everywhere; longer ones then need
the high level's subgoals (HIRO's AntMaze protocol with a goal-distance curriculum)."""

from __future__ import annotations

from collections import deque
from typing import Protocol

import numpy as np

from hddpg.errors import ConfigError


class BoundedDraw(Protocol):
    """A draw whose goals lie within a bound (:class:`MazeDraw`, :class:`WorldDraw`)."""

    unit: str
    bound: float
    step: float

    def span(self) -> float: ...


class Curriculum:
    """Grows the bound of a shared draw from the training episodes' outcomes."""

    def __init__(self, draw: BoundedDraw, *, threshold: float, window: int) -> None:
        self.draw = draw
        self.threshold = threshold
        self.recent: deque[bool] = deque(maxlen=window)
        self.span = draw.span()
        """The longest pair the world holds: a bound this large is no bound."""

    @property
    def bound(self) -> float:
        """The bound in force, in the draw's unit (0: anywhere)."""
        return self.draw.bound

    def book(self, success: bool) -> bool:
        """Count one finished episode; True when the bound grew with it."""
        if self.bound == 0:
            return False
        self.recent.append(success)
        if len(self.recent) < self.recent.maxlen or np.mean(self.recent) < self.threshold:
            return False
        grown = self.bound + self.draw.step
        self.draw.bound = 0 if grown >= self.span else grown
        self.recent.clear()
        return True

    def state(self) -> dict[str, object]:
        """What a checkpoint keeps to resume the curriculum where it was: the bound under its unit's
        name (``cells``, as checkpoints have always kept it, or ``metres``)."""
        return {self.draw.unit: self.bound, "recent": list(self.recent)}

    def load(self, state: dict[str, object] | None) -> None:
        """Continue from :meth:`state` (None: from the configured first bound)."""
        if not state:
            return
        if self.draw.unit not in state:
            kept = next((k for k in state if k != "recent"), "?")
            raise ConfigError(f"the checkpoint's curriculum counts {kept}, this run's draw {self.draw.unit}: "
                              "resume with the bound keys it was trained with")
        self.draw.bound = state[self.draw.unit]  # type: ignore[assignment]
        self.recent.clear()
        self.recent.extend(bool(s) for s in state["recent"])  # type: ignore[union-attr]
