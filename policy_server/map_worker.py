"""Maps digested in a process of their own, so no map ever delays a command or an e-stop.

The worker process (started with ``spawn``: no Zenoh thread crosses into it) receives map
payloads and goal points over a pipe, digests each map (:func:`policy_server.map_digest.digest`)
and computes each goal's geodesic field on the map it digested last; a reader thread in the
server hands the results to the server's inbox. The server loop keeps answering scans and
e-stops meanwhile, with the old map in force until the new one is ready; the worker runs at the
lowest CPU priority, so even on a saturated computer it takes no time from that loop. A worker that dies
(out of memory on a map within the bounds, say) is started again for the next map.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import queue
import threading
from multiprocessing.connection import Connection
from typing import Any, Callable

from policy_server.config import ServeConfig
from policy_server.map_digest import MapDigest, MapRefused, digest

log = logging.getLogger("policy_server")

WORKER_NICE = 19
"""The worker's niceness: the lowest priority, whatever the server's own."""


def _serve(conn: Connection, config: ServeConfig) -> None:
    """The worker process: digest maps and geodesic fields until the pipe closes, at the lowest CPU
    priority, so that on a busy robot computer the server's own loop always runs first."""
    os.nice(WORKER_NICE - os.nice(0))
    current: MapDigest | None = None
    while True:
        try:
            kind, *args = conn.recv()
        except (EOFError, OSError):
            return
        if kind == "map":
            try:
                current = digest(args[0], config)
                conn.send(("map_digest", current))
            except MapRefused as err:
                conn.send(("map_refused", str(err)))
            except MemoryError:
                conn.send(("map_refused", "out of memory digesting it"))
        elif kind == "geodesic" and current is not None:
            number, x, y = args
            conn.send(("goal_field", (number, current.geodesic_to(x, y))))


class MapWorker:
    """The server's handle on the worker process; ``deliver(kind, result)`` gets every result.

    Jobs go through a queue to a sender thread: the server's loop never waits on the pipe (a map
    of megabytes fills it, and a worker being started reads nothing for a second)."""

    def __init__(self, config: ServeConfig, deliver: Callable[[str, Any], None]) -> None:
        self.config = config
        self.deliver = deliver
        self._ctx = mp.get_context("spawn")
        self._proc: Any = None
        self._conn: Connection | None = None
        self._jobs: queue.Queue[tuple[Any, ...] | None] = queue.Queue()
        self._sender = threading.Thread(target=self._send_jobs, daemon=True, name="map-jobs")
        self._sender.start()
        self._jobs.put(("start",))  # the worker starts now, before the first map comes

    def _ensure(self) -> Connection:
        if self._proc is None or not self._proc.is_alive():
            ours, theirs = self._ctx.Pipe()
            self._proc = self._ctx.Process(target=_serve, args=(theirs, self.config), daemon=True,
                                           name="hddpg-map-worker")
            self._proc.start()
            theirs.close()
            self._conn = ours
            threading.Thread(target=self._read, args=(ours,), daemon=True, name="map-results").start()
        assert self._conn is not None
        return self._conn

    def _send_jobs(self) -> None:
        while (job := self._jobs.get()) is not None:
            try:
                conn = self._ensure()
                if job[0] != "start":
                    conn.send(job)
            except (OSError, ValueError) as err:
                log.warning("map worker: %s (the job is dropped; the next one starts a new worker)", err)

    def _read(self, conn: Connection) -> None:
        while True:
            try:
                kind, result = conn.recv()
            except (EOFError, OSError):
                return
            self.deliver(kind, result)

    def submit_map(self, payload: bytes) -> None:
        """Digest ``payload`` (an OccupancyGrid), beside the server's loop."""
        self._jobs.put(("map", payload))

    def submit_goal(self, number: int, m: MapDigest, x: float, y: float) -> None:
        """The geodesic field to goal ``number`` on the map last digested (``m`` is that map)."""
        self._jobs.put(("geodesic", number, x, y))

    def close(self) -> None:
        self._jobs.put(None)
        self._sender.join(timeout=5)
        if self._conn is not None:
            self._conn.close()
        if self._proc is not None:
            self._proc.join(timeout=2)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join(timeout=2)
        self._proc = self._conn = None
