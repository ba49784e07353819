"""Discovery of sim bridges through their liveliness tokens (``<ns>/sim/alive``).

A :class:`BridgeDirectory` keeps the set of environments whose bridges are alive right now, as
Zenoh reports tokens appearing and vanishing (a bridge that dies loses its token when its
session goes). The trainer assigns each live environment to one of its slots, drops an
environment that disappears and takes it back when it returns. The episode that was running
there is abandoned: the steps it already took stay in the replay buffer, but it counts as
aborted, not as one of the run's episodes, and is not logged (HDDPG's unfinished segment gives
no high-level transition).
"""

from __future__ import annotations

import queue
import threading

import zenoh

from hddpg import keys


def namespace_of(token_key: str) -> str:
    """``sim/3/sim/alive`` -> ``sim/3``."""
    suffix = "/" + keys.SIM_ALIVE
    return token_key[: -len(suffix)] if token_key.endswith(suffix) else token_key


class BridgeDirectory:
    """The live environments under a namespace prefix, kept current by liveliness."""

    def __init__(self, session: zenoh.Session, prefix: str = "") -> None:
        self.pattern = keys.join(prefix, f"**/{keys.SIM_ALIVE}") if prefix else f"**/{keys.SIM_ALIVE}"
        self._events: queue.SimpleQueue[tuple[str, bool]] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self.alive: set[str] = set()
        put = self._events.put
        self._sub = session.liveliness().declare_subscriber(
            self.pattern, lambda s: put((namespace_of(str(s.key_expr)), s.kind == zenoh.SampleKind.PUT)),
            history=True)

    def changes(self) -> tuple[set[str], set[str]]:
        """Namespaces that appeared and vanished since the last call."""
        came, went = set(), set()
        while True:
            try:
                ns, up = self._events.get_nowait()
            except queue.Empty:
                break
            if up and ns not in self.alive:
                self.alive.add(ns)
                came.add(ns)
                went.discard(ns)
            elif not up and ns in self.alive:
                self.alive.discard(ns)
                went.add(ns)
                came.discard(ns)
        return came, went

    def close(self) -> None:
        self._sub.undeclare()
