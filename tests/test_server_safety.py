"""The policy server's safety promises (docs/safety.md), each with the input that broke it:
odometry that jumps or is forged, the e-stop's explicit clear, scan floods, the robot's hardware
limits, and one server driven through episode after episode of the real sim with resets."""

from __future__ import annotations

import json
import math
import queue
from dataclasses import replace

import numpy as np
import pytest

from conftest import REPO, connect
from serving import Server
from waiting import wait_until
from hddpg.messages import decode_velocity, encode_odom, encode_scan
from policy_server.bundle import Bundle
from policy_server.config import ServeConfig
from policy_server.controller import ESTOP, GOAL_REACHED, REACQUIRING, RUNNING, NavigationController
from policy_server.inbox import Inbox
from policy_server.server import parse_estop
from sim_bridge.process import BridgeProcess

BUNDLE = REPO / "models" / "hddpg_s1"
PERIOD = 0.2  # s between scans


def _scan(stamp: int) -> bytes:
    return encode_scan(stamp, np.full(360, 2.0, np.float32), angle_min=0.0, angle_increment=2 * math.pi / 360,
                       range_min=0.12, range_max=3.5, scan_time=0.2)


@pytest.fixture(scope="module")
def bundle() -> Bundle:
    return Bundle.load(BUNDLE)


class Robot:
    """Feeds a controller odometry and scans as a robot would, one control period at a time."""

    def __init__(self, ctl: NavigationController) -> None:
        self.ctl, self.t = ctl, 0.0

    def step(self, x: float, y: float, *, stamp: int | None = None):
        """One period: odometry at (x, y), then a scan; returns the command."""
        self.t += PERIOD
        ns = int(round(self.t * 1e9)) if stamp is None else stamp
        self.ctl.on_odom_payload(encode_odom(ns, x, y, 0.0, 0.0, 0.0), self.t)
        return self.ctl.on_scan_payload(_scan(ns), self.t)


# ---------------------------------------------------------------- odometry that jumps
def test_a_reset_to_the_start_is_reacquired_and_goal_reached_is_lifted(bundle):
    ctl = NavigationController(bundle, ServeConfig(), goal=(-2.5, 2.5))
    robot = Robot(ctl)
    assert robot.step(-2.45, 2.5).reason == GOAL_REACHED       # arrived: stopped and latched
    reasons = [robot.step(0.5, 0.5).reason for _ in range(2)]  # the sim reset: back at the start
    assert reasons == [REACQUIRING, REACQUIRING]               # never driven on the stale goal pose
    assert (ctl.odom.x, ctl.odom.y) == (-2.45, 2.5)
    cmd = robot.step(0.5, 0.5)                                 # the third consistent message: new origin
    assert cmd.reason == RUNNING and (ctl.odom.x, ctl.odom.y) == (0.5, 0.5)
    st = ctl.status()
    assert st["reacquisitions"] == 1 and st["success"] is False
    assert st["last_reacquisition"]["from"] == [-2.45, 2.5] and st["last_reacquisition"]["to"] == [0.5, 0.5]
    assert st["last_reacquisition"]["after_s"] == pytest.approx(2 * PERIOD)


def test_the_policy_never_runs_on_a_rejected_pose(bundle):
    ctl = NavigationController(bundle, ServeConfig(), goal=(-2.5, 2.5))
    robot = Robot(ctl)
    robot.step(0.5, 0.5)
    ran = []
    original = bundle.low
    try:
        bundle.low = lambda state, goal: (ran.append(state.copy()), original(state, goal))[1]
        assert robot.step(3.0, -3.0).reason == REACQUIRING      # a lone spike: stop, no policy
        assert not ran
        assert robot.step(0.52, 0.5).reason == RUNNING          # the stream goes on where it was
        assert len(ran) == 1 and ctl.status()["reacquisitions"] == 0
    finally:
        bundle.low = original


def test_a_far_future_stamp_does_not_freeze_the_pose(bundle):
    ctl = NavigationController(bundle, ServeConfig(), goal=(-2.5, 2.5))
    robot = Robot(ctl)
    robot.step(0.5, 0.5)
    assert robot.step(0.5, 0.5, stamp=(2**31 - 1) * 10**9).reason == REACQUIRING
    cmd = robot.step(0.55, 0.5)
    assert cmd.reason == RUNNING and ctl.odom.x == 0.55
    assert ctl.odom.stamp_ns < 10**12


def test_time_going_backwards_after_a_restart_is_reacquired_in_a_few_messages(bundle):
    ctl = NavigationController(bundle, ServeConfig(), goal=(-2.5, 2.5))
    robot = Robot(ctl)
    for _ in range(50):                      # ten seconds of a run at the start
        robot.step(0.5, 0.5)
    restart = [robot.step(0.5, 0.5, stamp=k * 200_000_000).reason for k in range(1, 4)]
    assert restart == [REACQUIRING, REACQUIRING, RUNNING]
    assert ctl.status()["reacquisitions"] == 1


def test_a_repeated_scan_is_answered_once(bundle):
    """A lockstep sim's reset repeats the stamp of its last step: one command each, not two chains."""
    ctl = NavigationController(bundle, ServeConfig(), goal=(-2.5, 2.5))
    robot = Robot(ctl)
    robot.step(0.5, 0.5)
    stamp = ctl.last_scan_stamp
    assert ctl.on_scan_payload(_scan(stamp), robot.t) is None
    assert ctl.status()["dropped"] == {"scan_repeated": 1} and ctl.scans == 1


# ---------------------------------------------------------------- hard limits
def test_commands_are_clamped_to_the_hardware_whatever_the_bundle_says(bundle):
    task = replace(bundle.task, v_max=5.0, w_max=9.0)
    forged = Bundle(bundle.path, replace(bundle.manifest, task=task), bundle.sessions)
    forged.low = lambda state, goal: np.array([[4.4, -7.0]], np.float32)  # a model changed to speed
    ctl = NavigationController(forged, ServeConfig(), goal=(-2.5, 2.5))
    cmd = Robot(ctl).step(0.5, 0.5)
    assert (cmd.v, cmd.w) == (pytest.approx(0.26), pytest.approx(-1.82))
    assert ctl.status()["limits"] == {"v": 0.26, "w": 1.82}


# ---------------------------------------------------------------- e-stop words and the inbox
@pytest.mark.parametrize("payload", [b"", b"   ", b'""', b"maybe", b"[" * 100_000, b'{"estop": "false"}',
                                     b'{"estop": false, "x": 1}', b"null"])
def test_anything_but_an_explicit_word_is_not_a_clear(payload):
    assert parse_estop(payload) is None


@pytest.mark.parametrize(("payload", "on"), [(b"false", False), (b"0", False), (b"clear", False),
                                             (b' "CLEAR" ', False), (b'{"estop": false}', False),
                                             (b"true", True), (b"stop", True), (b'{"estop": true}', True)])
def test_explicit_words(payload, on):
    assert parse_estop(payload) is on


def test_the_inbox_keeps_the_newest_scan_and_the_arrival_order():
    inbox = Inbox()
    inbox.put("odom", b"o1", 0.0)
    for k in range(20_000):
        inbox.put("scan", f"s{k}".encode(), 1.0)
    inbox.put("estop", b"true", 2.0)
    inbox.put("odom", b"o2", 3.0)
    assert [p for _, p, _ in inbox.take(0.0)] == [b"o1", b"s19999", b"true", b"o2"]
    assert inbox.superseded == {"scan_superseded": 19_999}
    assert inbox.take(0.0) == []


# ---------------------------------------------------------------- over Zenoh
def test_no_payload_nor_a_delete_clears_a_latched_estop():
    srv = Server("--goal", "-2.5,2.5")
    try:
        estop = srv.publisher("policy/estop")
        estop.put(b"true")
        srv.wait_status(lambda st: st["estop"], "the e-stop to latch")
        for n, bad in enumerate([b"", b"   ", b'""'], start=1):
            estop.put(bad)
            srv.wait_status(lambda st, n=n: st["dropped"].get("estop_malformed") == n, f"malformed e-stop {n}")
        estop.delete()
        st = srv.wait_status(lambda st: st["dropped"].get("estop_delete") == 1, "the delete to be counted")
        assert st["estop"] is True and st["state"] == ESTOP
        estop.put(b"clear")
        srv.wait_status(lambda st: not st["estop"], "the explicit clear")
    finally:
        srv.stop()


def test_a_scan_flood_is_superseded_not_queued():
    srv = Server("--goal", "-2.5,2.5", "--set", "stale_after=600")  # no watchdog stops in between
    try:
        cmds = srv.collect("cmd_vel")
        odom, scan = srv.publisher("odom"), srv.publisher("scan")
        odom.put(encode_odom(0, 0.5, 0.5, 0.0, 0.0, 0.0))
        flood = [_scan(k) for k in range(20_001)]
        for payload in flood:
            scan.put(payload)
        st = srv.wait_status(lambda st: st["last_scan_stamp_ns"] == 20_000, "the flood's last scan to be handled")
        assert st["dropped"]["scan_superseded"] > 0
        assert st["scans"] + st["dropped"]["scan_superseded"] == 20_001
        assert st["commands"] == st["scans"]  # one command per handled scan, none for the superseded
        wait_until(lambda: cmds, "the flood's commands")
        assert all(decode_velocity(c).v >= 0 for c in cmds)
    finally:
        srv.stop()


@pytest.mark.slow
def test_one_server_through_ten_episodes_with_resets_reaches_the_goal_every_time():
    """The failing case of issue 9: one server, ten scenario-1 episodes of the real lockstep sim,
    reset in between (3-5 of 10 reached the goal before the odometry filter could re-acquire)."""
    with BridgeProcess(namespace="sim", mode="lockstep") as sim:
        s = connect(sim.endpoint)
        events: queue.SimpleQueue = queue.SimpleQueue()
        sub = s.declare_subscriber("sim/sim/events", lambda smp: events.put(json.loads(smp.payload.to_bytes())))
        srv = Server("--goal", "-2.5,2.5", namespace="sim", connect_to=sim.endpoint)
        outcomes = []
        try:
            for seed in range(10):
                request = {"scenario": 1, "seed": seed, "jitter_xy": 0.1, "jitter_yaw": math.pi / 4}
                for reply in s.get("sim/sim/reset", payload=json.dumps(request).encode(), timeout=10):
                    assert reply.ok is not None, reply.err.payload.to_bytes()
                while True:
                    e = events.get(timeout=120)
                    if e["event"] in ("goal", "collision", "timeout"):
                        outcomes.append(e["event"])
                        break
            st = srv.latest
        finally:
            srv.stop()
            sub.undeclare()
            s.close()
    assert outcomes == ["goal"] * 10, outcomes
    assert st["reacquisitions"] >= 9
