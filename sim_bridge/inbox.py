"""What Zenoh's callbacks hand the bridge's loop, bounded whatever the clients send.

- **Commands**: per environment, the newest accepted command only. One that has not been
  stepped (lockstep) or taken up (realtime) when a newer one of the same environment arrives is
  *superseded*: counted, never run. A client that waits for the scan of its command before it
  sends the next, as :class:`hddpg.sim_link.SimLink` does, never has one superseded; a flood
  costs one command per environment, and steps as fast as the sim runs, not one per message.
  Every payload is checked (:class:`sim_bridge.commands.CommandFilter`), so what is rejected is
  counted whether or not it would have been superseded. ``cmd_vel`` arrives in Zenoh's own
  bounded FIFO (:class:`CommandChannel`), filled without Python on Zenoh's thread and drained by
  the bridge's loop, at most ``DRAIN`` messages a round: a flood holds neither the GIL nor memory
  (a full FIFO holds Zenoh back, and a blocking publisher with it).
- **Queries** (reset, maze, stats): in arrival order, at most ``QUERY_CAPACITY`` waiting; one more
  is refused at once with an error reply. The loop answers every waiting query before it runs
  the next step of each environment, so a query waits at most one step per environment and the
  queries ahead of it.
- **Resets a client gave up on**: a reset that waited in the inbox for more than half its
  client's timeout (the ``timeout`` selector parameter, :data:`hddpg.keys.QUERY_TIMEOUT`, in seconds, that SimLink sends; zenoh's
  default of 10 s otherwise) is refused, not applied: its client has given up or is about to,
  and a late reset would start an episode nobody waits for. A reset also supersedes the
  commands of its environment that arrived before it: they were meant for the old episode.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable

import zenoh

from hddpg import keys
from hddpg.messages import Velocity

COMMAND_FIFO = 256
"""``cmd_vel`` samples Zenoh holds for one environment until the loop drains them."""
DRAIN = COMMAND_FIFO
"""``cmd_vel`` samples one round of the loop takes from an environment's FIFO at most."""
QUERY_CAPACITY = 256
"""Queries that may wait; a flood of queries beyond it is refused, not queued."""
DEFAULT_CLIENT_TIMEOUT_S = 10.0
"""A query's timeout when its client does not say (zenoh's default)."""


@dataclass(frozen=True)
class PendingQuery:
    """A query of environment ``index`` as it arrived: ``kind`` is reset, maze or stats."""

    index: int
    kind: str
    query: Any
    order: int
    arrived: float
    """``time.monotonic()`` when the callback received it."""

    def client_timeout(self) -> float:
        """The timeout its client stated, or zenoh's default (a value that is not a positive number
        counts as unstated)."""
        stated = self.query.parameters.get(keys.QUERY_TIMEOUT)
        try:
            value = float(stated) if stated is not None else math.nan
        except ValueError:
            value = math.nan
        return value if math.isfinite(value) and value > 0 else DEFAULT_CLIENT_TIMEOUT_S

    def waited(self) -> float:
        """Seconds since it arrived."""
        return time.monotonic() - self.arrived


@dataclass
class _Environment:
    command: Velocity | None = None
    order: int = 0
    accepted: int = 0
    superseded: int = 0
    late_resets: int = 0


@dataclass
class BridgeInbox:
    """Commands and queries for ``environments`` environments, from Zenoh's threads to the loop."""

    environments: int
    query_capacity: int = QUERY_CAPACITY
    queries_refused: int = 0
    _envs: list[_Environment] = field(init=False)
    _queries: deque[PendingQuery] = field(init=False, default_factory=deque)
    _order: int = field(init=False, default=0)
    _ready: threading.Condition = field(init=False, default_factory=threading.Condition)

    def __post_init__(self) -> None:
        self._envs = [_Environment() for _ in range(self.environments)]

    def put_command(self, index: int, payload: bytes, accept: Callable[[bytes], Velocity | None]) -> None:
        """A ``cmd_vel`` payload of environment ``index``: checked by ``accept`` (None: rejected),
        it replaces the one still waiting, which is counted as superseded."""
        with self._ready:
            cmd = accept(payload)
            if cmd is None:
                return
            env = self._envs[index]
            env.accepted += 1
            if env.command is not None:
                env.superseded += 1
            self._order += 1
            env.command, env.order = cmd, self._order
            self._ready.notify()

    def put_query(self, index: int, kind: str, query: Any) -> bool:
        """Queue a query; False when ``query_capacity`` queries already wait (the caller refuses it)."""
        with self._ready:
            if len(self._queries) >= self.query_capacity:
                self.queries_refused += 1
                return False
            self._order += 1
            self._queries.append(PendingQuery(index, kind, query, self._order, time.monotonic()))
            self._ready.notify()
            return True

    def wait(self, timeout: float) -> bool:
        """Wait up to ``timeout`` seconds for a query or a command; whether one is there."""
        with self._ready:
            return self._ready.wait_for(lambda: self._queries or any(e.command is not None for e in self._envs), timeout)

    def take_queries(self) -> list[PendingQuery]:
        """Every waiting query, oldest first."""
        with self._ready:
            queries = list(self._queries)
            self._queries.clear()
            return queries

    def take_command(self, index: int) -> Velocity | None:
        """The command waiting for environment ``index``, if any."""
        with self._ready:
            env = self._envs[index]
            cmd, env.command = env.command, None
            return cmd

    def supersede_before(self, reset: PendingQuery) -> None:
        """An applied reset supersedes its environment's waiting command if that came before it."""
        with self._ready:
            env = self._envs[reset.index]
            if env.command is not None and env.order < reset.order:
                env.command = None
                env.superseded += 1

    def given_up(self, reset: PendingQuery) -> str | None:
        """Why ``reset`` must not be applied (it waited more than half its client's timeout), or None."""
        waited, timeout = reset.waited(), reset.client_timeout()
        if waited <= timeout / 2:
            return None
        with self._ready:
            self._envs[reset.index].late_resets += 1
        return (f"this reset waited {waited:.2f} s in the bridge, more than half its client's timeout "
                f"({timeout:g} s): not applied, as its client has given up or is about to; ask again")

    def counts(self, index: int) -> dict[str, int]:
        """Environment ``index``'s counters: commands accepted and superseded, late resets refused,
        and the queries refused for a full inbox (all environments')."""
        with self._ready:
            env = self._envs[index]
            return {"commands": env.accepted, "superseded": env.superseded, "late_resets": env.late_resets,
                    "queries_refused": self.queries_refused}


class CommandChannel:
    """One environment's ``cmd_vel`` subscription: a Zenoh FIFO that the loop drains into the
    inbox (:meth:`drain`). A waiter thread blocks on the FIFO while it is empty and hands the
    first command that comes to the inbox, which wakes an idle loop. If that command came alone
    (a lockstep client's), it blocks on the FIFO again at once; if more wait behind it (a burst,
    a flood), it hands one more and then waits until the loop has emptied the FIFO, so under a
    flood no Python runs beside the loop, and a lockstep command costs no second wake-up."""

    def __init__(self, session: zenoh.Session, key: str, index: int, inbox: BridgeInbox,
                 accept: Callable[[bytes], Velocity | None]) -> None:
        self._subscriber = session.declare_subscriber(key, zenoh.handlers.FifoChannel(COMMAND_FIFO))
        self._fifo = self._subscriber.handler  # read apart from the subscriber, so it can be undeclared meanwhile
        self._index, self._inbox, self._accept = index, inbox, accept
        self._emptied = threading.Event()
        self._closed = False
        self._waiter = threading.Thread(target=self._wait_for_commands, name=f"cmd_vel {key}", daemon=True)
        self._waiter.start()

    def _wait_for_commands(self) -> None:
        while not self._closed:
            try:
                sample = self._fifo.recv()
            except zenoh.ZError:  # undeclared
                return
            self._emptied.clear()
            self._inbox.put_command(self._index, sample.payload.to_bytes(), self._accept)
            burst = self._fifo.try_recv()
            if burst is None:  # a lockstep client's one command: wait for the next at once
                continue
            self._inbox.put_command(self._index, burst.payload.to_bytes(), self._accept)
            self._emptied.wait()

    def drain(self) -> bool:
        """Hand at most ``DRAIN`` waiting samples to the inbox; whether more are waiting."""
        for _ in range(DRAIN):
            sample = self._fifo.try_recv()
            if sample is None:
                self._emptied.set()
                return False
            self._inbox.put_command(self._index, sample.payload.to_bytes(), self._accept)
        return True

    def close(self) -> None:
        """Undeclare the subscription and let the waiter thread end."""
        self._closed = True
        self._subscriber.undeclare()
        self._emptied.set()
        self._waiter.join(timeout=1.0)
