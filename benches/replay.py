"""Replay and offline-evaluation speed on one hour of simulated 5 Hz lidar.

The benchmark drives the simulator in process for ``--scans`` lidar periods (default 18 000 =
one hour at 5 Hz) with odometry at 20 Hz and a command per scan, writes them to MCAP, then
measures (1) ``hddpg replay --max`` throughput in messages per second onto a loopback Zenoh
peer that receives them, and (2) offline evaluation throughput in scans per second
(target: >= 5 000, an hour of lidar in under 4 s).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import threading
import time
from pathlib import Path

from hddpg.jsonout import emit
from hddpg.messages import encode_odom, encode_scan, encode_twist
from hddpg.zenoh_link import free_port, loopback, make_config, open_session
from sim_bridge.maze import load_maze

DEFAULT_BUNDLE = Path(__file__).resolve().parent.parent / "models" / "hddpg_s1"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench replay``."""
    parser.add_argument("--scans", type=int, default=18_000, help="lidar periods recorded (default: one hour)")
    parser.add_argument("--bundle", type=Path, default=DEFAULT_BUNDLE, help="policy bundle for offline evaluation")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def simulated_recording(path: Path, scans: int) -> int:
    """Write ``scans`` lidar periods of a wandering robot in the paper maze to ``path``."""
    from policy_server.recording import McapRecorder
    from sim_bridge.simulator import MazeSim

    maze = load_maze("paper")
    sim = MazeSim(maze)
    fields = sim.scan_message_fields()
    goal = maze.scenario_goal(1)
    rec = McapRecorder(path)
    per_scan = sim.steps_per_control // sim.steps_per_odom
    for k in range(scans):
        v, w = 0.22, 0.9 * math.sin(0.05 * k)
        sim.set_command(v, w)
        for j in range(per_scan):
            sim.advance(sim.steps_per_odom)
            r = sim.end_period() if j == per_scan - 1 else sim.observe_odom()
            t = r.time_ns
            rec.write("/odom", "nav_msgs/msg/Odometry", encode_odom(t, r.pose.x, r.pose.y, r.pose.yaw, r.v, r.w), t, t)
        rec.write("/scan", "sensor_msgs/msg/LaserScan", encode_scan(r.time_ns, r.ranges, **fields), t, t)
        rec.write("/cmd_vel", "geometry_msgs/msg/Twist", encode_twist(v, w), t + 1000, t + 1000)
        if r.event:
            sim.reset(goal=goal)
    rec.close()
    return sum(rec.counts.values())


def run(args: argparse.Namespace) -> int:
    """Measure and print the figures."""
    from policy_server.offline import evaluate_recording
    from policy_server.recording import open_recording
    from policy_server.replay import replay

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "hour.mcap"
        t0 = time.perf_counter()
        messages = simulated_recording(path, args.scans)
        write_s = time.perf_counter() - t0
        recording = open_recording(path)
        port = free_port()
        pub_side = open_session(make_config(listen=[loopback(port)]))
        sub_side = open_session(make_config(connect=[loopback(port)]))
        received = [0]
        lock = threading.Lock()

        def count(_sample: object) -> None:
            with lock:
                received[0] += 1

        sub = sub_side.declare_subscriber("**", count)
        time.sleep(0.5)
        try:
            result = replay(pub_side, recording, rate=None)
            deadline = time.monotonic() + 10
            while received[0] < result["messages"] and time.monotonic() < deadline:
                time.sleep(0.05)
        finally:
            sub.undeclare()
            sub_side.close()
            pub_side.close()
        offline = evaluate_recording(path, args.bundle)
    emit({
        "scans": args.scans, "messages": messages, "recording_write_s": round(write_s, 2),
        "replay_messages_per_s": result["messages_per_s"], "replay_seconds": result["seconds"],
        "replay_received": received[0],
        "offline_scans_per_s": offline["scans_per_s"], "offline_seconds": offline["seconds"],
        "offline_scans_used": offline["scans_used"], "bundle": str(args.bundle),
    }, args.json)
    return 0
