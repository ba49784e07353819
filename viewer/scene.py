"""What the Foxglove layout (:mod:`viewer.layout`) shows, drawn with matplotlib from a recording
of the same keys ``hddpg view`` forwards: for pictures where the Foxglove app cannot run.

The 3D panel seen from above in frame ``map``: the occupancy grid, the 1 m grid layer, the
``odom``, ``base_footprint`` and ``base_scan`` frames from ``tf`` and ``tf_static``, the
LaserScan placed through them, the odometry's pose arrow and path, and the server's markers (goal
and subgoal); beside it the speed and yaw-rate plot and the last policy status. Everything is
decoded from the recorded CDR bytes with the project's codecs, at one instant of the recording.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hddpg import keys
from hddpg.errors import HddpgError
from hddpg.messages import (MARKER_DELETE, MARKER_SPHERE, decode_grid, decode_markers, decode_odom, decode_scan,
                            decode_tf)
from hddpg.overwrite import atomic_output, refuse_existing
from policy_server.recording import open_recording, topic_of

BACKGROUND = "#15151a"
SCAN_COLOUR = "#ff7f0e"


def _rgba(colour: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    return tuple(float(c) for c in colour)  # type: ignore[return-value]


def _compose(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    """Planar pose ``b`` expressed in ``a``'s parent: a * b."""
    x, y, yaw = a
    return (x + b[0] * math.cos(yaw) - b[1] * math.sin(yaw), y + b[0] * math.sin(yaw) + b[1] * math.cos(yaw),
            yaw + b[2])


def scene_at(recording: Path, namespace: str, fraction: float) -> dict[str, Any]:
    """The newest message of each topic at ``fraction`` (0..1) of the recording's duration, the
    odometry path and twist up to then, decoded."""
    if not 0.0 <= fraction <= 1.0:
        raise HddpgError(f"--at {fraction}: expected a fraction of the recording between 0 and 1")
    messages = list(open_recording(recording).messages())
    if not messages:
        raise HddpgError(f"{recording}: holds no message")
    t0, t1 = messages[0].log_time, messages[-1].log_time
    until = t0 + fraction * (t1 - t0)
    topic = {name: topic_of(keys.join(namespace, name)) for name in
             ("map", "scan", "odom", "tf", "tf_static", keys.POLICY_MARKERS, "policy/status")}
    last: dict[str, bytes] = {}
    path: list[tuple[float, float]] = []
    twist: list[tuple[float, float, float]] = []
    for m in messages:
        if m.log_time > until:
            break
        last[m.topic] = m.data
        if m.topic == topic["odom"]:
            o = decode_odom(m.data)
            path.append((o.x, o.y))
            twist.append(((m.log_time - t0) / 1e9, o.v, o.w))
    missing = [name for name in ("map", "scan", "tf", "tf_static") if topic[name] not in last]
    if missing:
        raise HddpgError(f"{recording}: no {', '.join(topic[n] for n in missing)} up to {fraction:.0%} of it; "
                         f"record them (hddpg record --keys '{namespace}/**')")
    frames = {t.child: (t.parent, (t.x, t.y, t.yaw))
              for name in ("tf_static", "tf") for t in decode_tf(last[topic[name]])}
    status = last.get(topic["policy/status"])
    return {"grid": decode_grid(last[topic["map"]]), "scan": decode_scan(last[topic["scan"]]), "frames": frames,
            "markers": decode_markers(last[topic[keys.POLICY_MARKERS]]) if topic[keys.POLICY_MARKERS] in last else [],
            "status": json.loads(status) if status else None, "path": path, "twist": twist,
            "seconds": (until - t0) / 1e9}


def in_map(frames: dict[str, tuple[str, tuple[float, float, float]]], frame: str) -> tuple[float, float, float]:
    """The pose of ``frame`` in ``map`` through the transform tree."""
    pose = (0.0, 0.0, 0.0)
    while frame != "map":
        if frame not in frames:
            raise HddpgError(f"no transform from '{frame}' toward 'map' in tf or tf_static")
        parent, local = frames[frame]
        pose = _compose(local, pose)
        frame = parent
    return pose


def draw_scene(recording: Path, out: Path, *, namespace: str = "sim", fraction: float = 1.0,
               force: bool = False) -> Path:
    """Draw the layout's view of ``recording`` at ``fraction`` of its duration to the PNG ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    refuse_existing(out, force, "picture")
    s = scene_at(recording, namespace, fraction)
    fig = plt.figure(figsize=(13, 8), dpi=100, facecolor=BACKGROUND)
    grid_spec = fig.add_gridspec(2, 2, width_ratios=(2, 1), height_ratios=(1, 1), wspace=0.08, hspace=0.25)
    ax = fig.add_subplot(grid_spec[:, 0], facecolor=BACKGROUND)
    _draw_3d_panel(ax, s)
    _draw_plot(fig.add_subplot(grid_spec[0, 1], facecolor=BACKGROUND), s["twist"])
    _draw_status(fig.add_subplot(grid_spec[1, 1], facecolor=BACKGROUND), s["status"])
    with atomic_output(out) as tmp:
        fig.savefig(tmp, facecolor=BACKGROUND)
    plt.close(fig)
    return out


def _draw_3d_panel(ax: Any, s: dict[str, Any]) -> None:
    g = s["grid"]
    h, w = g.cells.shape
    extent = (g.origin[0], g.origin[0] + w * g.resolution, g.origin[1], g.origin[1] + h * g.resolution)
    shade = np.where(g.cells >= 50, 0.0, np.where(g.cells < 0, 0.5, 0.92))
    ax.imshow(shade, origin="lower", extent=extent, cmap="gray", vmin=0, vmax=1, alpha=0.9, zorder=0)
    for v in range(-5, 6):
        ax.axvline(v, color="#8888aa", lw=0.4, alpha=0.5, zorder=1)
        ax.axhline(v, color="#8888aa", lw=0.4, alpha=0.5, zorder=1)
    frames = s["frames"]
    for name, size, offset in (("odom", 0.35, (4, -12)), ("base_footprint", 0.35, (6, 6)), ("base_scan", 0.2, (6, -14))):
        x, y, yaw = in_map(frames, name)
        ax.plot([x, x + size * math.cos(yaw)], [y, y + size * math.sin(yaw)], color="#e23b3b", lw=2, zorder=6)
        ax.plot([x, x - size * math.sin(yaw)], [y, y + size * math.cos(yaw)], color="#3bc43b", lw=2, zorder=6)
        ax.annotate(name, (x, y), xytext=offset, textcoords="offset points", color="white", fontsize=8, zorder=7)
    scan = s["scan"]
    sx, sy, syaw = in_map(frames, scan.frame_id or "base_scan")
    angles = syaw + scan.angle_min + np.arange(len(scan.ranges)) * scan.angle_increment
    hit = np.isfinite(scan.ranges) & (scan.ranges >= scan.range_min) & (scan.ranges <= scan.range_max)
    ax.scatter(sx + scan.ranges[hit] * np.cos(angles[hit]), sy + scan.ranges[hit] * np.sin(angles[hit]), s=6,
               color=SCAN_COLOUR, zorder=5, label=f"scan ({int(hit.sum())} points)")
    if s["path"]:
        p = np.asarray(s["path"])
        ax.plot(p[:, 0], p[:, 1], "-", color="#1f77b4", lw=1.5, alpha=0.8, zorder=4, label="odom path")
    for m in s["markers"]:
        if m.action == MARKER_DELETE:
            continue
        kind = "subgoal" if m.type == MARKER_SPHERE else "goal"
        ax.add_patch(_disc((m.x, m.y), m.scale[0] / 2, _rgba(m.color), kind))
    x0, x1, y0, y1 = extent
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.tick_params(colors="#bbbbcc", labelsize=8)
    ax.set_title(f"3D (top view, frame map) at {s['seconds']:.1f} s", color="white", fontsize=11, loc="left")
    legend = ax.legend(loc="lower left", fontsize=8, facecolor="#25252c", edgecolor="#44444c")
    for text in legend.get_texts():
        text.set_color("white")


def _disc(centre: tuple[float, float], radius: float, colour: tuple[float, float, float, float],
                      label: str) -> Any:
    """A filled circle patch (a marker seen from above)."""
    from matplotlib.patches import Circle

    return Circle(centre, radius, facecolor=colour, edgecolor="white", lw=0.8, zorder=8, label=label)


def _draw_plot(ax: Any, twist: list[tuple[float, float, float]]) -> None:
    if twist:
        t = np.asarray(twist)
        ax.plot(t[:, 0], t[:, 1], color="#4e9de6", lw=1.2, label="v (m/s)")
        ax.plot(t[:, 0], t[:, 2], color="#f0b440", lw=1.2, label="w (rad/s)")
    ax.set_title("speed and yaw rate (/sim/odom)", color="white", fontsize=10, loc="left")
    ax.tick_params(colors="#bbbbcc", labelsize=8)
    ax.grid(color="#33333a", lw=0.5)
    legend = ax.legend(loc="upper right", fontsize=8, facecolor="#25252c", edgecolor="#44444c")
    for text in legend.get_texts():
        text.set_color("white")


def _draw_status(ax: Any, status: dict[str, Any] | None) -> None:
    ax.set_axis_off()
    ax.set_title("policy status (/sim/policy/status)", color="white", fontsize=10, loc="left")
    if status is None:
        ax.text(0.0, 0.9, "no policy status recorded", color="#bbbbcc", fontsize=9, transform=ax.transAxes)
        return
    shown = {k: status[k] for k in ("state", "goal", "subgoal", "pose", "scans", "high_runs", "commands")
             if k in status}
    lines = [f"{k}: {json.dumps(_rounded(v))}" for k, v in shown.items()]
    ax.text(0.0, 0.95, "\n".join(lines), color="#d8d8e0", fontsize=9, family="monospace", va="top",
            transform=ax.transAxes)


def _rounded(value: Any) -> Any:
    """Floats (in lists too) to 3 decimals, for a status that fits its panel."""
    if isinstance(value, float):
        return round(value, 3)
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    return value
