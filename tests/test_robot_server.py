"""The server on a robot, over Zenoh (issue 35): the deployed configuration stands still at boot,
the e-stop takes ``std_msgs/msg/Bool`` from ROS, the status reads as a ``DiagnosticArray``, goals
end in a ``GoalStatusArray``, the localiser publishes map -> odom on tf, and the policy steps once
per control period against an 11 Hz lidar in a realtime sim."""

from __future__ import annotations

import json
import math
import re
import time

import pytest
from rosbags.typesys import Stores, get_typestore

from conftest import REPO
from hddpg.messages import (GOAL_SUCCEEDED, decode_diagnostics, decode_goal_status, decode_tf, decode_velocity,
                            encode_goal)
from hddpg.zenoh_link import make_config, open_session
from serving import Server
from sim_bridge.process import BridgeProcess
from waiting import wait_until

TEMPLATES = REPO / "deploy" / "templates"
SERVE_YAML = REPO / "policy_server" / "configs" / "default.yaml"   # what deploy pack ships as serve.yaml
MAZE = REPO / "models" / "hddpg_maze"
ROS = get_typestore(Stores.ROS2_HUMBLE)


def ros_bool(value: bool) -> bytes:
    """What `ros2 topic pub /policy/estop std_msgs/msg/Bool` puts on the wire (CDR, by rosbags)."""
    return bytes(ROS.serialize_cdr(ROS.types["std_msgs/msg/Bool"](data=value), "std_msgs/msg/Bool"))


def deployed_arguments() -> list[str]:
    """The flags the systemd unit gives `hddpg serve`, with the values serve.env sets."""
    unit = (TEMPLATES / "hddpg-policy.service").read_text()
    env = dict(line.split("=", 1) for line in (TEMPLATES / "serve.env").read_text().splitlines()
               if line and not line.startswith("#"))
    command = re.search(r"ExecStart=(.*?)\n(?!\s)", unit.replace("\\\n", " "), re.S)[1]
    args = [a for a in command.split() if a.startswith("--") and not a.startswith(("--bundle", "--zenoh-config",
                                                                                       "--config"))]
    return [re.sub(r"\$\{(\w+)\}", lambda m: env[m[1]], a) for a in args]


def test_the_deployed_configuration_has_no_goal():
    args = deployed_arguments()
    assert not any(a.startswith("--goal") for a in args)
    assert "HDDPG_GOAL" not in (TEMPLATES / "serve.env").read_text()


def test_at_boot_the_deployed_server_sends_nothing_that_moves_and_says_it_waits_for_a_goal():
    with BridgeProcess(namespace="", mode="realtime", speed=2.0) as sim:
        srv = Server(*[a for a in deployed_arguments() if not a.startswith("--namespace")], "--config",
                     str(SERVE_YAML), connect_to=sim.endpoint, bundle=MAZE)
        try:
            commands = srv.collect("cmd_vel")
            status = srv.wait_status(lambda st: st["state"] == "no_goal" and st["holding"], "a hold for a goal")
            assert "waiting for a goal" in status["reason"]
            wait_until(lambda: len(commands) >= 1, "the server's stops")
            assert all(decode_velocity(c).v == 0.0 and decode_velocity(c).w == 0.0 for c in commands)
            srv.wait_console("waiting for a goal on goal_pose")
        finally:
            srv.stop()


def test_the_estop_latches_and_clears_with_ros_bools_and_the_status_is_a_diagnostic_array():
    srv = Server(namespace="tb3", bundle=MAZE)
    try:
        diagnostics = srv.collect("policy/diagnostics")

        def diagnostic_after(index: int, estop: bool):
            """The first DiagnosticArray after `index` whose e-stop value is `estop`, with its index."""
            for i, payload in enumerate(list(diagnostics)[index:], start=index):
                (status,) = decode_diagnostics(payload)
                if json.loads(dict(status.values)["estop"]) is estop:
                    return i, status
            return None

        estop = srv.publisher("policy/estop")
        estop.put(ros_bool(True))
        srv.wait_status(lambda st: st["estop"] is True, "the e-stop latched by a Bool true")
        latched, _ = wait_until(lambda: diagnostic_after(0, True), "a DiagnosticArray with the e-stop latched")
        estop.put(ros_bool(False))
        srv.wait_status(lambda st: st["estop"] is False, "the e-stop cleared by a Bool false")
        _, status = wait_until(lambda: diagnostic_after(latched + 1, False),
                               "a DiagnosticArray with the e-stop cleared after the latched one")
        values = dict(status.values)
        assert status.name.startswith("hddpg_policy")
        assert {"state", "pose", "goal", "distance_remaining", "dropped", "recovery"} <= set(values)
    finally:
        srv.stop()


def test_a_goal_in_map_ends_succeeded_and_the_localiser_publishes_map_to_odom():
    with BridgeProcess(namespace="sim", mode="lockstep") as sim:
        session = open_session(make_config(connect=[sim.endpoint]))
        try:
            transforms, outcomes = [], []
            subs = [session.declare_subscriber("sim/tf", lambda s: transforms.extend(decode_tf(s.payload.to_bytes()))),
                    session.declare_subscriber("sim/policy/goal_status",
                                               lambda s: outcomes.append(decode_goal_status(s.payload.to_bytes())))]
            srv = Server(namespace="sim", connect_to=sim.endpoint, bundle=MAZE)
            try:
                srv.wait_status(lambda st: st["map"] is not None, "the sim's map digested")
                goals = srv.publisher("goal_pose")
                goals.put(encode_goal(time.time_ns(), 0.5, 0.5, frame_id="map"))   # where the robot stands
                srv.wait_console("goal set to (0.50, 0.50) in map")  # the lockstep sim steps on the server's commands
                wait_until(lambda: any(o and o[-1].status == GOAL_SUCCEEDED for o in outcomes),
                           "the goal's SUCCEEDED on policy/goal_status")
                wait_until(lambda: any(t.parent == "map" and t.child == "odom" for t in transforms),
                           "map -> odom from the server's localiser on tf")
                assert srv.latest["map_odom"]["source"] == "localizer"
            finally:
                srv.stop()
                for sub in subs:
                    sub.undeclare()
        finally:
            session.close()


@pytest.mark.parametrize("scan_period", [0.09, 0.025])
def test_an_11_hz_or_40_hz_lidar_gives_one_policy_step_per_control_period(scan_period):
    with BridgeProcess(namespace="sim", mode="realtime", speed=2.0,
                       extra_args=("--set", f"lidar.scan_period={scan_period}")) as sim:
        srv = Server("--goal", "-2.5,2.5", namespace="sim", connect_to=sim.endpoint, bundle=MAZE)
        try:
            first = srv.wait_status(lambda st: st["scans"] >= 10 and st["steps"] >= 2, "steps under way")
            last = srv.wait_status(lambda st: st["scans"] >= first["scans"] + int(6 / scan_period),
                                   "six more seconds of scans")
            scans = last["scans"] - first["scans"]
            seconds = (last["last_scan_stamp_ns"] - first["last_scan_stamp_ns"]) * 1e-9
            steps = last["steps"] - first["steps"]
            assert scans == pytest.approx(seconds / scan_period, rel=0.1)   # the lidar's own rate...
            assert steps == pytest.approx(seconds / 0.2, abs=2)            # ...one policy step per 0.2 s
            assert math.isclose(scan_period, 0.09) or scans > 6 * steps
        finally:
            srv.stop()


def test_an_estop_takes_effect_while_the_largest_accepted_map_is_digested():
    """The map is digested in a worker process: the e-stop sent right after it is handled at once,
    while the map is still being digested (the status shows no map yet), and the map comes later."""
    import numpy as np

    from hddpg.messages import encode_grid, encode_odom, encode_scan
    from policy_server.config import ServeConfig

    side = int(math.isqrt(ServeConfig().map.max_cells))
    cells = np.zeros((side, side), dtype=np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    big = encode_grid(0, cells, resolution=0.05, origin=(-50.0, -50.0))
    srv = Server("--goal", "1.0,0.5", bundle=MAZE)
    try:
        odom, scan, estop, maps = (srv.publisher(t) for t in ("odom", "scan", "policy/estop", "map"))
        maps.put(big)
        srv.wait_console("digesting it beside the control loop")
        estop.put(ros_bool(True))
        latched = srv.wait_status(lambda st: st["estop"], "the e-stop latched")
        assert latched["map"] is None            # handled while the map was still being digested
        srv.wait_status(lambda st: st["map"] is not None and st["map"]["cells"] == [side, side], "the map in force")
        odom.put(encode_odom(1, 0.5, 0.5, 0.0, 0.0, 0.0))
        scan.put(encode_scan(1, np.full(360, 2.0, np.float32), angle_min=0.0, angle_increment=2 * math.pi / 360,
                             range_min=0.12, range_max=3.5, scan_time=0.2))
        assert srv.wait_status(lambda st: st["scans"] >= 1, "a scan handled")["state"] == "estop"
    finally:
        srv.stop()
