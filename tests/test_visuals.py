"""tf, tf_static, map, the goal, the subgoal and markers: published for RViz and Foxglove, decoded
with the independent pycdr2 decoder, received by late joiners, and recorded to MCAP."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cdr_types import Odometry, PoseStamped
from cdr_visual_types import MarkerArray, OccupancyGrid, TFMessage, yaw
from conftest import connect
from hddpg import keys
from hddpg.messages import MARKER_CYLINDER, MARKER_DELETE, MARKER_SPHERE
from hddpg.sim_link import SimLink
from hddpg.world import OCCUPIED
from hddpg.zenoh_link import declare_latched_subscriber, free_port, loopback, make_config, open_session
from policy_server.recording import open_recording
from policy_server.visuals import PolicyVisuals
from serving import Server
from sim_bridge.maze import MAP_RESOLUTION, load_maze, maze_world
from sim_bridge.process import BridgeProcess
from viewer.scene import draw_scene, in_map, scene_at
from waiting import flushed_messages, wait_for_route, wait_until

LATCHED = ("tf_static", "map", keys.SIM_GOAL)


def _cell(cells: np.ndarray, origin: tuple[float, float], x: float, y: float, res: float) -> int:
    return int(cells[int((y - origin[1]) // res), int((x - origin[0]) // res)])


def test_the_map_is_the_maze_at_5_cm():
    maze = load_maze("paper")
    world = maze_world(maze, thickness=0.1)
    cells, origin = world.cells, world.origin[:2]
    assert MAP_RESOLUTION <= 0.05 and cells.shape == (204, 204) and origin == (-5.1, -5.1)
    assert _cell(cells, origin, 0.5, 0.5, MAP_RESOLUTION) == 0  # the start cell's centre is free
    assert _cell(cells, origin, -4.99, 0.5, MAP_RESOLUTION) == OCCUPIED  # the outer wall
    for x0, y0, x1, y1 in maze.wall_segments():  # every wall's middle is occupied
        assert _cell(cells, origin, (x0 + x1) / 2, (y0 + y1) / 2, MAP_RESOLUTION) == OCCUPIED
    assert 0.05 < (cells == OCCUPIED).mean() < 0.3


def test_a_late_joiner_gets_tf_static_map_and_goal_and_tf_follows_odom():
    with BridgeProcess(scenario=2) as bridge:
        session = connect(bridge.endpoint)
        got: dict[str, bytes] = {}
        subs = [declare_latched_subscriber(session, keys.join("sim", k),
                                           lambda s: got.setdefault(str(s.key_expr), s.payload.to_bytes()))
                for k in LATCHED]
        link = SimLink(session, "sim")
        try:
            wait_until(lambda: len(got) == len(LATCHED), "tf_static, map and sim/goal from before we joined")
            static = {t.child_frame_id: t for t in TFMessage.deserialize(got["sim/tf_static"]).transforms}
            lidar = static["base_scan"]
            assert lidar.header.frame_id == "base_footprint"
            assert (lidar.transform.translation.x, lidar.transform.translation.y) == pytest.approx((-0.064, 0.0))
            assert lidar.transform.translation.z == pytest.approx(0.172)
            assert static["odom"].header.frame_id == "map" and static["odom"].transform.rotation.w == 1.0
            grid = OccupancyGrid.deserialize(got["sim/map"])
            assert grid.header.frame_id == "map" and grid.info.resolution == pytest.approx(0.05)
            assert (grid.info.width, grid.info.height) == (204, 204) and len(grid.data) == 204 * 204
            assert set(grid.data) == {0, 100}
            goal = PoseStamped.deserialize(got["sim/sim/goal"])
            assert goal.header.frame_id == "odom"
            assert (goal.pose.position.x, goal.pose.position.y) == (-2.5, 4.5)  # scenario 2's target

            tf: list[bytes] = []
            odom: list[bytes] = []
            subs += [session.declare_subscriber("sim/tf", lambda s: tf.append(s.payload.to_bytes())),
                     session.declare_subscriber("sim/odom", lambda s: odom.append(s.payload.to_bytes()))]
            for key in ("sim/tf", "sim/odom"):
                wait_for_route(bridge.endpoint, key)
            link.reset({"scenario": 2})
            for _ in range(5):
                link.step(0.2, 0.5)
            wait_until(lambda: len(tf) >= 6 and len(odom) >= 6, "six tf and odom messages")
            for t_bytes, o_bytes in zip(tf, odom):
                (t,) = TFMessage.deserialize(t_bytes).transforms
                o = Odometry.deserialize(o_bytes)
                assert (t.header.frame_id, t.child_frame_id) == ("odom", "base_footprint")
                assert t.header.stamp == o.header.stamp
                p = o.pose.pose
                assert (t.transform.translation.x, t.transform.translation.y) == (p.position.x, p.position.y)
                assert yaw(t.transform.rotation) == pytest.approx(yaw(p.orientation), abs=1e-9)
        finally:
            link.close()
            for sub in subs:
                sub.undeclare()
            session.close()


def test_policy_visuals_publish_on_change_and_reach_late_joiners():
    port = free_port()
    server = open_session(make_config(listen=[loopback(port)]))
    viewer = open_session(make_config(connect=[loopback(port)]))
    visuals = PolicyVisuals(server, "tb3", frame_id="odom", reach_radius=0.2)
    got: dict[str, list[bytes]] = {keys.POLICY_SUBGOAL: [], keys.POLICY_MARKERS: []}
    subs = []
    try:
        assert visuals.update((-2.5, 2.5), (0.9, 1.2), stamp=7_000_000_000)
        assert not visuals.update((-2.5, 2.5), (0.9, 1.2), stamp=7_200_000_000)  # unchanged: not sent
        assert visuals.update((-2.5, 2.5), (0.9, 1.2), stamp=7_400_000_000, choices=1)  # chosen again: sent
        subs = [declare_latched_subscriber(viewer, keys.join("tb3", k), lambda s, k=k: got[k].append(s.payload.to_bytes()))
                for k in got]
        wait_until(lambda: all(got.values()), "the subgoal and markers published before the viewer came")
        sub = PoseStamped.deserialize(got[keys.POLICY_SUBGOAL][0])
        assert (sub.pose.position.x, sub.pose.position.y) == (0.9, 1.2) and sub.header.frame_id == "odom"
        assert (sub.header.stamp.sec, sub.header.stamp.nanosec) == (7, 400_000_000)   # the latest
        marks = {m.ns: m for m in MarkerArray.deserialize(got[keys.POLICY_MARKERS][0]).markers}
        goal, subgoal = marks["goal"], marks["subgoal"]
        assert goal.type == MARKER_CYLINDER and (goal.pose.position.x, goal.pose.position.y) == (-2.5, 2.5)
        assert goal.scale.x == pytest.approx(0.4) and goal.header.frame_id == "odom"
        assert subgoal.type == MARKER_SPHERE and (subgoal.pose.position.x, subgoal.pose.position.y) == (0.9, 1.2)
        assert visuals.update((-2.5, 2.5), None, stamp=8_000_000_000)  # a flat policy: the subgoal is deleted
        wait_until(lambda: len(got[keys.POLICY_MARKERS]) == 2, "the markers without a subgoal")
        marks = {m.ns: m for m in MarkerArray.deserialize(got[keys.POLICY_MARKERS][1]).markers}
        assert marks["subgoal"].action == MARKER_DELETE and len(got[keys.POLICY_SUBGOAL]) == 1
    finally:
        for s in subs:
            s.undeclare()
        visuals.close()
        viewer.close()
        server.close()


def test_a_served_run_records_robot_scan_maze_and_subgoals_to_mcap(tmp_path: Path):
    out = tmp_path / "run.mcap"
    with BridgeProcess() as bridge:
        rec = subprocess.Popen([sys.executable, "-m", "hddpg", "record", "--keys", "sim/**", "--out", str(out),
                                "--connect", bridge.endpoint, "--json"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
        assert json.loads(rec.stdout.readline())["event"] == "ready", rec.stderr.read()
        wait_for_route(bridge.endpoint, "sim/scan")
        server = Server("--goal", "-2.5,2.5", namespace="sim", connect_to=bridge.endpoint)
        try:
            wanted = ["/sim/tf_static", "/sim/map", "/sim/sim/goal", "/sim/policy/subgoal", "/sim/policy/markers"]

            def enough() -> bool:
                topics = [t for t, _ in flushed_messages(out)]
                return all(t in topics for t in wanted) and topics.count("/sim/tf") >= 20
            wait_until(enough, f"{wanted} and 20 tf messages in the recording")
        finally:
            server.stop()
            rec.send_signal(signal.SIGINT)
            rec.communicate(timeout=20)
    recording = open_recording(out)
    types = {t: typ for t, (typ, _) in recording.topics.items()}
    assert types["/sim/tf"] == types["/sim/tf_static"] == "tf2_msgs/msg/TFMessage"
    assert types["/sim/map"] == "nav_msgs/msg/OccupancyGrid" and types["/sim/scan"] == "sensor_msgs/msg/LaserScan"
    assert types["/sim/policy/markers"] == "visualization_msgs/msg/MarkerArray"
    assert types["/sim/policy/subgoal"] == types["/sim/sim/goal"] == "geometry_msgs/msg/PoseStamped"
    last: dict[str, bytes] = {}
    for m in recording.messages():
        if m.topic == "/sim/tf" and TFMessage.deserialize(m.data).transforms[0].child_frame_id != "base_footprint":
            last["server's map -> odom"] = m.data   # the server's localiser publishes on tf too
            continue
        last[m.topic] = m.data
    assert TFMessage.deserialize(last["/sim/tf"]).transforms[0].child_frame_id == "base_footprint"
    (corrected,) = TFMessage.deserialize(last["server's map -> odom"]).transforms
    assert (corrected.header.frame_id, corrected.child_frame_id) == ("map", "odom")
    assert OccupancyGrid.deserialize(last["/sim/map"]).info.resolution == pytest.approx(0.05)
    subgoal = PoseStamped.deserialize(last["/sim/policy/subgoal"]).pose.position
    marks = {m.ns: m.pose.position for m in MarkerArray.deserialize(last["/sim/policy/markers"]).markers}
    assert (marks["goal"].x, marks["goal"].y) == (-2.5, 2.5)
    assert (marks["subgoal"].x, marks["subgoal"].y) == (subgoal.x, subgoal.y)
    assert math.hypot(subgoal.x, subgoal.y) < 7.1  # inside the maze
    # what the Foxglove layout shows, drawn from this recording without Foxglove
    scene = scene_at(out, "sim", 1.0)
    assert set(scene["frames"]) == {"odom", "base_footprint", "base_scan"} and scene["grid"].cells.shape == (204, 204)
    x, y, _ = in_map(scene["frames"], "base_scan")
    robot = TFMessage.deserialize(last["/sim/tf"]).transforms[0].transform.translation
    assert math.hypot(x - robot.x, y - robot.y) == pytest.approx(0.064, abs=1e-6)
    assert draw_scene(out, tmp_path / "view.png").stat().st_size > 20_000
