"""The policy server on Zenoh: subscribe to a TurtleBot's scan, odometry and goals, publish
``cmd_vel``, status JSON, a liveliness token, and its subgoal and markers for viewers
(:mod:`policy_server.visuals`).

Zenoh callbacks only put ``(kind, payload, arrival time)`` in a bounded :class:`Inbox` (the
newest scan only; a flood is superseded, not queued); one loop decodes, decides, publishes, runs
the watchdog and the status timer. Latency is measured from a scan's arrival in its callback to
the publication of the command it causes.

Maps are digested in a worker process (:mod:`policy_server.map_worker`): the loop never waits
for one. The robot's ``tf`` and ``tf_static`` give map -> odom (:mod:`policy_server.frames`);
while the server's own localiser is in force it publishes its map -> odom on ``tf``. Goal
outcomes go out as ``action_msgs/msg/GoalStatusArray`` on ``policy/goal_status`` and the status
as ``diagnostic_msgs/msg/DiagnosticArray`` on ``policy/diagnostics`` beside the JSON
(:mod:`policy_server.telemetry`).

On the console it logs every state change (running, stale, goal reached, e-stop, odometry
re-acquired) and warns when no scan has come for ``quiet_warning`` seconds, naming the key (unless
it holds: it waits for a goal, a map or a goal's field and answers no scan on purpose, see
:mod:`policy_server.controller`). With each such warning it sends one zero command: harmless on a
robot, and what wakes a lockstep sim, which steps only when a command comes.

Cancel: any sample on ``policy/cancel`` (``ros2 topic pub --once /policy/cancel std_msgs/msg/Empty``)
ends the goal; the robot stops and waits for the next one.

E-stop: a ``std_msgs/msg/Bool`` (``data: true`` latches, ``data: false`` clears; what
``ros2 topic pub /policy/estop std_msgs/msg/Bool`` sends through zenoh-bridge-ros2dds), or the
words ``true``/``1``/``stop``/``{"estop": true}``; only an explicit clear (a Bool false, ``false``,
``0``, ``clear``, ``off``, ``{"estop": false}``) clears it. Anything else on the key
(empty, whitespace, ``""``, garbage, a Zenoh delete) latches it too and is counted: an e-stop
fails safe.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from typing import Any

import zenoh

from hddpg.errors import DecodeError
from hddpg.messages import (CDR_BE, CDR_LE, FrameTransform, decode_bool, encode_diagnostics, encode_goal_status,
                            encode_tf, encode_twist, encode_twist_stamped)
from hddpg.zenoh_link import declare_latched_publisher, declare_latched_subscriber
from policy_server.controller import Command, NavigationController
from policy_server.feeds import Feed, RmwAttachment
from policy_server.inbox import Inbox
from policy_server.map_worker import MapWorker
from policy_server.telemetry import diagnostics
from policy_server.visuals import PolicyVisuals

log = logging.getLogger("policy_server")

_ENGAGE = {"1", "true", "on", "stop"}
_CLEAR = {"0", "false", "off", "clear"}


def parse_estop(payload: bytes) -> bool | None:
    """True (latch) or False (clear) for an explicit e-stop payload: a ``std_msgs/msg/Bool`` in
    CDR, one of the words 1/true/on/stop or 0/false/off/clear (case-insensitive, optionally
    JSON-quoted), or JSON ``{"estop": true|false}``; None for anything else (which the server
    treats as a latch)."""
    if payload[:4] in (CDR_LE, CDR_BE):
        try:
            return decode_bool(payload)
        except DecodeError:
            return None
    text = payload.decode(errors="replace").strip().lower()
    if len(text) > 2 and text[0] == text[-1] == '"':
        text = text[1:-1]
    if text in _ENGAGE:
        return True
    if text in _CLEAR:
        return False
    try:
        value = json.loads(payload)
    except (ValueError, RecursionError):
        return None
    if isinstance(value, dict) and set(value) == {"estop"} and isinstance(value["estop"], bool):
        return value["estop"]
    return None


class PolicyServer:
    """One controller served on one feed."""

    def __init__(self, session: zenoh.Session, controller: NavigationController, feed: Feed,
                 *, name: str = "policy") -> None:
        self.session = session
        self.controller = controller
        self.feed = feed
        self.name = name
        self._inbox = Inbox()
        self._attachment = RmwAttachment() if feed.attach else None
        put = self._inbox.put
        now = time.perf_counter
        inputs = {"scan": feed.scan, "odom": feed.odom, "goal": feed.goal}
        if feed.kind == "bridge":
            # One subscription for the robot's topics: Zenoh keeps the order of samples within a
            # subscription, so scan and odometry are seen in the order the robot sent them.
            by_key = {key: kind for kind, key in inputs.items()}
            parent = feed.scan.rpartition("/")[0]

            def on_sample(sample: zenoh.Sample) -> None:
                kind = by_key.get(str(sample.key_expr))
                if kind is not None:
                    put(kind, sample.payload.to_bytes(), now())

            self._subs = [session.declare_subscriber(f"{parent}/*" if parent else "*", on_sample)]
        else:
            self._subs = [session.declare_subscriber(key, lambda s, k=kind: put(k, s.payload.to_bytes(), now()))
                          for kind, key in inputs.items()]

        def on_estop(sample: zenoh.Sample) -> None:
            deleted = sample.kind == zenoh.SampleKind.DELETE
            put("estop", None if deleted else sample.payload.to_bytes(), now())

        self._subs.append(session.declare_subscriber(feed.estop, on_estop))
        self._subs.append(session.declare_subscriber(
            feed.cancel, lambda s: None if s.kind == zenoh.SampleKind.DELETE else put("cancel", None, now())))
        namespace = feed.status.removesuffix("policy/status").rstrip("/")
        self.map_key = feed.map
        self._subs.append(declare_latched_subscriber(session, self.map_key,
                                                     lambda s: put("map", s.payload.to_bytes(), now())))
        self._subs.append(session.declare_subscriber(feed.tf, lambda s: put("tf", s.payload.to_bytes(), now())))
        self._subs.append(declare_latched_subscriber(session, feed.tf_static,
                                                     lambda s: put("tf_static", s.payload.to_bytes(), now())))
        self._worker = MapWorker(controller.config, lambda kind, result: put(kind, result, now()))
        controller.request_goal_field = self._worker.submit_goal
        self._tf = session.declare_publisher(feed.tf, allowed_destination=zenoh.Locality.REMOTE)
        self._diagnostics = session.declare_publisher(feed.diagnostics)
        self._goal_status = declare_latched_publisher(session, feed.goal_status)
        self._cmd = session.declare_publisher(feed.cmd_vel, express=True,
                                              allowed_destination=zenoh.Locality.REMOTE)
        self._status = session.declare_publisher(feed.status)
        self._token = session.liveliness().declare_token(feed.alive)
        self._visuals = PolicyVisuals(session, namespace,
                                      frame_id="map", reach_radius=controller.task.reach_radius)
        self.commands = 0
        self._last_status = 0.0
        self._last_state: tuple[str, bool, int] = ("", False, 0)
        self._reported: tuple[str, int] = ("", 0)  # the state and re-acquisitions last logged

    def publish(self, cmd: Command, arrival: float | None = None, stamp_ns: int | None = None) -> None:
        """Publish a command (with the rmw attachment when the feed needs it). A TwistStamped
        answering a scan carries that scan's stamp ``stamp_ns`` (the robot's clock; it names the
        data the command was computed from); any other command the wall clock's time."""
        payload = (encode_twist_stamped(time.time_ns() if stamp_ns is None else stamp_ns, cmd.v, cmd.w)
                   if self.feed.stamped else encode_twist(cmd.v, cmd.w))
        if self._attachment is not None:
            self._cmd.put(payload, attachment=self._attachment.next())
        else:
            self._cmd.put(payload)
        self.commands += 1
        if arrival is not None:
            self.controller.latencies.append(time.perf_counter() - arrival)

    def status(self) -> dict[str, Any]:
        st = {"name": self.name, "feed": self.feed.kind, "commands": self.commands, **self.controller.status()}
        st["dropped"] = {**st["dropped"], **self._inbox.superseded}
        return st

    def publish_status(self) -> None:
        status = self.status()
        self._status.put(json.dumps(status).encode())
        self._diagnostics.put(encode_diagnostics(time.time_ns(), [diagnostics(status, self.name)]))
        self._last_status = time.perf_counter()
        self._last_state = self._state_key()
        self.publish_goals()
        self.report()

    def publish_goals(self) -> None:
        """The goals' outcomes, when one changed."""
        book = self.controller.goals
        if book.changed:
            book.changed = False
            self._goal_status.put(encode_goal_status(book.states()))
            for g in book.goals:
                if g.status != 2 and g is book.goals[-1]:
                    (log.info if g.status == 4 else log.warning)("goal %d (%.2f, %.2f): %s%s", g.number, g.x, g.y,
                                                                g.as_dict()["outcome"],
                                                                f": {g.reason}" if g.reason else "")

    def publish_map_odom(self) -> None:
        """The localiser's map -> odom on tf, as AMCL would, stamped with the scan it came from."""
        c = self.controller
        if c.localizing and c.localizer is not None:
            x, y, yaw = (float(v) for v in c.localizer.correction)
            self._tf.put(encode_tf(c.last_scan_stamp or 0, [FrameTransform("map", "odom", x, y, 0.0, yaw)]))

    def report(self) -> None:
        """Log a state change or a re-acquisition on the console, once each."""
        c = self.controller
        state, reacquired = c.state, c.reacquisitions
        before, seen = self._reported
        self._reported = (state, reacquired)
        if reacquired != seen and c.last_reacquisition:
            r = c.last_reacquisition
            log.warning("odometry jumped from %s to %s: re-acquired as a new origin after %.2f s",
                        r["from"], r["to"], r["after_s"])
        if state == before:
            return
        pose = "no pose yet" if c.odom is None else f"at ({c.odom.x:.2f}, {c.odom.y:.2f})"
        detail = {"running": f"driving to {c.goal} {pose}", "goal_reached": f"goal {c.goal} reached {pose}",
                  "stale": f"no fresh scan or odometry for {c.config.stale_after} s: stopped",
                  "estop": "emergency stop latched: stopped until an explicit clear",
                  "no_goal": "waiting for a goal on goal_pose (map or odom frame): standing still",
                  "recovering": c.recoveries.describe(),
                  "aborted": f"goal aborted: {c.reason}",
                  "map_mismatch": "the scans disagree with the map: stopped",
                  "reacquiring": "odometry jumped: stopped until it is consistent again",
                  "waiting": "waiting for the first scan and odometry", "stopped": "shut down",
                  "no_map": f"{c.map_users()} on: stopped until a map comes on '{self.map_key}'",
                  "planning": "stopped until the map worker's geodesic field of the goal comes"}.get(state, "")
        (log.warning if state in ("stale", "estop", "reacquiring", "no_map", "aborted", "map_mismatch") else log.info)("%s -> %s: %s", before or "start",
                                                                                  state, detail)

    def handle(self, kind: str, payload: bytes | None, arrival: float) -> None:
        """Act on one input (``payload`` None: a Zenoh delete)."""
        c = self.controller
        if kind == "scan":
            cmd = c.on_scan_payload(payload, arrival)
            if cmd is not None:
                self.publish(cmd, arrival, c.last_scan_stamp)
                self.publish_map_odom()
            if c.goals.changed:
                self.publish_status()
        elif kind == "odom":
            c.on_odom_payload(payload, arrival)
        elif kind in ("tf", "tf_static"):
            c.on_tf_payload(payload, arrival, static=kind == "tf_static")
        elif kind == "map":
            log.info("%s: a map of %d bytes came: digesting it beside the control loop", self.map_key, len(payload))
            self._worker.submit_map(payload)
        elif kind == "map_digest":
            ok, reason = c.install_map(payload)
            log.info("%s: %s", self.map_key, reason)
            self.release(arrival)
            self.publish_status()
        elif kind == "map_refused":
            ok, reason = c.refuse_map(payload)
            log.warning("%s: %s", self.map_key, reason)
            self.publish_status()
        elif kind == "goal_field":
            c.install_goal_field(*payload)
            self.release(arrival)
        elif kind == "goal":
            ok, reason = c.on_goal_payload(payload)
            (log.info if ok else log.warning)("goal_pose: %s", reason)
            self.release(arrival)
            self.publish_status()
        elif kind == "cancel":
            log.info("policy/cancel: %s", c.cancel_goal())
            self.publish_status()
        elif kind == "estop":
            on = None if payload is None else parse_estop(payload)
            if on is None:
                c.dropped["estop_malformed" if payload is not None else "estop_delete"] += 1
                on = True
            was = c.estop
            c.set_estop(on)
            if on != was:
                log.warning("emergency stop %s", "LATCHED" if on else "cleared")
            if on:
                self.publish(c.watchdog(time.perf_counter()) or Command(0.0, 0.0, "estop"))
            self.publish_status()
        self._visuals.update(c.goal, c.subgoal, c.last_scan_stamp or 0, c.high_runs)

    def run(self, stop: threading.Event) -> None:
        """Serve until ``stop`` is set, then publish a final zero command."""
        cfg = self.controller.config
        next_watch = time.perf_counter()
        quiet_since, warned, scans = next_watch, False, 0
        try:
            while not stop.is_set():
                for item in self._inbox.take(timeout=max(0.0, next_watch - time.perf_counter())):
                    self.handle(*item)
                now = time.perf_counter()
                if now >= next_watch:
                    next_watch = now + cfg.watchdog_period
                    stop_cmd = self.controller.watchdog(now)
                    if stop_cmd is not None:
                        self.publish(stop_cmd)
                    if self.controller.scans != scans or self.controller.holding:
                        quiet_since, warned, scans = now, False, self.controller.scans
                    elif not warned and now - quiet_since >= cfg.quiet_warning:
                        warned = True
                        self.warn_quiet(now - quiet_since)
                if now - self._last_status >= cfg.status_period or self._state_key() != self._last_state:
                    self.publish_status()
        finally:
            self.publish(Command(0.0, 0.0, "shutdown"))
            self.controller.state = "stopped"
            self.publish_status()

    def release(self, arrival: float) -> None:
        """The stop that wakes a lockstep sim when a hold's input has come (nothing otherwise)."""
        cmd = self.controller.release(time.perf_counter())
        if cmd is not None:
            self.publish(cmd, arrival, self.controller.last_scan_stamp)

    def _state_key(self) -> tuple[str, bool, int]:
        """What, when it changes, is published at once: the state, whether a scan is held, and the
        scans taken again under a held stamp (a lockstep sim's resets)."""
        c = self.controller
        return c.state, c.holding, c.repeated_scans

    def warn_quiet(self, seconds: float) -> None:
        """Say that no scan comes, where it was expected and why that may be; nudge a lockstep sim."""
        log.warning("no usable LaserScan on '%s' for %.0f s: is the robot or sim publishing there (namespace, "
                    "--feed %s) and does this server reach it (--connect ENDPOINT)? A lockstep sim steps only "
                    "on a command: sending a zero command to wake it", self.feed.scan, seconds, self.feed.kind)
        self.publish(Command(0.0, 0.0, "hold"))

    def close(self) -> None:
        """Undeclare everything (the session stays open)."""
        for sub in self._subs:
            sub.undeclare()
        self._worker.close()
        self._tf.undeclare()
        self._diagnostics.undeclare()
        self._goal_status.undeclare()
        self._token.undeclare()
        self._visuals.close()
        self._cmd.undeclare()
        self._status.undeclare()
