"""Offline evaluation: run a bundle's policies over every recorded scan and odometry message,
as fast as possible, through the same controller (scan adapter, observation builder, control
period, safety layer) as the live server.

It is **open loop**: the policy's commands do not move the recorded robot; the robot goes where
its recorded driver took it. So the trajectory's figures (path length, success, closest approach
to the goal, score, minimum obstacle range, lidar collisions) describe the *recording*; only the
actions, the subgoals, their comparison with the recorded ``cmd_vel`` and the safety proxy
describe the *policy*. The report says so (``loop``, ``describes``). The progress checker and
its recoveries are off here: they would react to the recorded driver's progress.

Reports what was used and dropped (and why), the actions the policy would take against the
recorded ``cmd_vel`` (mean absolute error per axis, correlation), the subgoals it proposes, and
the trajectory's metrics: path length, minimum obstacle range, collisions by the lidar rule,
success against the goal and the flat score of SPEC section 3. A plot shows the trajectory
with subgoals and lidar points in the odom frame.

A safety proxy on real data (``safety_proxy``): the share of scans where the commanded motion,
held for the next control period (0.2 s, SPEC section 2), would bring the lidar within ``l_a``
(the collision range) of an obstacle that scan sees, for the policy's commands and, beside it,
for the recorded ``cmd_vel`` answering the same scan. The obstacles are taken as static and
the motion as the arc of constant (v, w), checked at 10 ms intervals.
"""

from __future__ import annotations

import math
import time
from bisect import bisect_right
from pathlib import Path
from typing import Any

import numpy as np

from hddpg.errors import HddpgError
from hddpg.messages import (LASER_SCAN, OCCUPANCY_GRID, ODOMETRY, TF_MESSAGE, TWIST, TWIST_STAMPED, Scan,
                            decode_scan, decode_velocity)
from hddpg.task import distance
from policy_server.bundle import Bundle
from policy_server.config import ServeConfig
from policy_server.controller import NavigationController
from policy_server.recording import Recording, open_recording


PROXY_HORIZON = 0.2
"""s: the control period over which a command is held in the safety proxy."""
LIDAR_OFFSET = -0.064
"""m: the lidar's position on the robot's x axis (TurtleBot3 Waffle), about which the robot turns
from base_footprint."""


OPEN_LOOP = {
    "policy": ["actions", "policy_steps", "subgoals", "comparison", "safety_proxy"],
    "recording": ["path_length", "min_obstacle_range", "lidar_collisions", "success", "closest_to_goal", "score"],
    "note": "open loop: the policy's commands do not move the recorded robot; the recording's figures describe "
            "the path its driver took",
}
"""Which figures of the report describe the policy and which the recording."""


class OfflineError(HddpgError):
    """A recording lacks what offline evaluation needs."""


def _topic(rec: Recording, types: tuple[str, ...], suffix: str) -> str | None:
    found = [t for t, (typ, _) in rec.topics.items() if typ in types]
    named = [t for t in found if t.endswith(suffix)]
    return (named or found or [None])[0]


def _corr(a: np.ndarray, b: np.ndarray) -> float | None:
    if len(a) < 3 or np.std(a) == 0 or np.std(b) == 0:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def evaluate_recording(path: str | Path, bundle_path: str | Path, *, goal: tuple[float, float] | None = None,
                       plot: str | Path | None = None, config: ServeConfig | None = None,
                       stamps: tuple[int, int] | None = None) -> dict[str, Any]:
    """Evaluate ``bundle_path`` on the recording at ``path``; returns the report.

    ``stamps`` limits the evaluation to scans whose header stamps lie in [first, last] (ns),
    for instance the window a live server reported it processed.
    """
    rec = open_recording(path)
    scan_topic = _topic(rec, (LASER_SCAN,), "scan")
    odom_topic = _topic(rec, (ODOMETRY,), "odom")
    cmd_topic = _topic(rec, (TWIST, TWIST_STAMPED), "cmd_vel")
    map_topic = _topic(rec, (OCCUPANCY_GRID,), "map")
    tf_topics = {t: t.endswith("tf_static") for t, (typ, _) in rec.topics.items() if typ == TF_MESSAGE}
    if scan_topic is None or odom_topic is None:
        held = ", ".join(f"{t} ({typ})" for t, (typ, _) in rec.topics.items())
        raise OfflineError(f"{path}: needs a LaserScan and an Odometry topic; it has "
                           f"{held or 'no messages'}")
    opened = time.perf_counter()
    bundle = Bundle.load(bundle_path)
    goal = goal or bundle.manifest.goal
    config = config or ServeConfig()
    config.recovery.enabled = False  # open loop: progress is the recorded driver's, not the policy's
    ctl = NavigationController(bundle, config, goal=goal)
    started = time.perf_counter()
    actions: list[tuple[float, float, float, int]] = []  # (t, v, w, scan stamp) the policy would command
    scans: list[Scan] = []                               # the scans the policy answered, as actions
    recorded: list[tuple[float, float, float, int | None]] = []  # (t, v, w, stamp) the recording commanded
    scan_times: list[float] = []
    subgoals: list[tuple[float, float]] = []
    trajectory: list[tuple[float, float]] = []
    lidar_points: list[np.ndarray] = []
    min_range = math.inf
    used = {t for t in (scan_topic, odom_topic, cmd_topic, map_topic, *tf_topics) if t is not None}
    for msg in rec.messages(used):  # the other topics are not read
        t = msg.log_time * 1e-9
        if msg.topic == odom_topic:
            before = ctl.odom
            ctl.on_odom_payload(msg.data, t)
            if ctl.odom is not before:
                trajectory.append((ctl.odom.x, ctl.odom.y))
        elif msg.topic == scan_topic:
            if stamps is not None and not stamps[0] <= decode_scan(msg.data).stamp_ns <= stamps[1]:
                continue
            cmd = ctl.on_scan_payload(msg.data, t)
            scan_times.append(t)
            if ctl.scans and math.isfinite(ctl.min_range):
                min_range = min(min_range, ctl.min_range)
            if cmd is not None:
                scans.append(decode_scan(msg.data))
                actions.append((t, cmd.v, cmd.w, scans[-1].stamp_ns))
                if cmd.high_ran and cmd.subgoal is not None:
                    subgoals.append(cmd.subgoal)
            if plot is not None and ctl.odom is not None and len(scan_times) % 5 == 1:
                lidar_points.append(_points(msg.data, ctl.odom))
        elif msg.topic == map_topic:
            ctl.on_map_payload(msg.data)  # as the live server takes it (in place here: nothing to keep waiting)
        elif msg.topic in tf_topics:
            ctl.on_tf_payload(msg.data, t, static=tf_topics[msg.topic])
        elif msg.topic == cmd_topic:
            try:
                c = decode_velocity(msg.data)
                recorded.append((t, c.v, c.w, c.stamp_ns))
            except HddpgError:
                ctl.dropped["cmd_vel_malformed"] += 1
    elapsed = time.perf_counter() - started
    pairs = _answers(actions, recorded, scan_times)
    comparison = _compare(pairs) if recorded else {"pairs": 0, "note": "no recorded cmd_vel"}
    proxy = safety_proxy(scans, actions, pairs, ctl.task.collision_range, (ctl.config.max_v, ctl.config.max_w))
    path_length = float(sum(distance(*a, *b) for a, b in zip(trajectory, trajectory[1:])))
    closest = min((distance(x, y, *goal) for x, y in trajectory), default=math.inf)
    report = {
        "recording": str(path), "bundle": str(bundle_path), "goal": list(goal),
        "topics": {"scan": scan_topic, "odom": odom_topic, "cmd_vel": cmd_topic, "map": map_topic,
                   "tf": sorted(tf_topics)},
        "scans_in_recording": rec.topics[scan_topic][1], "odom_in_recording": rec.topics[odom_topic][1],
        "loop": "open", "describes": OPEN_LOOP,
        "scans_used": len(actions), "policy_steps": ctl.steps, "scans_decoded": ctl.scans,
        "dropped": dict(ctl.dropped), "filled": dict(ctl.filled),
        "actions": len(actions), "subgoals_proposed": len(subgoals),
        "subgoals": [[round(x, 3), round(y, 3)] for x, y in subgoals[:200]],
        "comparison": comparison, "safety_proxy": proxy,
        "path_length": round(path_length, 3),
        "min_obstacle_range": None if math.isinf(min_range) else round(min_range, 3),
        "lidar_collisions": ctl.lidar_collisions,
        "success": bool(closest < ctl.task.reach_radius), "closest_to_goal": round(closest, 3),
        "score": round(ctl.score, 3), "scored_steps": ctl.scored_steps,
        "seconds": round(elapsed, 4), "scans_per_s": round(ctl.scans / elapsed, 1) if elapsed > 0 else None,
        "setup_seconds": round(started - opened, 4), **rec.damage_report(),
    }
    if plot is not None:
        report["plot"] = str(_plot(Path(plot), trajectory, subgoals, lidar_points, goal, report))
    return report


def _answers(actions: list[tuple[float, float, float, int]], recorded: list[tuple[float, float, float, int | None]],
             scan_times: list[float]) -> list[tuple[float, float, float, float] | None]:
    """For each policy action, (v, w, recorded v, recorded w) with the recorded command that
    answered the same scan, None when there is none. A TwistStamped stamped with the scan's stamp
    (what ``hddpg serve`` publishes) names its scan; otherwise the answer is told by log time:
    the first cmd_vel after the scan and before the next one, else the one holding from before
    (< 0.5 s), which a recorder that logged the two out of order under load confuses."""
    by_stamp: dict[int, tuple[float, float]] = {}
    for _, v, w, stamp in recorded:
        if stamp is not None:
            by_stamp.setdefault(stamp, (v, w))
    rec_t = [r[0] for r in recorded]
    pairs: list[tuple[float, float, float, float] | None] = []
    for t, v, w, stamp in actions:
        if stamp in by_stamp:
            pairs.append((v, w, *by_stamp[stamp]))
            continue
        k = bisect_right(scan_times, t)
        next_scan = scan_times[k] if k < len(scan_times) else math.inf
        i = bisect_right(rec_t, t)
        if i < len(recorded) and recorded[i][0] <= next_scan:
            pairs.append((v, w, recorded[i][1], recorded[i][2]))
        elif i > 0 and t - recorded[i - 1][0] < 0.5:
            pairs.append((v, w, recorded[i - 1][1], recorded[i - 1][2]))
        else:
            pairs.append(None)
    return pairs


def _compare(answers: list[tuple[float, float, float, float] | None]) -> dict[str, Any]:
    """How the policy's actions compare with the recorded commands answering the same scans."""
    pairs = [a for a in answers if a is not None]
    if not pairs:
        return {"pairs": 0, "note": "no recorded cmd_vel near the scans"}
    p = np.array(pairs)
    return {"pairs": len(pairs),
            "mae_v": round(float(np.mean(np.abs(p[:, 0] - p[:, 2]))), 6),
            "mae_w": round(float(np.mean(np.abs(p[:, 1] - p[:, 3]))), 6),
            "corr_v": _corr(p[:, 0], p[:, 2]), "corr_w": _corr(p[:, 1], p[:, 3])}


def closes_in(scan: Scan, v: float, w: float, collision_range: float, horizon: float = PROXY_HORIZON) -> bool:
    """True when (v, w) held for ``horizon`` brings the lidar within ``collision_range`` of a point
    of ``scan`` (finite, positive ranges), the points static in the lidar frame of the scan."""
    r = scan.ranges.astype(np.float64)
    a = scan.angle_min + scan.angle_increment * np.arange(len(r))
    reach = collision_range + abs(v) * horizon + abs(LIDAR_OFFSET) * min(abs(w) * horizon, 2.0)
    near = np.isfinite(r) & (r > 0) & (r < reach)
    if not near.any():
        return False
    px, py = r[near] * np.cos(a[near]), r[near] * np.sin(a[near])
    t = np.linspace(0.0, horizon, int(round(horizon / 0.01)) + 1)
    yaw = w * t
    if abs(w) > 1e-9:
        bx, by = v / w * np.sin(yaw), v / w * (1.0 - np.cos(yaw))
    else:
        bx, by = v * t, np.zeros_like(t)
    # the lidar sits LIDAR_OFFSET ahead of base_footprint, which is -LIDAR_OFFSET ahead of the lidar
    lx = -LIDAR_OFFSET + bx + LIDAR_OFFSET * np.cos(yaw)
    ly = by + LIDAR_OFFSET * np.sin(yaw)
    d = np.hypot(px[None, :] - lx[:, None], py[None, :] - ly[:, None])
    return bool(d.min() < collision_range)


def safety_proxy(scans: list[Scan], actions: list[tuple[float, float, float, int]],
                 answers: list[tuple[float, float, float, float] | None], collision_range: float,
                 limits: tuple[float, float]) -> dict[str, Any]:
    """The shares of answered scans whose command would close within ``collision_range`` in the
    next control period: the policy's, and the recorded cmd_vel's (clipped to the hardware
    ``limits``, as the robot clips them) where one answered."""
    policy = [closes_in(s, v, w, collision_range) for s, (_, v, w, _) in zip(scans, actions)]
    recorded = [closes_in(s, float(np.clip(a[2], -limits[0], limits[0])), float(np.clip(a[3], -limits[1], limits[1])),
                          collision_range) for s, a in zip(scans, answers) if a is not None]
    return {"horizon_s": PROXY_HORIZON, "collision_range": collision_range, "scans": len(policy),
            "policy_unsafe": int(sum(policy)), "policy_share": round(sum(policy) / len(policy), 5) if policy else None,
            "recorded_scans": len(recorded), "recorded_unsafe": int(sum(recorded)),
            "recorded_share": round(sum(recorded) / len(recorded), 5) if recorded else None}


def _points(data: bytes, odom: Any) -> np.ndarray:
    try:
        scan = decode_scan(data)
    except HddpgError:  # a malformed scan (the controller counted it) has no points to draw
        return np.zeros((0, 2))
    r = scan.ranges.astype(np.float64)
    a = scan.angle_min + scan.angle_increment * np.arange(len(r)) + odom.yaw
    ok = np.isfinite(r) & (r > 0) & (r < 3.5)
    return np.stack([odom.x + r[ok] * np.cos(a[ok]), odom.y + r[ok] * np.sin(a[ok])], axis=1)


def _plot(out: Path, trajectory: list, subgoals: list, points: list, goal: tuple[float, float],
          report: dict[str, Any]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 7), dpi=110)
    if points:
        pts = np.concatenate(points)
        ax.plot(pts[:, 0], pts[:, 1], ".", color="0.6", ms=1.2, label="lidar points")
    if trajectory:
        t = np.array(trajectory)
        ax.plot(t[:, 0], t[:, 1], "-", color="tab:green", lw=1.8, label="trajectory (odom)")
        ax.plot(*t[0], "o", color="tab:blue", ms=8, label="start")
    if subgoals:
        g = np.array(subgoals)
        ax.plot(g[:, 0], g[:, 1], "x", color="tab:purple", ms=7, mew=2, label="subgoals")
    ax.plot(*goal, "*", color="tab:red", ms=16, label="goal")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, odom)")
    ax.set_ylabel("y (m, odom)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(f"{Path(report['recording']).name} (open loop): {report['scans_used']} scans, "
                 f"success={report['success']}, score={report['score']:.0f}", fontsize=10)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
