"""Policy server speed: latency from a scan's arrival to the cmd_vel it causes (p50 and p99 over
at least 2 000 scans), ONNX inference per control step against torch for the same actors (a
ratio, in one run), the server's resident memory and its start-up time.

The server runs as its own process (``hddpg serve``); this benchmark publishes scan and odometry
to it over loopback, one scan at a time, and waits for each command. ``latency_*`` is measured
inside the server (arrival in the subscriber callback to the command's publication);
``round_trip_*`` adds both Zenoh hops as seen from here.

``--localize`` measures the server twice in one run, as shipped and with ``--localize``, on the
sim's scan and map at the maze's start (every scan matched against the map), and reports the
localised figures beside the plain ones with their ratio.
"""

from __future__ import annotations

import argparse
import json
import math
import queue
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from hddpg.jsonout import emit
from hddpg.messages import encode_odom, encode_scan
from hddpg.zenoh_link import declare_latched_publisher, free_port, loopback, make_config, open_session
from sim_bridge.config import SimConfig
from sim_bridge.maze import load_maze

DEFAULT_BUNDLE = Path(__file__).resolve().parent.parent / "models" / "hddpg_s1"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench serve``."""
    parser.add_argument("--bundle", type=Path, default=DEFAULT_BUNDLE, help="policy bundle")
    parser.add_argument("--scans", type=int, default=3000, help="scans sent (default 3000)")
    parser.add_argument("--localize", action="store_true",
                        help="also measure the server with --localize (the sim's scans and map), in the same run")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _rss_mb(pid: int) -> tuple[float, float]:
    fields = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        fields[key] = value.strip()
    return int(fields["VmRSS"].split()[0]) / 1024, int(fields["VmHWM"].split()[0]) / 1024


def _inference_ratio(bundle_path: Path, repeats: int = 3000) -> dict[str, float | None]:
    """Per-step inference (one low, one high) with onnxruntime and with torch, same weights."""
    from policy_server.bundle import Bundle

    bundle = Bundle.load(bundle_path)
    rng = np.random.default_rng(0)
    state = rng.uniform(0, 1, (1, 16)).astype(np.float32)
    goal = rng.uniform(-1, 1, (1, 2)).astype(np.float32)
    high = rng.uniform(-4, 4, (1, 4)).astype(np.float32)

    def per_step(fn: object) -> float:
        for _ in range(200):
            fn()  # type: ignore[operator]
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()  # type: ignore[operator]
        return (time.perf_counter() - t0) / repeats * 1e6

    def onnx_step() -> None:
        bundle.low(state, goal)
        if bundle.hierarchical:
            bundle.high(high)

    onnx_us = per_step(onnx_step)
    try:
        import torch

        from export.torch_from_onnx import actors_from_bundle
    except ImportError:
        return {"onnx_step_us": round(onnx_us, 2), "torch_step_us": None, "onnx_to_torch_ratio": None}
    torch.set_num_threads(1)
    actors = actors_from_bundle(bundle_path)
    ts, tg, th = torch.from_numpy(state), torch.from_numpy(goal), torch.from_numpy(high)

    @torch.no_grad()
    def torch_step() -> None:
        actors["low"](ts, tg)
        if "high" in actors:
            actors["high"](th)

    torch_us = per_step(torch_step)
    return {"onnx_step_us": round(onnx_us, 2), "torch_step_us": round(torch_us, 2),
            "onnx_to_torch_ratio": round(onnx_us / torch_us, 3)}


def _sim_scan_and_map() -> tuple[np.ndarray, dict[str, float], bytes]:
    """The ideal lidar's ranges at the paper maze's start, its scan fields, and the maze's map."""
    from sim_bridge.simulator import MazeSim
    from sim_bridge.visuals import map_message

    maze, cfg = load_maze("paper"), SimConfig()
    sim = MazeSim(maze, cfg)
    sim.reset(goal=maze.scenario_goal(1))
    r = sim.observe()
    return r.ranges, r.scan_fields, map_message(maze, cfg.walls.thickness)


def _measure(bundle: Path, scans: int, *, localize: bool) -> dict[str, object]:
    """One server process: start-up, latency over ``scans`` scans, memory."""
    port = free_port()
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "hddpg", "serve", "--bundle", str(bundle),
                             "--goal", "-2.5,2.5", "--namespace", "bench", "--listen", loopback(port),
                             "--json", *(["--localize"] if localize else [])],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert proc.stdout is not None
    ready = json.loads(proc.stdout.readline())
    startup = time.perf_counter() - t0
    assert ready.get("event") == "ready", ready
    session = open_session(make_config(connect=[loopback(port)]))
    cmds: queue.SimpleQueue[float] = queue.SimpleQueue()
    statuses: queue.SimpleQueue[bytes] = queue.SimpleQueue()
    subs = [session.declare_subscriber("bench/cmd_vel", lambda s: cmds.put(time.perf_counter())),
            session.declare_subscriber("bench/policy/status", lambda s: statuses.put(s.payload.to_bytes()))]
    scan_pub = session.declare_publisher("bench/scan", express=True)
    odom_pub = session.declare_publisher("bench/odom", express=True)
    map_pub = None
    if localize:
        sim_ranges, fields, grid = _sim_scan_and_map()
        map_pub = declare_latched_publisher(session, "bench/map")
        map_pub.put(grid)
    else:
        fields = {"angle_min": 0.0, "angle_increment": 2 * math.pi / 360, "range_min": 0.12, "range_max": 3.5,
                  "scan_time": 0.2}
    time.sleep(0.5)
    if localize:  # measure the localising server only: wait until its status says the map came
        deadline = time.monotonic() + 30.0
        while not (json.loads(statuses.get(timeout=max(deadline - time.monotonic(), 0.01)))
                   .get("localization") or {}).get("map"):
            pass
    rng = np.random.default_rng(1)
    rtts = []
    try:
        for k in range(scans + 100):
            stamp = k * 50_000_000
            if localize:
                ranges = sim_ranges
            else:
                ranges = rng.uniform(0.3, 4.0, 360).astype(np.float32)
                ranges[ranges > 3.5] = np.inf
            odom_pub.put(encode_odom(stamp, 0.5 + 1e-4 * (k % 50), 0.5, 0.0, 0.1, 0.0))
            payload = encode_scan(stamp, ranges, **fields)
            while not cmds.empty():
                cmds.get()
            sent = time.perf_counter()
            scan_pub.put(payload)
            got = cmds.get(timeout=5)
            if k >= 100:  # warm-up scans are not counted
                rtts.append(got - sent)
        rss, hwm = _rss_mb(proc.pid)
        time.sleep(0.7)
        status = {}
        while not statuses.empty():
            status = json.loads(statuses.get())
    finally:
        for sub in subs:
            sub.undeclare()
        if map_pub is not None:
            map_pub.undeclare()
        session.close()
        proc.terminate()
        proc.wait(10)
    rt = np.array(rtts) * 1e3
    out: dict[str, object] = {
        "scans": len(rtts),
        "latency_ms_p50": status.get("latency_p50_ms"),
        "latency_ms_p99": status.get("latency_p99_ms"),
        "round_trip_ms_p50": round(float(np.percentile(rt, 50)), 3),
        "round_trip_ms_p99": round(float(np.percentile(rt, 99)), 3),
        "rss_mb": round(rss, 1),
        "peak_rss_mb": round(hwm, 1),
        "startup_s": round(startup, 3),
    }
    if localize:
        out["localization"] = status.get("localization")
    return out


def run(args: argparse.Namespace) -> int:
    """Measure and print the figures."""
    result = _measure(args.bundle, args.scans, localize=False)
    if args.localize:
        loc = _measure(args.bundle, args.scans, localize=True)
        result["localized"] = loc
        result["localized_latency_ratio_p50"] = round(loc["latency_ms_p50"] / result["latency_ms_p50"], 2)  # type: ignore[operator]
    result.update({**_inference_ratio(args.bundle), "bundle": str(args.bundle)})
    emit(result, args.json)
    return 0
