"""The bounded hand-off from Zenoh's callbacks to the server's loop.

Each kind of input has a depth: a scan is only worth acting on while it is the newest one
(depth 1: an older scan not yet taken is superseded), odometry, goals and e-stops keep their
last few in arrival order. When a newer message pushes an older one out, the older one is
counted as ``<kind>_superseded``. A flood therefore costs memory for ``sum(depths)`` messages and
the loop acts on the newest scan, so commands never lag the robot by more than the time one
batch takes to handle.

``put`` never blocks for longer than a lock hand-off: safe inside a Zenoh callback.
"""

from __future__ import annotations

import itertools
import threading
from collections import Counter, deque
from typing import Any

Item = tuple[str, Any, float]  # kind, payload (None: a Zenoh delete; a map worker's result), arrival

DEPTHS = {"scan": 1, "odom": 32, "goal": 8, "estop": 32, "cancel": 8, "map": 1, "tf": 16, "tf_static": 4,
          "map_digest": 1, "map_refused": 4, "goal_field": 2}


class Inbox:
    """Bounded per-kind queues with one arrival order across kinds."""

    def __init__(self, depths: dict[str, int] | None = None) -> None:
        self._queues: dict[str, deque[tuple[int, Item]]] = {
            kind: deque(maxlen=depth) for kind, depth in (depths or DEPTHS).items()}
        self._seq = itertools.count()
        self._ready = threading.Condition()
        self.superseded: Counter[str] = Counter()

    def put(self, kind: str, payload: Any, arrival: float) -> None:
        """Hand one message over (from any thread)."""
        with self._ready:
            q = self._queues[kind]
            if len(q) == q.maxlen:
                self.superseded[f"{kind}_superseded"] += 1
            q.append((next(self._seq), (kind, payload, arrival)))
            self._ready.notify()

    def take(self, timeout: float) -> list[Item]:
        """Everything waiting, in arrival order; waits up to ``timeout`` s when nothing is."""
        with self._ready:
            if not any(self._queues.values()):
                self._ready.wait(timeout)
            waiting = [entry for q in self._queues.values() for entry in q]
            for q in self._queues.values():
                q.clear()
        return [item for _, item in sorted(waiting, key=lambda entry: entry[0])]
