"""``hddpg view``: a real Foxglove WebSocket client connects, sees the sim's channels advertised with
their ROS 2 schemas, subscribes, and decodes what comes.

foxglove-sdk's server speaks the Foxglove WebSocket protocol under the subprotocol name
``foxglove.sdk.v1`` (the same protocol as ``foxglove.websocket.v1``, renamed; it refuses the old
name with HTTP 400), which current Foxglove apps offer."""

from __future__ import annotations

import json
import socket
import struct
from typing import Any

import pytest
from websockets.sync.client import connect as ws_connect

from cli_run import hddpg, one_line_error
from conftest import REPO, connect
from hddpg.child import ChildCommand
from hddpg.messages import decode_grid, decode_odom, decode_scan, decode_tf
from hddpg.sim_link import SimLink
from hddpg.zenoh_link import free_port, loopback
from sim_bridge.process import BridgeProcess
from waiting import wait_for_route, wait_until

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01


class FoxgloveClient:
    """The client side of the Foxglove WebSocket protocol, as much as the test needs."""

    def __init__(self, ws: Any) -> None:
        self.ws = ws
        assert ws.subprotocol == SUBPROTOCOL
        self.channels: dict[str, dict[str, Any]] = {}
        self.server_info: dict[str, Any] = {}
        self.messages: dict[int, list[bytes]] = {}

    def pump(self) -> None:
        """Read what the server sent in the next 0.1 s."""
        try:
            frame = self.ws.recv(timeout=0.1)
        except TimeoutError:
            return
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg["op"] == "serverInfo":
                self.server_info = msg
            elif msg["op"] == "advertise":
                self.channels.update({c["topic"]: c for c in msg["channels"]})
        elif frame[0] == MESSAGE_DATA:
            sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
            self.messages.setdefault(sub_id, []).append(bytes(frame[13:]))

    def until(self, condition, what: str) -> Any:
        def check() -> Any:
            self.pump()
            return condition()
        return wait_until(check, what, poll=0)

    def subscribe(self, topics: list[str]) -> dict[str, int]:
        """Subscribe to ``topics``; their subscription ids."""
        subs = {topic: i + 1 for i, topic in enumerate(topics)}
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": sid, "channelId": self.channels[topic]["id"]} for topic, sid in subs.items()]}))
        return subs


def test_a_foxglove_client_sees_the_sim_live_with_ros2_schemas():
    port = free_port()
    with BridgeProcess() as bridge:
        view = ChildCommand(["view", "--json", "--connect", bridge.endpoint, "--namespace", "sim",
                             "--port", str(port)])
        session = connect(bridge.endpoint)
        link = SimLink(session, "sim")
        try:
            view.start()
            assert view.ready["url"] == f"ws://localhost:{port}" and view.ready["keys"] == "sim/**"
            for key in ("sim/scan", "sim/odom", "sim/tf"):
                wait_for_route(bridge.endpoint, key)
            link.reset({})
            link.step(0.1, 0.0)
            with ws_connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=10) as ws:
                client = FoxgloveClient(ws)
                wanted = ["/sim/scan", "/sim/odom", "/sim/tf", "/sim/tf_static", "/sim/map"]
                client.until(lambda: all(t in client.channels for t in wanted), f"{wanted} advertised")
                assert client.server_info["name"] == "hddpg view"
                scan_ch = client.channels["/sim/scan"]
                assert (scan_ch["encoding"], scan_ch["schemaName"], scan_ch["schemaEncoding"]) == (
                    "cdr", "sensor_msgs/msg/LaserScan", "ros2msg")
                assert "float32[] ranges" in scan_ch["schema"]
                assert client.channels["/sim/map"]["schemaName"] == "nav_msgs/msg/OccupancyGrid"
                assert client.channels["/sim/sim/events"]["encoding"] == "json"

                subs = client.subscribe(wanted)
                # the map was published once, before the viewer started: it comes again on subscribing
                client.until(lambda: subs["/sim/map"] in client.messages and subs["/sim/tf_static"] in client.messages,
                             "the latched map and tf_static after subscribing")
                for _ in range(3):
                    link.step(0.15, 0.3)
                client.until(lambda: all(len(client.messages.get(subs[t], [])) >= 3 for t in wanted[:3]),
                             "three live scans, odometries and tf")
                grid = decode_grid(client.messages[subs["/sim/map"]][0])
                assert grid.resolution == pytest.approx(0.05) and grid.cells.shape == (204, 204)
                scan = decode_scan(client.messages[subs["/sim/scan"]][-1])
                assert scan.frame_id == "base_scan" and len(scan.ranges) == 360
                for o_bytes, t_bytes in zip(client.messages[subs["/sim/odom"]], client.messages[subs["/sim/tf"]]):
                    odom, (tf,) = decode_odom(o_bytes), decode_tf(t_bytes)
                    assert (tf.parent, tf.child) == ("odom", "base_footprint") and (tf.x, tf.y) == (odom.x, odom.y)
                assert {t.child for t in decode_tf(client.messages[subs["/sim/tf_static"]][0])} == {"odom", "base_scan"}
        finally:
            link.close()
            session.close()
            assert view.stop() == 0, view.log_tail()


def test_view_refuses_a_port_in_use_with_one_line():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = hddpg("view", "--port", str(port), "--listen", loopback(free_port()))
    one_line_error(r, "Foxglove WebSocket server", str(port))


def test_the_shipped_layout_is_the_one_view_writes_for_the_sim(tmp_path):
    shipped = json.loads((REPO / "docs" / "foxglove_layout.json").read_text())
    r = hddpg("view", "--namespace", "sim", "--layout", str(tmp_path / "sim.json"), "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "sim.json").read_text()) == shipped
    text = json.dumps(shipped)
    for topic in ("/sim/map", "/sim/scan", "/sim/policy/markers", "/sim/odom", "/sim/policy/status"):
        assert f'"{topic}' in text
    r = hddpg("view", "--namespace", "tb3_0", "--layout", str(tmp_path / "sim.json"))
    one_line_error(r, "sim.json", "already exists")
