"""The sim bridge over real Zenoh sessions on loopback, with the real simulator in a child process."""

from __future__ import annotations

import json
import math
import queue
import signal
import time

import numpy as np
import pytest

from cdr_types import Clock, LaserScan, Odometry, Twist, Vector3
from conftest import connect
from hddpg import keys
from hddpg.messages import decode_odom, decode_scan, encode_goal, encode_scan, encode_twist, encode_twist_stamped
from hddpg.sim_link import LinkError, SimLink
from sim_bridge.process import BridgeProcess
from waiting import wait_for_route, wait_for_subscriber, wait_until


@pytest.fixture()
def link(session):
    lk = SimLink(session, "sim", timeout=5.0)
    yield lk
    lk.close()


def _subscribe(session, key):
    q: queue.SimpleQueue = queue.SimpleQueue()
    sub = session.declare_subscriber(key, lambda s: q.put(s.payload.to_bytes()))
    return sub, q


def test_published_messages_decode_with_pycdr2(bridge, session, link):
    subs = {t: _subscribe(session, keys.join("sim", t)) for t in ("scan", "odom", "clock")}
    for t in subs:
        wait_for_route(bridge.endpoint, keys.join("sim", t))
    link.reset({})
    link.step(0.1, 0.0)
    scan = LaserScan.deserialize(subs["scan"][1].get(timeout=5))
    odom = Odometry.deserialize(subs["odom"][1].get(timeout=5))
    clock = Clock.deserialize(subs["clock"][1].get(timeout=5))
    assert scan.header.frame_id == "base_scan" and len(scan.ranges) == 360
    assert scan.angle_min == 0.0 and scan.angle_increment == pytest.approx(2 * math.pi / 360)
    assert scan.range_min == pytest.approx(0.12) and scan.range_max == pytest.approx(3.5)
    assert odom.header.frame_id == "odom" and odom.child_frame_id == "base_footprint"
    assert odom.pose.pose.position.x == pytest.approx(0.5, abs=1e-6)
    assert (odom.header.stamp.sec, odom.header.stamp.nanosec) == (scan.header.stamp.sec, scan.header.stamp.nanosec)
    assert (clock.clock.sec, clock.clock.nanosec) == (scan.header.stamp.sec, scan.header.stamp.nanosec)
    for sub, _ in subs.values():
        sub.undeclare()


def test_lockstep_forward_moves_v_times_0_2_s_per_step(link):
    first = link.reset({})
    assert (first.odom.x, first.odom.y, first.odom.yaw) == pytest.approx((0.5, 0.5, 0.0))
    xs, stamps = [first.odom.x], [first.scan.stamp_ns]
    for _ in range(6):
        msg = link.step(0.2, 0.0)
        xs.append(msg.odom.x)
        stamps.append(msg.scan.stamp_ns)
    assert np.diff(xs)[1:] == pytest.approx(0.2 * 0.2, abs=1e-4)
    assert set(np.diff(stamps)) == {200_000_000}


def test_a_collision_ends_the_episode_with_an_event(link):
    link.reset({})
    for _ in range(60):
        msg = link.step(0.22, 0.0)
        if msg.event:
            break
    assert msg.event["event"] == "collision" and msg.event["cause"] == "contact"
    held = link.step(0.22, 0.0)
    assert held.event is None and held.odom.x == pytest.approx(msg.odom.x, abs=1e-3)
    assert link.query(keys.SIM_STATS)["done"] is True


def test_reset_answers_good_requests(link):
    msg = link.reset({"scenario": 2, "seed": 3, "jitter_xy": 0.1, "jitter_yaw": 0.5})
    info = link.episode_info
    assert info["ok"] and info["goal"] == [-2.5, 4.5] and info["max_steps"] == 600
    assert info["maze"] == "paper" and info["seed"] == 3
    assert math.hypot(info["start"][0] - 0.5, info["start"][1] - 0.5) <= 0.1
    assert abs(info["start"][2]) <= 0.5
    assert (msg.odom.x, msg.odom.y) == pytest.approx(info["start"][:2], abs=1e-9)
    again = link.reset({"scenario": 2, "seed": 3, "jitter_xy": 0.1, "jitter_yaw": 0.5})
    assert link.episode_info["start"] == info["start"] and again.scan.ranges.tobytes() == msg.scan.ranges.tobytes()
    link.reset({"goal": [1.0, 0.5], "start": [0.5, 0.5, 0.0], "max_steps": 20})
    assert link.episode_info["goal"] == [1.0, 0.5] and link.episode_info["max_steps"] == 20
    assert link.reset({}).odom.x == pytest.approx(0.5)
    assert link.episode_info["scenario"] == 1


@pytest.mark.parametrize("request_, expected", [
    ({"scenario": 9}, "'scenario' must be one of 1, 2, 3"),
    ({"goal": [7.0, 0.0]}, "outside the maze bounds"),
    ({"goal": [1.0]}, "'goal' must be [x, y]"),
    ({"start": [1.95, 0.5, 0.0]}, "into a wall"),
    ({"seed": -1}, "'seed' must be a non-negative integer"),
    ({"speed": 3}, "unknown field 'speed'"),
    ({"scenario": 1, "goal": [0, 0]}, "not both"),
])
def test_reset_answers_bad_requests_with_a_json_error(link, request_, expected):
    with pytest.raises(LinkError) as err:
        link.query(keys.SIM_RESET, request_)
    assert expected in str(err.value)


def test_reset_rejects_non_json(session):
    replies = list(session.get("sim/sim/reset", payload=b"\xff{not json", timeout=5))
    assert len(replies) == 1 and replies[0].err is not None
    body = json.loads(replies[0].err.payload.to_bytes())
    assert body["ok"] is False and "not JSON" in body["error"]


def test_maze_queryable_returns_the_maze(link):
    maze = link.query(keys.SIM_MAZE)
    assert maze["name"] == "paper" and maze["bounds"] == [-5.0, 5.0, -5.0, 5.0]
    assert maze["scenarios"]["3"]["goal"] == [4.5, 4.5]
    assert len(maze["walls"]) > 20 and "+--+" in maze["layout"]


def test_malformed_commands_do_not_stop_the_bridge(session, link):
    link.reset({})
    before = link.query(keys.SIM_STATS)
    pub = session.declare_publisher("sim/cmd_vel")
    wait_for_subscriber(session, "sim/cmd_vel")
    bad = [b"", b"\x00\x01", b"garbage!" * 3, encode_twist(0.1, 0.0)[:30],
           encode_scan(0, np.ones(5, np.float32), angle_min=0, angle_increment=0.1, range_min=0,
                       range_max=1, scan_time=0.1),
           encode_goal(0, 1.0, 2.0)]
    for payload in bad:
        pub.put(payload)
    pub.put(encode_twist(float("nan"), 0.0))
    pub.put(encode_twist(0.1, float("inf")))
    pub.put(encode_twist(9.0, -9.0))
    expected = {"not_cdr": 3, "truncated": 1, "wrong_type": 2, "non_finite": 2, "clipped": 1}

    def rejected() -> dict[str, int]:
        stats = link.query(keys.SIM_STATS)
        return {k: stats["rejected"][k] - before["rejected"][k] for k in stats["rejected"]}

    # every command above handled before the reset: Zenoh does not order a put and a later query
    # of the same session, and a command handled after the reset would answer the step below
    wait_until(lambda: rejected() == expected, "the bridge to count the nine commands")
    link.reset({})
    msg = link.step(0.2, 0.0)  # still serving
    assert msg.scan.stamp_ns > 0
    stats = link.query(keys.SIM_STATS)
    assert rejected() == expected
    assert stats["commands"] - before["commands"] == 4  # two stops, one clipped, one good
    pub.undeclare()


def test_twist_stamped_is_accepted(session, link):
    link.reset({})
    pub = session.declare_publisher("sim/cmd_vel")
    wait_for_subscriber(session, "sim/cmd_vel")
    x0 = link.step(0.2, 0.0).odom.x
    pub.put(encode_twist_stamped(1, 0.2, 0.0))
    x1 = link.receive().odom.x
    assert x1 - x0 == pytest.approx(0.04, abs=1e-3)
    pub.undeclare()


def test_pycdr2_encoded_twist_drives_the_robot(session, link):
    link.reset({})
    pub = session.declare_publisher("sim/cmd_vel")
    wait_for_subscriber(session, "sim/cmd_vel")
    x0 = link.step(0.2, 0.0).odom.x
    pub.put(Twist(Vector3(0.2, 0.0, 0.0), Vector3(0.0, 0.0, 0.0)).serialize())
    assert link.receive().odom.x - x0 == pytest.approx(0.04, abs=1e-3)
    pub.undeclare()


def test_bridge_announces_itself_with_a_liveliness_token(session):
    replies = list(session.liveliness().get("sim/sim/alive", timeout=3))
    assert [str(r.ok.key_expr) for r in replies if r.ok] == ["sim/sim/alive"]


def test_several_environments_in_one_process():
    with BridgeProcess(envs=3, namespace="fleet") as proc:
        s = connect(proc.endpoint)
        try:
            links = [SimLink(s, ns) for ns in keys.env_namespaces("fleet", 3)]
            assert [lk.namespace for lk in links] == ["fleet/0", "fleet/1", "fleet/2"]
            for k, lk in enumerate(links):
                lk.reset({"start": [0.5, 0.5 - 0.3 * k, 0.0]})
            for lk in links:
                lk.send(0.2, 0.0)
            moved = [lk.receive().odom for lk in links]
            assert [round(o.y, 6) for o in moved] == [0.5, 0.2, -0.1]
            links[1].step(0.0, 0.5)
            assert links[0].query(keys.SIM_STATS)["steps"] == 1
            assert links[1].query(keys.SIM_STATS)["steps"] == 2
            for lk in links:
                lk.close()
        finally:
            s.close()


def test_realtime_mode_runs_on_the_clock_and_stale_commands_count_as_zero():
    """Realtime at speed 10: odometry every 0.05 s and a scan every 0.2 s of sim time, sim time
    ten times as fast as the wall clock, and a command that holds for 0.5 s of sim time, then
    counts as zero.

    Checked on stamps (sim time) and order, which load cannot change. The one wall-clock claim,
    the speed, is a ratio over 30 s of sim time (3 s of wall time): never above the clock's, and
    within +-30 % of it when the bridge kept its schedule (its stats say how far behind a starved
    one fell); a busy machine delivers late and then in bursts, which over that window moves the
    ratio a few percent; a bridge that ignored the clock would be off by far more."""
    speed = 10.0
    with BridgeProcess(mode="realtime", speed=speed, namespace="rt") as proc:
        s = connect(proc.endpoint)
        try:
            odoms: list = []
            scans: list[tuple[float, int]] = []  # (wall time received, stamp)
            subs = [s.declare_subscriber("rt/odom", lambda smp: odoms.append(decode_odom(smp.payload.to_bytes()))),
                    s.declare_subscriber("rt/scan", lambda smp: scans.append(
                        (time.monotonic(), decode_scan(smp.payload.to_bytes()).stamp_ns)))]
            wait_until(lambda: len(scans) > 150, "150 scans (30 s of sim time)")
            received = list(scans)
            stamps = [stamp for _, stamp in received]
            # scan and odometry come through two subscriptions, in no order across them: wait for
            # the odometry of the last scan before comparing
            wait_until(lambda: odoms and odoms[-1].stamp_ns >= stamps[-1], "the odometry of the last scan")
            odom_stamps = [o.stamp_ns for o in list(odoms)]
            # realtime publishers drop rather than block when the link is congested (a busy
            # machine): a gap is a whole number of periods, and nearly every one is a single period
            for found, period in ((stamps, 200_000_000), (odom_stamps, 50_000_000)):
                gaps = np.diff(found)
                assert np.all(gaps % period == 0) and np.all(gaps > 0)
                assert np.mean(gaps == period) >= 0.95
            assert set(stamps) <= set(odom_stamps)
            (wall0, sim0), (wall1, sim1) = received[0], received[-1]
            link = SimLink(s, "rt")
            ratio = (sim1 - sim0) * 1e-9 / (wall1 - wall0)
            assert ratio <= speed * 1.3  # never ahead of the clock
            if link.query(keys.SIM_STATS)["max_lag_s"] < 0.3:
                # it kept its schedule (a starved bridge falls behind, and its stats say by how much)
                assert ratio == pytest.approx(speed, rel=0.3)

            wait_for_subscriber(s, "rt/cmd_vel")
            link.send(0.2, 0.0)
            # the bridge answers in order: the command was handled at or before this sim time
            handled = link.query(keys.SIM_STATS)["time_ns"]
            wait_until(lambda: odoms[-1].stamp_ns > handled + 2_000_000_000, "2 s of sim time after the command")
            after = [o for o in list(odoms) if o.stamp_ns > handled - 1_000_000_000]
            moving = [o for o in after if o.v > 0.1]
            assert moving and moving[-1].stamp_ns <= handled + 600_000_000
            # driven for the command's 0.5 s of sim time, then stopped: the 11 ticks of 0.05 s that
            # start within those 0.5 s
            assert (moving[-1].stamp_ns - moving[0].stamp_ns) * 1e-9 == pytest.approx(0.5, abs=0.05)
            assert after[-1].x - after[0].x == pytest.approx(0.2 * 0.55, abs=0.015)
            assert after[-1].v == pytest.approx(0.0, abs=1e-3)
            link.close()
            for sub in subs:
                sub.undeclare()
        finally:
            s.close()


def test_sigterm_closes_the_bridge_cleanly():
    proc = BridgeProcess(namespace="term").start()
    assert proc.alive
    proc.proc.send_signal(signal.SIGINT)
    assert proc.proc.wait(10) == 0
    proc.stop()
    proc2 = BridgeProcess(namespace="term").start()
    assert proc2.stop() == 0
    assert "stopped" in proc2.log_path.read_text()


def test_events_are_never_lost_on_fresh_sessions(bridge):
    """Every new client sees every event: one subscription per link keeps the bridge's order."""
    for _ in range(8):
        s = connect(bridge.endpoint)
        lk = SimLink(s, "sim")
        try:
            lk.reset({})
            events = [lk.step(0.22, 0.0).event for _ in range(40)]
            hits = [e for e in events if e]
            assert len(hits) == 1 and hits[0]["event"] == "collision"
        finally:
            lk.close()
            s.close()
