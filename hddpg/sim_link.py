"""The client side of the sim bridge's protocol: reset, command, and collect one step's messages.

A :class:`SimLink` talks to one environment of ``hddpg sim`` through the same keys a robot uses
(``scan``, ``odom``, ``cmd_vel``) plus the bridge's ``sim/reset`` queryable and ``sim/events``.
In lockstep mode every command yields exactly one scan and one odometry message with the same
stamp; the bridge publishes events first and the scan last, so a step is complete when its scan
arrives. A link subscribes to those three keys only (not ``tf`` nor ``clock``, which the bridge
then need not send); Zenoh callbacks only enqueue raw payloads; decoding happens in
:meth:`SimLink.receive`.
"""

from __future__ import annotations

import json
import queue
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import zenoh

from hddpg import keys
from hddpg.errors import HddpgError
from hddpg.messages import Odom, Scan, decode_odom, decode_scan, encode_twist
from hddpg.zenoh_link import direct


STEP_TOPICS = ("scan", "odom", keys.SIM_EVENTS)
"""The keys of one environment a link subscribes to: a step's messages."""


class LinkError(HddpgError):
    """The bridge refused a request or did not answer in time; the message names the namespace."""


class LinkTimeout(LinkError):
    """No step completed (or no reply came) within the timeout."""


class _RoutesNotReady(Exception):
    """A reset's messages did not all arrive: some subscription is not routed yet."""


@dataclass
class StepMessages:
    """The messages of one completed step: the scan, the odometry of the same stamp, events."""

    scan: Scan
    odom: Odom
    events: list[dict[str, Any]] = field(default_factory=list)

    @property
    def event(self) -> dict[str, Any] | None:
        """The episode-ending event of this step (collision, goal, timeout), if any."""
        for e in self.events:
            if e.get("event") in ("collision", "goal", "timeout"):
                return e
        return None


class SimLink:
    """One lockstep environment of a sim bridge, seen over Zenoh."""

    def __init__(self, session: zenoh.Session, namespace: str, *, timeout: float = 5.0) -> None:
        self.session = session
        self.namespace = namespace
        self.timeout = timeout
        self._inbox: queue.SimpleQueue[tuple[str, bytes]] = queue.SimpleQueue()
        # Only the keys a step needs: what nobody subscribes to (tf, clock) the bridge need not send.
        # The callbacks run on Zenoh's receiving thread, which calls them in the order the bridge
        # published (:func:`hddpg.zenoh_link.direct`), so a step's events still come before its scan.
        self._subscribers = [session.declare_subscriber(keys.join(namespace, topic), direct(self._enqueue(topic)))
                             for topic in STEP_TOPICS]
        self._cmd = session.declare_publisher(keys.join(namespace, "cmd_vel"), express=False,
                                              allowed_destination=zenoh.Locality.REMOTE,
                                              congestion_control=zenoh.CongestionControl.BLOCK)
        self._last_stamp = -1
        self.episode_info: dict[str, Any] = {}

    def _enqueue(self, topic: str) -> Callable[[zenoh.Sample], None]:
        put = self._inbox.put

        def on_sample(sample: zenoh.Sample) -> None:
            put((topic, sample.payload.to_bytes()))
        return on_sample

    def query(self, name: str, payload: dict[str, Any] | None = None) -> dict[str, Any]:
        """Ask one of the bridge's queryables (``sim/reset``, ``sim/maze``, ``sim/stats``), telling
        it this link's timeout, after which the bridge no longer applies a reset."""
        key = keys.join(self.namespace, name)
        body = json.dumps(payload).encode() if payload is not None else None
        selector = f"{key}?{keys.QUERY_TIMEOUT}={self.timeout:g}"
        for reply in self.session.get(selector, payload=body, timeout=self.timeout):
            if reply.ok is not None:
                return json.loads(reply.ok.payload.to_bytes())
            try:
                detail = json.loads(reply.err.payload.to_bytes()).get("error", "")
            except (ValueError, AttributeError):
                detail = reply.err.payload.to_bytes().decode(errors="replace")
            raise LinkError(f"{key}: {detail}")
        raise LinkTimeout(f"{key}: no reply within {self.timeout} s (is 'hddpg sim' running "
                          f"with namespace '{self.namespace}'?)")

    def reset(self, request: dict[str, Any] | None = None, *, attempts: int = 5) -> StepMessages:
        """Reset the episode and return its first observation.

        A reset counts only once its ``reset`` event, odometry and scan have all arrived: that
        proves the bridge routes every key of this link to us (Zenoh propagates a new
        subscriber's declaration asynchronously). Otherwise the reset is asked again.
        """
        for attempt in range(attempts):
            info = self.query(keys.SIM_RESET, request or {})
            self.episode_info = info
            try:
                return self._collect(min_stamp=int(info["stamp_ns"]), exact=True,
                                     reset_episode=int(info["episode"]))
            except _RoutesNotReady:
                time.sleep(0.02 * (attempt + 1))
        raise LinkTimeout(f"{self.namespace}: reset answered but its messages did not all arrive "
                          f"after {attempts} attempts")

    def send(self, v: float, w: float) -> None:
        """Publish one velocity command."""
        self._cmd.put(encode_twist(v, w))

    def receive(self) -> StepMessages:
        """Wait for the next completed step (a scan newer than the last one)."""
        return self._collect(min_stamp=self._last_stamp + 1, exact=False)

    def step(self, v: float, w: float) -> StepMessages:
        """Send a command and wait for the step it causes."""
        self.send(v, w)
        return self.receive()

    def _collect(self, *, min_stamp: int, exact: bool, reset_episode: int | None = None) -> StepMessages:
        odoms: dict[int, Odom] = {}
        events: list[dict[str, Any]] = []
        timeout = self.timeout if reset_episode is None else min(self.timeout, 1.0)
        deadline = time.monotonic() + timeout
        while True:
            wait = timeout if reset_episode is None else max(0.0, deadline - time.monotonic())
            try:
                topic, payload = self._inbox.get(timeout=wait)
            except queue.Empty:
                if reset_episode is not None:
                    raise _RoutesNotReady() from None
                raise LinkTimeout(f"{self.namespace}: no scan within {self.timeout} s "
                                  "(the bridge stopped or is not in lockstep mode)") from None
            if topic == "odom":
                odom = decode_odom(payload)
                odoms[odom.stamp_ns] = odom
            elif topic == keys.SIM_EVENTS:
                events.append(json.loads(payload))
            else:
                scan = decode_scan(payload)
                if scan.stamp_ns < min_stamp or (exact and scan.stamp_ns != min_stamp):
                    continue
                if reset_episode is not None and not any(
                        e.get("event") == "reset" and e.get("episode") == reset_episode for e in events):
                    # The scan of a step just before the reset, of the same stamp (another process
                    # drives the robot); the reset's own scan follows its event.
                    continue
                odom = odoms.get(scan.stamp_ns) or self._odom_of(scan.stamp_ns)
                self._last_stamp = scan.stamp_ns
                mine = [e for e in events if e.get("stamp_ns") == scan.stamp_ns]
                return StepMessages(scan, odom, mine)

    def _odom_of(self, stamp: int) -> Odom:
        while True:
            try:
                topic, payload = self._inbox.get(timeout=self.timeout)
            except queue.Empty:
                raise LinkTimeout(f"{self.namespace}: scan at {stamp} ns came without its odometry") from None
            if topic == "odom":
                odom = decode_odom(payload)
                if odom.stamp_ns == stamp:
                    return odom

    def drain(self) -> None:
        """Drop every message received so far (after a fault, before a reset)."""
        while True:
            try:
                self._inbox.get_nowait()
            except queue.Empty:
                return

    def close(self) -> None:
        """Undeclare this link's subscribers and publisher."""
        for sub in self._subscribers:
            sub.undeclare()
        self._cmd.undeclare()
        self._subscribers.clear()
