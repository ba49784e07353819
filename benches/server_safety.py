"""The policy server's safety figures (docs/safety.md), measured on ``hddpg serve`` in a process of
its own, fed over loopback as a robot would feed it (odometry at 20 Hz, scans at 5 Hz):

- ``feed_loss_zero_s``: from the last message of a feed that stops (a scan and its odometry) to
  the first zero command (``stale_after`` plus at most one watchdog period is the promise);
- ``jump_drive_s`` / ``backwards_drive_s``: from the first message of an odometry jump (a reset
  to another pose; a restart whose stamps begin again at zero) to the first command that moves
  the robot again, and ``*_reacquire_s``, the part the odometry filter took;
- a flood of ``--flood`` scans published as fast as Zenoh takes them: how many were handled and
  superseded, and ``flood_lag_s``, from the flood's last publication to the last command;
- the largest map the server accepts (``map.max_cells``) published while the robot drives:
  ``map_command_gap_s``, the longest gap between commands while it is digested (against
  ``map_normal_gap_s`` before it), ``map_digest_s``, from its publication to its use, and
  ``map_estop_s``, from an e-stop sent while it is digested to the zero command.
"""

from __future__ import annotations

import argparse
import math
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from hddpg import keys
from hddpg.messages import decode_velocity, encode_bool, encode_grid, encode_odom, encode_scan
from hddpg.polling import wait_for as _wait
from hddpg.zenoh_link import free_port, loopback, make_config, open_session
from policy_server.config import ServeConfig
from policy_server.process import ServerProcess

DEFAULT_BUNDLE = Path(__file__).resolve().parent.parent / "models" / "hddpg_s1"
ODOM_PERIOD, SCAN_EVERY = 0.05, 4  # 20 Hz odometry, a scan with every fourth


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench safety``."""
    parser.add_argument("--bundle", type=Path, default=DEFAULT_BUNDLE, help="policy bundle")
    parser.add_argument("--flood", type=int, default=20_000, help="scans in the flood (default 20000)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


class _Feed:
    """A robot's feed into the server, and the commands and status coming back."""

    def __init__(self, session: Any, namespace: str) -> None:
        import json

        import zenoh

        block = zenoh.CongestionControl.BLOCK
        self._session, self._namespace = session, namespace
        self.odom = session.declare_publisher(keys.join(namespace, "odom"), congestion_control=block)
        self.scan = session.declare_publisher(keys.join(namespace, "scan"), congestion_control=block)
        self.commands: list[tuple[float, float, float]] = []  # (arrival, v, w)
        self.status: dict[str, Any] = {}

        def on_cmd(s: zenoh.Sample) -> None:
            c = decode_velocity(s.payload.to_bytes())
            self.commands.append((time.perf_counter(), c.v, c.w))

        self._subs = [session.declare_subscriber(keys.join(namespace, "cmd_vel"), on_cmd),
                      session.declare_subscriber(keys.join(namespace, "policy/status"),
                                                 lambda s: setattr(self, "status", json.loads(s.payload.to_bytes())))]
        _wait(lambda: self.odom.matching_status.matching and self.scan.matching_status.matching, "the server's routes")

    @staticmethod
    def scan_payload(stamp: int) -> bytes:
        """A 360-beam LaserScan, every range 2 m, stamped ``stamp``."""
        return encode_scan(stamp, np.full(360, 2.0, np.float32), angle_min=0.0, angle_increment=2 * math.pi / 360,
                           range_min=0.12, range_max=3.5, scan_time=0.2)

    def stream(self, seconds: float, *, x: float, y: float, t0_ns: int) -> float:
        """Odometry at (x, y) and scans for ``seconds`` at the robot's rates, ending with a scan;
        the time of the last publication."""
        n = int(seconds / ODOM_PERIOD) // SCAN_EVERY * SCAN_EVERY + 1
        start = time.perf_counter()
        for k in range(n):
            stamp = t0_ns + int(k * ODOM_PERIOD * 1e9)
            self.odom.put(encode_odom(stamp, x, y, 0.0, 0.0, 0.0))
            if k % SCAN_EVERY == 0:
                self.scan.put(self.scan_payload(stamp))
            sent = time.perf_counter()
            time.sleep(max(0.0, start + (k + 1) * ODOM_PERIOD - sent))
        return sent

    def first_command(self, after: float, moving: bool, what: str) -> float:
        """Arrival time of the first command after ``after`` that moves (or stops) the robot."""
        def found() -> float | None:
            return next((t for t, v, w in list(self.commands)
                         if t > after and ((v, w) != (0.0, 0.0)) == moving), None)
        return _wait(found, what)

    def put(self, topic: str, payload: bytes) -> None:
        """One sample on ``topic`` under the feed's namespace."""
        self._session.put(keys.join(self._namespace, topic), payload)

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self.odom.undeclare()
        self.scan.undeclare()




def _jump(feed: _Feed, *, x: float, y: float, t0_ns: int, label: str) -> dict[str, float]:
    """Stream where the robot is, then jump; the time to drive again and the filter's share."""
    feed.stream(1.0, x=0.5, y=0.5, t0_ns=t0_ns)
    before = feed.status.get("reacquisitions", 0)
    sent = time.perf_counter()
    feed.stream(1.5, x=x, y=y, t0_ns=0 if label == "backwards" else t0_ns + 1_000_000_000)
    drive = feed.first_command(sent, True, f"driving after the {label} jump")
    st = _wait(lambda: feed.status if feed.status.get("reacquisitions", 0) > before else None, "the re-acquisition")
    return {f"{label}_drive_s": round(drive - sent, 4),
            f"{label}_reacquire_s": st["last_reacquisition"]["after_s"]}


@contextmanager
def _served(bundle: Path, *settings: str) -> Iterator[_Feed]:
    """A server of its own (goal S1) and a feed into it."""
    port = free_port()
    extra = ("--goal", "-2.5,2.5", "--set", "quiet_warning=600", *(a for kv in settings for a in ("--set", kv)))
    with ServerProcess(bundle, namespace="bench", listen=[loopback(port)], extra_args=extra):
        session = open_session(make_config(connect=[loopback(port)]))
        feed = _Feed(session, "bench")
        try:
            yield feed
        finally:
            feed.close()
            session.close()


def _flood(feed: _Feed, n: int) -> dict[str, Any]:
    """Odometry once, then ``n`` scans as fast as Zenoh takes them; the watchdog is off (a long
    ``stale_after``), so every command answers a scan."""
    feed.odom.put(encode_odom(10**9, 0.5, 0.5, 0.0, 0.0, 0.0))
    scans = [feed.scan_payload(10**9 + k) for k in range(n)]  # distinct stamps: a repeated scan is not answered
    t0 = time.perf_counter()
    for payload in scans:
        feed.scan.put(payload)
    end = time.perf_counter()

    def handled() -> dict[str, Any] | None:
        st = feed.status
        done = st.get("scans", 0) + st.get("dropped", {}).get("scan_superseded", 0) >= n
        return st if done else None

    st = _wait(handled, "the flood to be handled")
    _wait(lambda: feed.commands and time.perf_counter() - feed.commands[-1][0] > 1.0, "the commands to stop")
    return {"flood_scans": n, "flood_publish_s": round(end - t0, 3), "flood_handled": st["scans"],
            "flood_superseded": st["dropped"].get("scan_superseded", 0),
            "flood_lag_s": round(max(t for t, _, _ in feed.commands) - end, 4),
            "flood_latency_p99_ms": st["latency_p99_ms"]}


def _map_change(feed: _Feed) -> dict[str, Any]:
    """Drive, publish the largest accepted map, send an e-stop while it is digested (a
    ``std_msgs/msg/Bool`` true); the gaps between commands, the digest's time, the e-stop's delay."""
    import threading

    side = int(math.isqrt(ServeConfig().map.max_cells))
    cells = np.zeros((side, side), dtype=np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    big = encode_grid(0, cells, resolution=0.05, origin=(-side * 0.025, -side * 0.025))
    driving = threading.Thread(target=feed.stream, kwargs={"seconds": 8.0, "x": 0.5, "y": 0.5, "t0_ns": 60 * 10**9})
    driving.start()
    time.sleep(2.0)
    before = [t for t, _, _ in feed.commands]
    sent = time.perf_counter()
    feed.put("map", big)
    time.sleep(0.3)
    stop_sent = time.perf_counter()
    feed.put("policy/estop", encode_bool(True))
    stopped = feed.first_command(stop_sent, False, "the zero command after the e-stop")
    still_digesting = feed.status.get("map") is None
    digested = _wait(lambda: feed.status.get("map") is not None and time.perf_counter(), "the map in force", timeout=60)
    driving.join()
    during = [t for t, _, _ in feed.commands if sent <= t <= digested]
    normal = np.diff([t for t in before if t > before[-1] - 1.5]) if len(before) > 2 else np.zeros(1)
    return {"map_cells": side * side, "map_payload_mb": round(len(big) / 2**20, 1),
            "map_digest_s": round(digested - sent, 3),
            "map_normal_gap_s": round(float(normal.max()), 3),
            "map_command_gap_s": round(float(np.diff([sent, *during]).max()) if during else math.inf, 3),
            "map_estop_s": round(stopped - stop_sent, 4), "map_estop_while_digesting": still_digesting}


def measure(args: argparse.Namespace) -> dict[str, Any]:
    """The figures, as ``hddpg bench safety --json`` prints them with the sim's (:mod:`benches.safety`)."""
    result: dict[str, Any] = {"bundle": str(args.bundle), "stale_after_s": ServeConfig().stale_after}
    with _served(args.bundle) as feed:
        last = feed.stream(2.0, x=0.5, y=0.5, t0_ns=10**9)
        result["feed_loss_zero_s"] = round(feed.first_command(last, False, "the stop after feed loss") - last, 4)
        result |= _jump(feed, x=2.5, y=-1.5, t0_ns=20 * 10**9, label="jump")
        result |= _jump(feed, x=0.5, y=0.5, t0_ns=40 * 10**9, label="backwards")
    with _served(args.bundle, "stale_after=600") as feed:
        result |= _flood(feed, args.flood)
    with _served(args.bundle, "map.on_disagreement=ignore", "recovery.enabled=false") as feed:
        result |= _map_change(feed)
    return result
