"""The server says what it is doing: state changes on its console, a warning naming the scan key
when nothing comes, a lockstep sim woken by its first zero command, TwistStamped when asked,
and goals refused in a frame it cannot transform."""

from __future__ import annotations

import json
import math

import numpy as np

from conftest import connect
from hddpg import keys
from hddpg.messages import TWIST_STAMPED, decode, decode_scan, decode_velocity, encode_goal, encode_odom, encode_scan
from policy_server.bundle import Bundle
from policy_server.config import ServeConfig
from policy_server.controller import NavigationController
from serving import BUNDLE, Server
from sim_bridge.process import BridgeProcess
from waiting import wait_until


def _scan(stamp: int) -> bytes:
    return encode_scan(stamp, np.full(360, 2.0, np.float32), angle_min=0.0, angle_increment=2 * math.pi / 360,
                       range_min=0.12, range_max=3.5, scan_time=0.2)


def _stats(session, namespace: str) -> dict:
    for reply in session.get(keys.join(namespace, keys.SIM_STATS), timeout=5):
        if reply.ok is not None:
            return json.loads(reply.ok.payload.to_bytes())
    return {}


def test_a_goal_in_another_frame_is_refused_with_the_reason():
    ctl = NavigationController(Bundle.load(BUNDLE), ServeConfig(), goal=(-2.5, 2.5))
    ok, reason = ctl.on_goal_payload(encode_goal(0, 1.0, -2.0, frame_id="base_link"))
    assert not ok and "'base_link'" in reason and "'map'" in reason and "'odom'" in reason
    assert ctl.goal == (-2.5, 2.5) and ctl.status()["dropped"]["goal_refused"] == 1
    ctl = NavigationController(Bundle.load(BUNDLE), ServeConfig(goal_frames=["odom"]), goal=(-2.5, 2.5))
    assert not ctl.on_goal_payload(encode_goal(0, 1.0, -2.0, frame_id="map"))[0]


def test_state_changes_refusals_and_silence_are_on_the_console():
    srv = Server("--set", "quiet_warning=0.5", namespace="tb3")
    try:
        srv.wait_console("no usable LaserScan on 'tb3/scan'")
        odom, scan, goal, estop = (srv.publisher(t) for t in ("odom", "scan", "goal_pose", "policy/estop"))
        goal.put(encode_goal(0, -2.5, 2.5, frame_id="map"))   # what RViz sends; no map -> odom known yet
        assert "send it in 'odom'" in srv.wait_console("in frame 'map' but no map -> odom")
        goal.put(encode_goal(0, -2.5, 2.5))
        srv.wait_console("goal set to (-2.50, 2.50)")
        odom.put(encode_odom(0, 0.5, 0.5, 0.0, 0.0, 0.0))
        scan.put(_scan(0))
        srv.wait_console("-> running: driving to (-2.5, 2.5) at (0.50, 0.50)")
        estop.put(b"true")
        srv.wait_console("-> estop")
    finally:
        srv.stop()


def test_serve_drives_a_lockstep_sim_that_was_already_waiting_with_twist_stamped():
    with BridgeProcess(namespace="sim", mode="lockstep") as sim:
        s = connect(sim.endpoint)
        try:
            cmds: list[bytes] = []
            scan_stamps: set[int] = set()
            sub = s.declare_subscriber("sim/cmd_vel", lambda smp: cmds.append(smp.payload.to_bytes()))
            scans = s.declare_subscriber("sim/scan", lambda smp: scan_stamps.add(decode_scan(smp.payload.to_bytes()).stamp_ns))
            srv = Server("--goal", "-2.5,2.5", "--twist-stamped", namespace="sim", connect_to=sim.endpoint)
            try:
                # the sim published its first observation before the server existed: the zero
                # command sent with the server's warning about the silence wakes it, and from then
                # on they drive each other
                stats = wait_until(lambda: (st := _stats(s, "sim")).get("steps", 0) >= 20 and st,
                                   "the lockstep sim to take 20 steps")
                assert not any(stats["rejected"].values())
                msg = decode(cmds[-1], TWIST_STAMPED)
                assert msg.header.frame_id == "base_footprint"
                # a command answering a scan carries that scan's stamp (the sim's clock)
                answered = [decode_velocity(c).stamp_ns for c in cmds[1:]]
                assert sum(stamp in scan_stamps for stamp in answered) >= 19, (answered[:5], sorted(scan_stamps)[:5])
                srv.wait_status(lambda st: st["state"] in ("running", "goal_reached") and st["scans"] >= 20,
                                "the server to report driving")
            finally:
                srv.stop()
                sub.undeclare()
                scans.undeclare()
        finally:
            s.close()
