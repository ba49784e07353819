"""The sim bridge: serves :class:`~sim_bridge.simulator.MazeSim` environments over Zenoh.

Keys of one environment under namespace ``ns`` (``zenoh-bridge-ros2dds`` layout):

| key              | direction | payload                                  |
|------------------|-----------|------------------------------------------|
| `ns/scan`        | out       | sensor_msgs/msg/LaserScan (CDR)          |
| `ns/odom`        | out       | nav_msgs/msg/Odometry (CDR)              |
| `ns/clock`       | out       | rosgraph_msgs/msg/Clock (CDR)            |
| `ns/cmd_vel`     | in        | geometry_msgs/msg/Twist or TwistStamped  |
| `ns/sim/events`  | out       | JSON: reset, collision, goal, timeout    |
| `ns/sim/reset`   | queryable | JSON request -> JSON reply               |
| `ns/sim/maze`    | queryable | the maze as JSON                         |
| `ns/sim/stats`   | queryable | counters as JSON                         |
| `ns/sim/alive`   | liveliness token                               |

With ``visuals`` (the default) also `ns/tf`, `ns/tf_static`, `ns/map` and `ns/sim/goal`
(:mod:`sim_bridge.visuals`), for RViz and Foxglove. `clock` and `tf` are encoded and put only
while a subscriber matches them (a trainer reads neither).

Modes: ``lockstep`` (each accepted ``cmd_vel`` advances exactly one control period, then events,
odom, clock and scan are published, in that order; a round of the loop steps every environment
whose command waits, then publishes their steps together) and ``realtime`` (the simulation runs at
``speed`` times wall-clock rate; the last command holds, and one older than
``command_timeout`` seconds of simulated time counts as zero).

No client input ends the process: a bad reset gets a JSON error naming the field
(:mod:`sim_bridge.reset`), a bad command is counted (:mod:`sim_bridge.commands`), a wildcard query
never resets, and anything unforeseen is logged and, for a query, answered with an error.

Zenoh callbacks only hand work to a bounded inbox (:mod:`sim_bridge.inbox`: the newest command
of each environment, older ones superseded and counted; queries in arrival order); the
simulation, every publication and every query reply happen on the thread that calls
:meth:`SimBridge.run`, which answers the waiting queries before each round of steps.
(Per-environment threads were measured too: on 2 cores their GIL hand-offs cost more than the
overlap of MuJoCo steps gained; run several bridge processes to use more cores.)
"""

from __future__ import annotations

import json
import math
import logging
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import zenoh

from hddpg import keys
from hddpg.errors import ConfigError
from hddpg.messages import Velocity, encode_clock, encode_odom, encode_scan
from sim_bridge.commands import CommandFilter
from sim_bridge.inbox import BridgeInbox, CommandChannel, PendingQuery
from sim_bridge.config import SimConfig
from hddpg.world import World, WorldError
from sim_bridge.maze import Maze
from sim_bridge.reset import ResetError, parse_reset
from sim_bridge.simulator import MazeSim, StartPoseError, StepResult
from sim_bridge.visuals import SimVisuals
from sim_bridge.worlds import RANDOM, sim_world

log = logging.getLogger("sim_bridge")

LOCKSTEP = "lockstep"
REALTIME = "realtime"
QUERY_KEYS = {"reset": keys.SIM_RESET, "maze": keys.SIM_MAZE, "stats": keys.SIM_STATS}
GENERATED_KEPT = 8
"""Generated worlds a bridge keeps once a reset named them."""


@dataclass
class EnvSlot:
    """One served environment: its simulator, its publishers and its counters."""

    index: int
    namespace: str
    sim: MazeSim
    scenario: int | None
    filter: CommandFilter
    publishers: dict[str, zenoh.Publisher] = field(default_factory=dict)
    command: Velocity = Velocity(0.0, 0.0)
    command_time: float = -1e9
    steps: int = 0
    resets: int = 0
    sim_seconds: float = 0.0
    publish_seconds: float = 0.0
    visuals: SimVisuals | None = None


class SimBridge:
    """Serve ``len(namespaces)`` simulated Waffles in a world (or a maze) on an open Zenoh session."""

    def __init__(self, session: zenoh.Session, world: World | Maze, config: SimConfig, *,
                 namespaces: list[str], mode: str = LOCKSTEP, speed: float = 1.0,
                 scenario: int | None = 1, seed: int | None = None,
                 command_timeout: float = 0.5, visuals: bool = True) -> None:
        if mode not in (LOCKSTEP, REALTIME):
            raise ValueError(f"mode must be '{LOCKSTEP}' or '{REALTIME}', got {mode!r}")
        if speed <= 0:
            raise ValueError(f"speed must be > 0, got {speed}")
        self.session = session
        self.config = config
        self.mode = mode
        self.speed = speed
        self.resyncs = 0
        """Times realtime mode fell more than a second behind its schedule and started it anew."""
        self.max_lag_s = 0.0
        """The furthest realtime mode has been behind its schedule (wall seconds)."""
        self.seed = seed
        self.command_timeout = command_timeout
        self._inbox = BridgeInbox(len(namespaces))
        self._commands: list[CommandChannel] = []
        self._entities: list[Any] = []
        rc = config.robot
        self.slots = [EnvSlot(i, ns, MazeSim(world, config), scenario, CommandFilter(rc.v_limit, rc.w_limit))
                      for i, ns in enumerate(namespaces)]
        self.world = self.slots[0].sim.world
        """The world the bridge started in (a reset may switch a slot to a generated one)."""
        self._generated: OrderedDict[str, World] = OrderedDict()
        self._maze_json = json.dumps(self.world.to_json()).encode()
        congestion = zenoh.CongestionControl.BLOCK if mode == LOCKSTEP else zenoh.CongestionControl.DROP
        for slot in self.slots:
            for topic in ("scan", "odom", "clock"):
                slot.publishers[topic] = session.declare_publisher(
                    keys.join(slot.namespace, topic), congestion_control=congestion, express=topic == "scan")
            slot.publishers["events"] = session.declare_publisher(
                keys.join(slot.namespace, keys.SIM_EVENTS), congestion_control=congestion, express=False)
            if visuals:
                slot.visuals = SimVisuals(session, slot.namespace, slot.sim)
            self._declare(slot)

    def _declare(self, slot: EnvSlot) -> None:
        ns = slot.namespace
        s = self.session

        def on_query(kind: str) -> Any:
            def put(query: zenoh.Query) -> None:
                if not self._inbox.put_query(slot.index, kind, query):
                    _reply_error(query, f"the bridge has {self._inbox.query_capacity} queries waiting; ask again")
                    query.drop()
            return put

        self._commands.append(CommandChannel(s, keys.join(ns, "cmd_vel"), slot.index, self._inbox, slot.filter.accept))
        self._entities += [
            *(s.declare_queryable(keys.join(ns, QUERY_KEYS[kind]), on_query(kind)) for kind in QUERY_KEYS),
            s.liveliness().declare_token(keys.join(ns, keys.SIM_ALIVE)),
        ]

    # ------------------------------------------------------------------ serving
    def run(self, stop: threading.Event, *, ready: Any = None) -> None:
        """Reset every environment, publish its first observation, and serve until ``stop`` is set."""
        for slot in self.slots:
            self._reset(slot, b"", reply=None)
        if ready is not None:
            ready()
        if self.mode == REALTIME:
            self._run_realtime(stop)
        else:
            self._run_lockstep(stop)

    def _run_lockstep(self, stop: threading.Event) -> None:
        more = False
        while not stop.is_set():
            if more or self._inbox.wait(timeout=0.1):
                more = self._serve_inbox(lockstep=True)

    def _run_realtime(self, stop: threading.Event) -> None:
        sim0 = self.slots[0].sim
        odom, control, scan = sim0.steps_per_odom, sim0.steps_per_control, sim0.steps_per_scan
        step = math.gcd(odom, math.gcd(control, scan))  # physics steps per tick: every event falls on a tick
        wall_tick = step * sim0.model.opt.timestep / self.speed
        deadline = time.monotonic()
        done = 0
        while not stop.is_set():
            self._serve_inbox(lockstep=False)
            done += step
            for slot in self.slots:
                self._tick_realtime(slot, step, odom=done % odom == 0, period=done % control == 0,
                                    scan=done % scan == 0)
            deadline += wall_tick
            delay = deadline - time.monotonic()
            self.max_lag_s = max(self.max_lag_s, -delay)
            if delay > 0:
                stop.wait(delay)
            elif delay < -1.0:
                log.warning("realtime: %.2f s behind schedule at speed %.1f; resynchronising",
                            -delay, self.speed)
                self.resyncs += 1
                deadline = time.monotonic()

    def _tick_realtime(self, slot: EnvSlot, steps: int, *, odom: bool, period: bool, scan: bool) -> None:
        """Advance ``steps`` physics steps; close a control period (events) and publish odometry and
        the scan when each falls due (scans at ``lidar.scan_period`` when set, else with each period)."""
        sim = slot.sim
        fresh = sim.time - slot.command_time <= self.command_timeout
        cmd = slot.command if fresh else Velocity(0.0, 0.0)
        sim.set_command(cmd.v, cmd.w)
        sim.advance(steps)
        if period:
            slot.steps += 1
            self._publish(slot, sim.end_period(), with_scan=scan)
        elif scan:
            self._publish(slot, sim.observe(), with_scan=True)
        elif odom:
            self._publish(slot, sim.observe_odom(), with_scan=False)

    def _serve_inbox(self, *, lockstep: bool) -> bool:
        """Answer every waiting query, then drain each environment's ``cmd_vel`` FIFO and take its
        newest command: in lockstep, step every environment that has one, then publish their steps
        together (one burst a round: Zenoh sends it in fewer batches, and each wake-up of its
        sending thread or of a client serves several steps); in realtime, hold it. Whether
        commands are still waiting in a FIFO."""
        for pending in self._inbox.take_queries():
            self._answer(pending)
        more = False
        stepped: list[tuple[EnvSlot, StepResult]] = []
        for slot, channel in zip(self.slots, self._commands):
            try:
                more |= channel.drain()
                cmd = self._inbox.take_command(slot.index)
                if cmd is not None and lockstep:
                    stepped.append((slot, self._step(slot, cmd)))
                elif cmd is not None:
                    slot.command, slot.command_time = cmd, slot.sim.time
            except Exception:  # last line of defence: no command ends the bridge
                log.exception("%s: cmd_vel failed; the bridge carries on", slot.namespace)
        for slot, result in stepped:
            try:
                t0 = time.perf_counter()
                self._publish(slot, result, with_scan=True)
                slot.publish_seconds += time.perf_counter() - t0
            except Exception:  # last line of defence: no publication ends the bridge
                log.exception("%s: publishing a step failed; the bridge carries on", slot.namespace)
        return more

    def _step(self, slot: EnvSlot, cmd: Velocity) -> StepResult:
        """One lockstep control period of ``slot`` under ``cmd``, timed."""
        slot.steps += 1
        t0 = time.perf_counter()
        result = slot.sim.step(cmd.v, cmd.w)
        slot.sim_seconds += time.perf_counter() - t0
        return result

    def _answer(self, pending: PendingQuery) -> None:
        """Reply to a query on the queryable's own key, then drop it at once: zenoh finishes a
        query only when it is dropped. A reset answers only a query for its exact key, and only
        while its client still waits (:meth:`BridgeInbox.given_up`)."""
        kind, query, slot = pending.kind, pending.query, self.slots[pending.index]
        key = keys.join(slot.namespace, QUERY_KEYS[kind])
        try:
            if kind == "reset" and str(query.key_expr) != key:
                _reply_error(query, f"a reset needs the exact key {key}, not {query.key_expr}")
            elif kind == "reset" and (late := self._inbox.given_up(pending)):
                _reply_error(query, late)
                log.warning("%s: reset refused: %s", slot.namespace, late)
            elif kind == "reset":
                if self._reset(slot, query.payload.to_bytes() if query.payload else b"", reply=query):
                    self._inbox.supersede_before(pending)
            elif kind == "maze":
                query.reply(key, self._maze_json)
            else:
                query.reply(key, json.dumps(self.stats(slot)).encode())
        except Exception as err:  # last line of defence: no request ends the bridge
            log.exception("%s: %s query failed; the bridge carries on", slot.namespace, kind)
            _reply_error(query, f"{kind} failed: {type(err).__name__}: {err}")
        finally:
            query.drop()

    def _reset(self, slot: EnvSlot, request: bytes, reply: zenoh.Query | None) -> bool:
        """Reset ``slot``'s episode as ``request`` asks; whether it was applied."""
        try:
            req = parse_reset(request, slot.sim.world, slot.scenario or 1, self._generated_world)
            if req.world is not slot.sim.world:
                slot.sim = MazeSim(req.world, self.config)
                if slot.visuals is not None:
                    slot.visuals.world(slot.sim)
            seed = req.seed if req.seed is not None else self.seed
            pose = slot.sim.reset(goal=req.goal, start=req.start, seed=seed, max_steps=req.max_steps,
                                  jitter_xy=req.jitter_xy, jitter_yaw=req.jitter_yaw, realism=req.realism)
        except (ResetError, StartPoseError, ConfigError) as err:
            if reply is not None:
                _reply_error(reply, str(err))
            log.warning("%s: reset refused: %s", slot.namespace, err)
            return False
        slot.resets += 1
        slot.command, slot.command_time = Velocity(0.0, 0.0), -1e9
        info = {"ok": True, "event": "reset", "namespace": slot.namespace, "maze": slot.sim.world.name,
                "scenario": req.scenario, "goal": _listed(slot.sim.goal), "start": [pose.x, pose.y, pose.yaw],
                "max_steps": req.max_steps, "episode": slot.sim.episode, "stamp_ns": slot.sim.time_ns,
                "seed": seed, "realism": req.realism}
        if reply is not None:
            reply.reply(keys.join(slot.namespace, keys.SIM_RESET), json.dumps(info).encode())
        slot.publishers["events"].put(json.dumps(info).encode())
        if slot.visuals is not None and slot.sim.goal is not None:
            slot.visuals.goal(slot.sim.time_ns, slot.sim.goal)
        self._publish(slot, slot.sim.observe(), with_scan=True)
        return True

    def _generated_world(self, spec: str) -> World:
        """The generated world a reset's ``world`` field names (the last few kept), or a ResetError."""
        if not spec.startswith(RANDOM):
            raise ResetError(f"'world' must be a generated world random:SEED[:KIND], got {spec!r}")
        if spec not in self._generated:
            try:
                self._generated[spec] = sim_world(world=spec)
            except WorldError as err:
                raise ResetError(f"'world': {err}") from None
            if len(self._generated) > GENERATED_KEPT:
                self._generated.popitem(last=False)
        return self._generated[spec]

    def _publish(self, slot: EnvSlot, r: StepResult, *, with_scan: bool) -> None:
        pubs = slot.publishers
        if r.event is not None:
            pubs["events"].put(json.dumps({
                "event": r.event, "cause": r.cause, "namespace": slot.namespace,
                "episode": slot.sim.episode, "step": r.step, "stamp_ns": r.time_ns,
                "pose": [r.pose.x, r.pose.y, r.pose.yaw], "goal": _listed(slot.sim.goal),
                "min_range": r.min_range}).encode())
        pubs["odom"].put(encode_odom(r.time_ns, r.pose.x, r.pose.y, r.pose.yaw, r.v, r.w))
        if slot.visuals is not None:
            slot.visuals.odometry(r)
        if pubs["clock"].matching_status.matching:  # no subscriber: neither encoded nor sent
            pubs["clock"].put(encode_clock(r.time_ns))
        if with_scan:
            pubs["scan"].put(encode_scan(r.time_ns, r.ranges, **r.scan_fields))

    def stats(self, slot: EnvSlot) -> dict[str, Any]:
        """Counters of one environment (what ``<ns>/sim/stats`` replies)."""
        return {"namespace": slot.namespace, "mode": self.mode, "speed": self.speed, "resyncs": self.resyncs,
                "max_lag_s": round(self.max_lag_s, 3),
                **self._inbox.counts(slot.index), "steps": slot.steps, "resets": slot.resets,
                "episode": slot.sim.episode, "episode_step": slot.sim.step_count,
                "done": slot.sim.done, "last_event": slot.sim.last_event,
                "time_ns": slot.sim.time_ns, "rejected": dict(slot.filter.counts),
                "sim_seconds": round(slot.sim_seconds, 4), "publish_seconds": round(slot.publish_seconds, 4)}

    def close(self) -> None:
        """Undeclare every subscriber, queryable, token and publisher (the session stays open)."""
        for channel in self._commands:
            channel.close()
        for entity in self._entities:
            entity.undeclare()
        for slot in self.slots:
            for pub in slot.publishers.values():
                pub.undeclare()
            if slot.visuals is not None:
                slot.visuals.close()
        self._entities.clear()
        self._commands.clear()


def _reply_error(query: zenoh.Query, error: str) -> None:
    """Answer ``query`` with ``{"ok": false, "error": ...}``; a query zenoh no longer takes is logged."""
    try:
        query.reply_err(json.dumps({"ok": False, "error": error}).encode())
    except zenoh.ZError as err:
        log.warning("could not send the error reply (%s): %s", err, error)


def _listed(point: tuple[float, float] | None) -> list[float] | None:
    """A point as JSON (None stays None: an episode without a goal)."""
    return None if point is None else list(point)
