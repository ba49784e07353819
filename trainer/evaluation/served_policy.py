"""A policy bundle evaluated the way it ships: ``hddpg serve --bundle B``, one process per
environment, driving the lockstep sim over Zenoh by itself (or another server that takes the same
inputs, such as the benchmarks' classical reference, :mod:`benches.classical`).

Per episode the evaluation resets the sim (seeded, as for a checkpoint) and then sends the goal
on ``<ns>/goal_pose`` (PoseStamped, frame ``map``: the sim's world, where its goals lie; the
server places it on its map -> odom, which its localiser keeps as the odometry drifts) so that
the server starts the episode afresh. From then on server and sim drive each other (one command
per scan, one step per command); the evaluation only watches the sim's steps and events.

So that a served run repeats to the step, the evaluation meets the server where it holds (it
answers no scan, :mod:`policy_server.controller`): when an episode ends it cancels the goal on
``policy/cancel`` and waits until the server holds, so that no command is on its way when the sim
resets; after the reset it waits until the server holds on the reset's scan, then sends the
goal. The server's first command of the episode is then the stop that wakes the sim once the goal
(and its geodesic field) have come, whatever the order their messages arrived in.
"""

from __future__ import annotations

import json
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import zenoh

from hddpg import keys
from hddpg.child import ChildCommand
from hddpg.errors import HddpgError
from hddpg.messages import GoalState, decode_goal, decode_goal_status, encode_goal
from hddpg.zenoh_link import declare_latched_subscriber
from hddpg.sim_link import LinkTimeout
from policy_server.process import ServerProcess
from trainer.config import TrainConfig
from trainer.runtime.env import Frame, MazeNavEnv


class ServerError(HddpgError):
    """A policy server does not drive the sim; the message carries its log."""


HOLD_TIMEOUT = 60.0
"""Seconds a served evaluation waits for a server to hold (after a cancel, after a reset)."""


Launcher = Callable[[str, list[str], tuple[str, ...], Path], ChildCommand]
"""Makes, without starting it, the child process of one server: from its namespace, the Zenoh
endpoints it connects to, its extra flags and the file its log goes to."""


def bundle_server(bundle: Path) -> Launcher:
    """``hddpg serve --bundle B``: a bundle served the way it ships."""
    return lambda ns, endpoints, extra, log: ServerProcess(bundle, namespace=ns, connect=endpoints,
                                                           extra_args=extra, log_path=log)


@dataclass(frozen=True)
class Served:
    """A policy served by processes of its own: its name in results, the training config its
    evaluation draws, measures and scores by, how to start one of its servers, and whether it is a
    bundle (named ``bundle`` in results) or another server (named ``policy``)."""

    name: str
    cfg: TrainConfig
    launch: Launcher
    bundle: bool = False


class ServedPolicy:
    """The episode loop's policy for a served policy: servers in child processes act, this only
    sends each episode's goal."""

    def __init__(self, launch: Launcher, session: zenoh.Session, envs: list[MazeNavEnv], endpoints: list[str],
                 *, timeout: float = 60.0, serve_set: tuple[str, ...] = ()) -> None:
        """Start one server per environment (``launch``: a bundle's, :func:`bundle_server`, or a
        benchmark's reference; ``serve_set``: their ``--set KEY=VALUE`` overrides) and wait until
        each drives its sim."""
        self._logs: tempfile.TemporaryDirectory[str] | None = tempfile.TemporaryDirectory(prefix="hddpg-serve-")
        names = [env.link.namespace for env in envs]
        extra = tuple(a for kv in serve_set for a in ("--set", kv))
        self.servers = [launch(ns, list(endpoints), extra, Path(self._logs.name) / f"serve-{i}.log")
                        for i, ns in enumerate(names)]
        self._goals = [session.declare_publisher(keys.join(ns, "goal_pose")) for ns in names]
        self._cancel = [session.declare_publisher(keys.join(ns, "policy/cancel")) for ns in names]
        self._cancels_sent = [0] * len(names)
        self._held_scans = [0] * len(names)  # the server's scan count when it last held between episodes
        self._status_came = threading.Condition()
        self._subgoals: list[tuple[float, float] | None] = [None] * len(names)
        self._episode_start = [0] * len(names)
        self._subs = [declare_latched_subscriber(session, keys.join(ns, keys.POLICY_SUBGOAL),
                                                         lambda s, i=i: self._on_subgoal(i, s.payload.to_bytes()))
                              for i, ns in enumerate(names)]
        self._shown = [threading.Event() for _ in names]  # a server's markers reached this process
        self._subs += [session.declare_subscriber(keys.join(ns, keys.POLICY_MARKERS),
                                                          lambda s, i=i: self._shown[i].set())
                               for i, ns in enumerate(names)]
        self.goal_states: list[list[GoalState]] = [[] for _ in names]
        self.statuses: list[dict[str, Any]] = [{} for _ in names]
        self._subs += [declare_latched_subscriber(session, keys.join(ns, "policy/goal_status"),
                                                  lambda s, i=i: self._on_goal_status(i, s.payload.to_bytes()))
                       for i, ns in enumerate(names)]
        self._subs += [session.declare_subscriber(keys.join(ns, "policy/status"),
                                                  lambda s, i=i: self._on_status(i, s.payload.to_bytes()))
                       for i, ns in enumerate(names)]
        try:
            deadline = time.monotonic() + timeout
            for server in self.servers:
                server.launch()
            for server in self.servers:
                server.wait_ready(deadline)
            for slot, env in enumerate(envs):
                self._wait_driving(slot, env, deadline)
                self.end(slot)
        except BaseException:
            self.close()
            raise

    def _wait_driving(self, slot: int, env: MazeNavEnv, deadline: float) -> None:
        """Reset (an episode that does not count) and send the goal until the server's commands
        step the sim and its markers (published on each new goal and subgoal) reach this process:
        then every route between sim, server and this process is up, and no subgoal of a
        counted episode is lost to a route still forming."""
        link, step_timeout = env.link, env.link.timeout
        link.timeout = 1.0
        try:
            while True:
                self._shown[slot].clear()
                frame = env.reset_frame()
                self._episode_start[slot] = frame.odom.stamp_ns
                self.send_goal(slot, frame.goal)
                try:
                    env.receive_step()
                    if self._shown[slot].wait(timeout=1.0):
                        return
                except LinkTimeout:
                    pass
                if time.monotonic() > deadline:
                    raise ServerError(f"{self.servers[slot].name} on {link.namespace} does not drive the sim (or its "
                                      f"{keys.POLICY_MARKERS} do not reach this process): "
                                      f"{self.servers[slot].log_tail()}")
        finally:
            link.timeout = step_timeout

    def start(self, slot: int, frame: Frame) -> None:
        """A new episode: once the server holds on the reset's scan, its goal to the server."""
        self._episode_start[slot] = frame.odom.stamp_ns
        held = self._held_scans[slot]
        self.wait_status(slot, lambda st: st.get("holding") and st.get("scans", 0) > held, "hold on the reset's scan")
        self.send_goal(slot, frame.goal)

    def end(self, slot: int) -> None:
        """The episode is over: cancel its goal and wait until the server holds, no command on its
        way to the sim."""
        self._cancels_sent[slot] += 1
        sent = self._cancels_sent[slot]
        self._cancel[slot].put(b"")
        st = self.wait_status(slot, lambda st: st.get("cancels", 0) >= sent and st.get("holding"),
                              "hold after the goal's cancel")
        self._held_scans[slot] = st.get("scans", 0)

    def wait_status(self, slot: int, ready: Callable[[dict[str, Any]], Any], what: str) -> dict[str, Any]:
        """The server's first JSON status (the one held, then each new one) that ``ready`` accepts,
        or a ServerError with its log after :data:`HOLD_TIMEOUT` seconds."""
        deadline = time.monotonic() + HOLD_TIMEOUT
        with self._status_came:
            while not ready(self.statuses[slot]):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise ServerError(f"{self.servers[slot].name} did not {what} within {HOLD_TIMEOUT:.0f} s "
                                      f"(last status: state {self.statuses[slot].get('state')!r}): "
                                      f"{self.servers[slot].log_tail()}")
                self._status_came.wait(left)
            return self.statuses[slot]

    def send_goal(self, slot: int, goal: tuple[float, float]) -> None:
        """A goal on the server's ``goal_pose`` (the next one of a tour, without a reset)."""
        self._subgoals[slot] = None
        self._goals[slot].put(encode_goal(time.time_ns(), *goal, frame_id="map"))

    def act(self, slot: int, frame: Frame) -> None:
        """Nothing to send: the server commands the robot."""
        return None

    def observe(self, slot: int, frame: Frame, action: Any, reward: float, nxt: Frame, terminated: bool) -> None:
        """Nothing to learn or track here."""

    def _on_subgoal(self, slot: int, payload: bytes) -> None:
        """A server's ``policy/subgoal``; one stamped before the episode started is an old one."""
        g = decode_goal(payload)
        if g.stamp_ns >= self._episode_start[slot]:
            self._subgoals[slot] = (g.x, g.y)

    def _on_goal_status(self, slot: int, payload: bytes) -> None:
        self.goal_states[slot] = decode_goal_status(payload)

    def _on_status(self, slot: int, payload: bytes) -> None:
        with self._status_came:
            self.statuses[slot] = json.loads(payload)
            self._status_came.notify_all()

    def outcome(self, slot: int, number: int) -> int | None:
        """The server's GoalStatus code for its ``number``-th goal (None: not heard of yet)."""
        for g in self.goal_states[slot]:
            if int.from_bytes(g.goal_id[-6:], "big") == number:
                return g.status
        return None

    def subgoal(self, slot: int) -> tuple[float, float] | None:
        """The subgoal the server last published in this episode (None before one came)."""
        return self._subgoals[slot]

    def close(self) -> None:
        """Stop the servers; undeclare the goal publishers and the subgoal and marker subscribers."""
        for server in self.servers:
            server.stop()
        for pub in self._goals + self._cancel:
            pub.undeclare()
        self._goals, self._cancel = [], []
        for sub in self._subs:
            sub.undeclare()
        self._subs = []
        if self._logs is not None:
            self._logs.cleanup()
            self._logs = None
