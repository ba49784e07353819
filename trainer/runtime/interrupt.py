"""SIGINT (Ctrl-C) and SIGTERM during training: a request to stop between two steps, so that the
checkpoint written then is consistent; a second signal interrupts at once."""

from __future__ import annotations

import logging
import signal
import threading
from types import FrameType
from typing import Any

log = logging.getLogger("trainer")


class StopRequest:
    """While entered (in the main thread), SIGINT and SIGTERM set :attr:`signal` instead of
    interrupting; the previous handlers come back on exit."""

    def __init__(self) -> None:
        self.signal: str | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> "StopRequest":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signal is not None:
            raise KeyboardInterrupt
        self.signal = signal.Signals(signum).name
        log.warning("%s: finishing this step, then writing a checkpoint (%s again stops at once, without one)",
                    self.signal, self.signal)
