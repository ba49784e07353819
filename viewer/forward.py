"""Forward the Zenoh keys of a sim or a robot to Foxglove's WebSocket protocol.

Every key under the viewed prefix becomes a Foxglove channel named as its ROS topic
(``sim/scan`` -> ``/sim/scan``) when its first sample arrives: ROS-typed keys with their
``ros2msg`` schema and ``cdr`` messages (the bytes on the wire, untouched), our JSON keys
(``sim/events``, ``policy/status``) as JSON; keys of unknown type are skipped with one warning.
Latched keys (``tf_static``, ``map``, the goal, the subgoal and markers) are received even if
published before the viewer started, and their last message is sent again whenever a client
subscribes, so a Foxglove window opened late still shows the maze.

Zenoh callbacks only enqueue; one loop (:meth:`Forwarder.run`) creates channels and logs.
"""

from __future__ import annotations

import logging
import queue
import threading
from dataclasses import dataclass
from typing import Any

import foxglove
import zenoh

from hddpg import keys
from hddpg.messages import TYPESTORE
from hddpg.zenoh_link import declare_latched_subscriber
from policy_server.recording import JSON, topic_of, type_of

log = logging.getLogger("viewer")

LATCHED_SUFFIXES = ("tf_static", "map", keys.SIM_GOAL, keys.POLICY_SUBGOAL, keys.POLICY_MARKERS)
"""Keys whose last message a newly subscribed client receives again."""
DEFAULT_PORT = 8765


def is_latched(key: str) -> bool:
    """Whether ``key`` is one of the latched keys (under any namespace)."""
    return any(key == s or key.endswith("/" + s) for s in LATCHED_SUFFIXES)


@dataclass
class Forwarded:
    """One Foxglove channel fed from one Zenoh key."""

    key: str
    typename: str
    channel: foxglove.Channel
    messages: int = 0
    last: bytes | None = None


class _Resend:
    """Tells the forwarding loop that a client subscribed to a channel."""

    def __init__(self, inbox: queue.SimpleQueue) -> None:
        self._inbox = inbox

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self._inbox.put(("subscribe", channel.topic, None))


class Forwarder:
    """Zenoh keys matching ``prefix/**`` in, Foxglove channels out, on a WebSocket server."""

    def __init__(self, session: zenoh.Session, prefix: str, *, host: str = "127.0.0.1",
                 port: int = DEFAULT_PORT) -> None:
        self.prefix = prefix.strip("/")
        self.host = host
        self.pattern = keys.join(self.prefix, "**") if self.prefix else "**"
        self.context = foxglove.Context()
        self._inbox: queue.SimpleQueue[tuple[str, str, bytes | None]] = queue.SimpleQueue()
        self.channels: dict[str, Forwarded] = {}
        self.skipped: set[str] = set()
        self._schemas: dict[str, foxglove.Schema] = {}
        self.server = foxglove.start_server(name="hddpg view", host=host, port=port, context=self.context,
                                            server_listener=_Resend(self._inbox))
        put = self._inbox.put
        self._sub = declare_latched_subscriber(session, self.pattern,
                                               lambda s: put(("sample", str(s.key_expr), s.payload.to_bytes())))

    @property
    def url(self) -> str:
        """Where Foxglove connects: ``ws://host:port`` (localhost for a loopback or wildcard bind)."""
        host = "localhost" if self.host in ("127.0.0.1", "0.0.0.0", "::1", "::") else self.host
        return f"ws://{host}:{self.server.port}"

    def run(self, stop: threading.Event) -> None:
        """Forward until ``stop`` is set."""
        while not stop.is_set():
            try:
                kind, key, payload = self._inbox.get(timeout=0.1)
            except queue.Empty:
                continue
            if kind == "sample":
                self.forward(key, payload)  # type: ignore[arg-type]
            else:
                self._resend(key)

    def forward(self, key: str, payload: bytes) -> None:
        """Log one sample on its key's channel (created on first use)."""
        fwd = self.channels.get(key)
        if fwd is None:
            fwd = self._open(key)
            if fwd is None:
                return
        fwd.channel.log(payload)
        fwd.messages += 1
        if is_latched(key):
            fwd.last = payload

    def _open(self, key: str) -> Forwarded | None:
        typename = type_of(key, {})
        if typename is None:
            if key not in self.skipped:
                self.skipped.add(key)
                log.warning("%s: unknown message type, not forwarded", key)
            return None
        topic = topic_of(key)
        if typename == JSON:
            channel = foxglove.Channel(topic, message_encoding="json", context=self.context)
        else:
            channel = foxglove.Channel(topic, schema=self._schema(typename), message_encoding="cdr",
                                       context=self.context)
        fwd = self.channels[key] = Forwarded(key, typename, channel)
        log.info("forwarding %s as %s (%s)", key, topic, typename)
        return fwd

    def _schema(self, typename: str) -> foxglove.Schema:
        if typename not in self._schemas:
            msgdef, _ = TYPESTORE.generate_msgdef(typename, ros_version=2)
            self._schemas[typename] = foxglove.Schema(name=typename, encoding="ros2msg", data=msgdef.encode())
        return self._schemas[typename]

    def _resend(self, topic: str) -> None:
        for fwd in self.channels.values():
            if fwd.last is not None and topic_of(fwd.key) == topic:
                fwd.channel.log(fwd.last)

    def stats(self) -> dict[str, Any]:
        """Messages forwarded per topic, and the keys skipped."""
        return {"topics": {topic_of(f.key): f.messages for f in self.channels.values()},
                "skipped_keys": sorted(self.skipped)}

    def close(self) -> None:
        """Undeclare the subscriber and stop the WebSocket server (the session stays open)."""
        self._sub.undeclare()
        for fwd in self.channels.values():
            fwd.channel.close()
        self.server.stop()
