"""Fit the realism model's parameters to real TurtleBot3 recordings (``hddpg sim --fit-realism BAGS``).

Per bag it reads ``/scan``, ``/odom`` and ``/cmd_vel`` (rosbag2 folders or MCAP files, through
:func:`policy_server.recording.open_recording`) and measures:

- **beams**: the beams of one revolution (2*pi / angle_increment), their scan-to-scan spread, and
  how many a scan lacks (its *deficit*): P(0), P(1), P(2), P(3) and the range of the larger
  deficits of short scans;
- **dropouts**: the share of ranges that are NaN, inf or zero, and the mean length of their runs
  along the scan (a two-state Markov chain along the beams has the same rate and run length);
  the smallest range ever returned (the LDS-02's blind zone);
- **range noise**: while the robot stands still before its first command, the robust spread
  (1.4826 x the median absolute deviation) of each 0.5-degree direction's range across scans,
  divided by that range; the median ratio is the noise per metre of range;
- **scan period**: mean and relative spread of the stamp intervals;
- **odometry**: while standing still, the spread of the yaw rate and the heading's drift (RMS
  of the yaw change over each still period divided by the square root of its length: a random
  walk's rate); the share of messages with a yaw rate above 10 rad/s (spikes) and their size;
- **velocity response**: a first-order lag with dead time, ``tau * dy/dt = k * u(t - d) - y``,
  for the forward speed and the yaw rate: the recorded command ``u`` (held until the next one)
  against the odometry's twist ``y``, by a grid over ``d`` (0 to 0.4 s in 5 ms) and ``tau``
  (10 ms to 1 s), with the gain ``k`` in closed form. The dead time is one latency for both
  axes (the sim has one): it minimises the sum of the two axes' squared errors, each relative
  to its signal's energy; each axis' best own dead time is reported beside it. Commands beyond
  the robot's hardware limits are dropped as bogus.

:func:`fit` returns the numbers; :func:`plot_response` and :func:`plot_beam_counts` draw them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hddpg import config as cfgmod
from hddpg.errors import HddpgError
from hddpg.messages import LASER_SCAN, ODOMETRY, TWIST, TWIST_STAMPED, decode, decode_odom, decode_velocity
from hddpg.overwrite import atomic_output, refuse_existing
from policy_server.recording import open_recording
from sim_bridge.config import SimConfig
from sim_bridge.maze import load_maze

SPIKE_RATE = 10.0
"""A yaw rate above this (rad/s) is a spike, not a motion."""
HARDWARE_LIMITS = (0.26, 1.82)
"""TurtleBot3 Waffle: commands beyond these (m/s, rad/s) are bogus and dropped from the fit."""
DELAYS = np.arange(0.0, 0.4001, 0.005)
TIME_CONSTANTS = np.geomspace(0.01, 1.0, 60)
DEFICIT_CLASSES = 4
"""Deficits 0 .. 3 get a probability each; larger ones are short scans."""


class FitError(HddpgError):
    """A recording lacks what the fit needs."""


@dataclass
class BagData:
    """What the fit reads from one recording."""

    name: str
    scan_stamps: np.ndarray       # s
    beam_counts: np.ndarray       # ranges per scan
    per_revolution: np.ndarray    # 2*pi / angle_increment per scan
    ranges: list[np.ndarray]      # per scan
    angles: list[np.ndarray]      # per scan (rad)
    odom: np.ndarray              # (n, 4): stamp s, v, w, yaw
    cmd: np.ndarray               # (m, 3): log time s, v, w

    @property
    def first_command(self) -> float:
        return float(self.cmd[0, 0]) if len(self.cmd) else math.inf


def read_bag(path: str | Path) -> BagData:
    """The scans, odometry twists and commands of one recording."""
    rec = open_recording(path)
    stamps, counts, per_rev, ranges, angles, odom, cmd = [], [], [], [], [], [], []
    for msg in rec.messages():
        if msg.typename == LASER_SCAN:
            s = decode(msg.data, LASER_SCAN)
            r = np.asarray(s.ranges, dtype=np.float64)
            stamps.append(s.header.stamp.sec + s.header.stamp.nanosec * 1e-9)
            counts.append(len(r))
            per_rev.append(2.0 * math.pi / abs(s.angle_increment))
            ranges.append(r)
            angles.append(s.angle_min + s.angle_increment * np.arange(len(r)))
        elif msg.typename == ODOMETRY:
            o = decode_odom(msg.data)
            odom.append((o.stamp_ns * 1e-9, o.v, o.w, o.yaw))
        elif msg.typename in (TWIST, TWIST_STAMPED):
            c = decode_velocity(msg.data)
            cmd.append((msg.log_time * 1e-9, c.v, c.w))
    if not counts or not odom or not cmd:
        raise FitError(f"{path}: the fit needs LaserScan, Odometry and Twist messages; found "
                       f"{len(counts)} scans, {len(odom)} odometry and {len(cmd)} commands")
    return BagData(Path(path).name, np.array(stamps), np.array(counts), np.array(per_rev), ranges, angles,
                   np.array(odom), np.array(cmd))


def deficits(bag: BagData) -> np.ndarray:
    """Beams each scan lacks from a whole revolution."""
    return np.rint(bag.per_revolution).astype(int) - bag.beam_counts


def fit_beams(bags: list[BagData]) -> dict[str, Any]:
    """Beams per revolution, their spread, and the deficit distribution."""
    per_rev = np.concatenate([b.per_revolution for b in bags])
    d = np.concatenate([deficits(b) for b in bags])
    short = d[d >= DEFICIT_CLASSES]
    counts = np.concatenate([b.beam_counts for b in bags])
    return {"per_revolution": round(float(per_rev.mean()), 2),
            "per_revolution_std": round(float(per_rev.std()), 3),
            "missing_beams": [round(float(np.mean(np.maximum(d, 0) == k)), 4) for k in range(DEFICIT_CLASSES)],
            "short_scan_prob": round(float(np.mean(d >= DEFICIT_CLASSES)), 4),
            "short_scan_missing": [int(short.min()), int(short.max())] if short.size else [],
            "beam_count_range": [int(counts.min()), int(counts.max())],
            "beam_count_median": float(np.median(counts)), "scans": int(len(counts))}


def _runs(mask: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True in a boolean array."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return edges[1::2] - edges[::2]


def fit_dropouts(bags: list[BagData]) -> dict[str, Any]:
    """Rates of NaN, inf and zero ranges, the mean dropout run, and the smallest range."""
    allr = np.concatenate([r for b in bags for r in b.ranges])
    runs = np.concatenate([_runs(~np.isfinite(r) | (r == 0)) for b in bags for r in b.ranges])
    valid = allr[np.isfinite(allr) & (allr > 0)]
    return {"nan": round(float(np.mean(np.isnan(allr))), 4), "inf": round(float(np.mean(np.isinf(allr))), 4),
            "zero": round(float(np.mean(allr == 0)), 4),
            "dropout_prob": round(float(np.mean(~np.isfinite(allr) | (allr == 0))), 4),
            "dropout_run": round(float(runs.mean()), 3) if runs.size else 1.0,
            "smallest_range": round(float(valid.min()), 3)}


def fit_range_noise(bags: list[BagData], bin_deg: float = 0.5) -> dict[str, Any]:
    """Range noise from the scans before the first command: a + b * range."""
    spreads, levels = [], []
    edges = np.deg2rad(np.arange(0.0, 360.0 + bin_deg, bin_deg))
    for bag in bags:
        still = np.flatnonzero(bag.scan_stamps < bag.first_command)
        values: dict[int, list[float]] = {}
        for k in still:
            r, a = bag.ranges[k], np.mod(bag.angles[k], 2.0 * math.pi)
            ok = np.isfinite(r) & (r > 0)
            for b, x in zip(np.digitize(a[ok], edges) - 1, r[ok]):
                values.setdefault(int(b), []).append(float(x))
        for v in values.values():
            v_arr = np.array(v)
            if v_arr.size < 8:
                continue
            med = np.median(v_arr)
            mad = 1.4826 * np.median(np.abs(v_arr - med))
            if med < 8.0:
                spreads.append(mad)
                levels.append(med)
    if len(spreads) < 10:
        raise FitError("range noise: fewer than 10 directions seen steadily before the first command")
    s, r = np.array(spreads), np.array(levels)
    return {"noise_per_m": round(float(np.median(s / r)), 4),
            "median_spread": round(float(np.median(s)), 4), "directions": int(len(s)),
            "still_scans": int(sum(np.sum(b_.scan_stamps < b_.first_command) for b_ in bags))}


def fit_period(bags: list[BagData]) -> dict[str, Any]:
    """Scan period and its relative spread."""
    dt = np.concatenate([np.diff(b.scan_stamps) for b in bags])
    return {"period": round(float(dt.mean()), 5), "period_std": round(float(dt.std()), 5),
            "period_jitter": round(float(dt.std() / dt.mean()), 4), "rate_hz": round(float(1.0 / dt.mean()), 2)}


def fit_odometry(bags: list[BagData]) -> dict[str, Any]:
    """Yaw-rate noise and heading drift standing still, and the spikes."""
    still_odom = [b.odom[b.odom[:, 0] < b.first_command] for b in bags]
    still = np.concatenate([o[:, 2] for o in still_odom])
    walks = [(o[-1, 3] - o[0, 3]) ** 2 / (o[-1, 0] - o[0, 0]) for o in still_odom if len(o) > 1]
    w = np.concatenate([b.odom[:, 2] for b in bags])
    spikes = np.abs(w[np.abs(w) > SPIKE_RATE])
    return {"twist_noise_w": round(float(still.std()), 5),
            "heading_walk": round(math.sqrt(float(np.mean(walks))), 5) if walks else None,
            "still_seconds": round(float(sum(o[-1, 0] - o[0, 0] for o in still_odom if len(o) > 1)), 2),
            "messages": int(w.size),
            "spikes": int(spikes.size), "spike_prob": round(float(spikes.size / w.size), 6),
            "spike_rate": round(float(spikes.mean()), 2) if spikes.size else None,
            "period": round(float(np.mean(np.concatenate([np.diff(b.odom[:, 0]) for b in bags]))), 4)}


def lag_response(cmd_t: np.ndarray, cmd_u: np.ndarray, t: np.ndarray, delay: float,
                 taus: np.ndarray) -> np.ndarray:
    """Unit-gain first-order responses (one column per time constant) at times ``t`` to the
    held commands ``cmd_u`` issued at ``cmd_t`` and taking effect ``delay`` later."""
    events = np.concatenate([cmd_t + delay, t])
    kinds = np.concatenate([np.arange(len(cmd_t)), -1 - np.arange(len(t))])
    order = np.argsort(events, kind="stable")
    y = np.zeros(len(taus))
    u, last = 0.0, events[order[0]]
    out = np.zeros((len(t), len(taus)))
    for k in order:
        now = events[k]
        y = u + (y - u) * np.exp(-(now - last) / taus)
        last = now
        if kinds[k] >= 0:
            u = cmd_u[kinds[k]]
        else:
            out[-1 - kinds[k]] = y
    return out


@dataclass
class LagGrid:
    """One axis' fit over the grid: squared error, gain per (delay, time constant)."""

    sse: np.ndarray
    gain: np.ndarray
    energy: float
    samples: int

    def best(self, i: int) -> int:
        """The best time constant's index at delay index ``i``."""
        return int(np.argmin(self.sse[i]))

    def report(self, i: int) -> dict[str, Any]:
        j = self.best(i)
        own = int(np.argmin(self.sse.min(axis=1)))
        return {"delay": round(float(DELAYS[i]), 3), "time_constant": round(float(TIME_CONSTANTS[j]), 4),
                "gain": round(float(self.gain[i, j]), 4),
                "rms_error": round(math.sqrt(self.sse[i, j] / self.samples), 5),
                "signal_rms": round(math.sqrt(self.energy / self.samples), 5),
                "own_delay": round(float(DELAYS[own]), 3),
                "own_time_constant": round(float(TIME_CONSTANTS[self.best(own)]), 4), "samples": self.samples}


def command_and_response(bag: BagData, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """The bag's commands within the hardware limits, and the odometry (without spikes) from
    the first command on."""
    cmd = bag.cmd[np.abs(bag.cmd[:, axis]) <= HARDWARE_LIMITS[axis - 1]]
    od = bag.odom[(bag.odom[:, 0] >= cmd[0, 0]) & (np.abs(bag.odom[:, 2]) <= SPIKE_RATE)]
    return cmd, od


def lag_grid(bags: list[BagData], axis: int) -> LagGrid:
    """Squared error and gain of the lag model of one axis (1: forward speed, 2: yaw rate)."""
    pairs = [command_and_response(bag, axis) for bag in bags]
    y = np.concatenate([od[:, axis] for _, od in pairs])
    sse = np.zeros((len(DELAYS), len(TIME_CONSTANTS)))
    gain = np.zeros_like(sse)
    for i, d in enumerate(DELAYS):
        yhat = np.concatenate([lag_response(cmd[:, 0], cmd[:, axis], od[:, 0], d, TIME_CONSTANTS)
                               for cmd, od in pairs])
        gain[i] = (yhat * y[:, None]).sum(axis=0) / np.maximum((yhat ** 2).sum(axis=0), 1e-12)
        sse[i] = ((y[:, None] - yhat * gain[i]) ** 2).sum(axis=0)
    return LagGrid(sse, gain, float((y ** 2).sum()), int(len(y)))


def fit_response(bags: list[BagData]) -> dict[str, Any]:
    """One dead time for both axes, and each axis' time constant and gain."""
    v, w = lag_grid(bags, 1), lag_grid(bags, 2)
    joint = v.sse.min(axis=1) / v.energy + w.sse.min(axis=1) / w.energy
    i = int(np.argmin(joint))
    return {"latency": round(float(DELAYS[i]), 3), "v": v.report(i), "w": w.report(i)}


def fit(paths: list[str | Path]) -> dict[str, Any]:
    """Every fitted number of the realism model, from the recordings at ``paths``."""
    if not paths:
        raise FitError("--fit-realism needs at least one recording")
    bags = [read_bag(p) for p in paths]
    return {"recordings": [str(p) for p in paths], "beams": fit_beams(bags), "dropouts": fit_dropouts(bags),
            "range_noise": fit_range_noise(bags), "scan_period": fit_period(bags),
            "odometry": fit_odometry(bags), "response": fit_response(bags)}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_response(bag: BagData, response: dict[str, Any], out: Path, *, seconds: float = 20.0) -> Path:
    """Command, odometry twist and the fitted model's response over the first ``seconds`` of
    driving, forward speed above and yaw rate below."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), dpi=110, sharex=True)
    for ax, axis, name, unit in ((axes[0], 1, "v", "m/s"), (axes[1], 2, "w", "rad/s")):
        cmd, od = command_and_response(bag, axis)
        fitted = response[name]
        t0 = cmd[0, 0]
        keep = od[:, 0] <= t0 + seconds
        model = fitted["gain"] * lag_response(cmd[:, 0], cmd[:, axis], od[keep, 0], response["latency"],
                                              np.array([fitted["time_constant"]]))[:, 0]
        shown = cmd[:, 0] <= t0 + seconds
        ax.step(cmd[shown, 0] - t0, cmd[shown, axis], where="post", color="0.5", lw=1, label="cmd_vel")
        ax.plot(od[keep, 0] - t0, od[keep, axis], ".", color="tab:blue", ms=3, label="odometry twist")
        ax.plot(od[keep, 0] - t0, model, "-", color="tab:red", lw=1.4,
                label=f"model: latency {response['latency'] * 1e3:.0f} ms, tau {fitted['time_constant'] * 1e3:.0f} ms, "
                      f"gain {fitted['gain']:.2f}")
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[1].set_xlabel(f"s after the first command ({bag.name})")
    fig.suptitle("TurtleBot3: command against response", fontsize=11)
    return _save(fig, out)


def plot_beam_counts(bags: list[BagData], simulated: np.ndarray | None, out: Path) -> Path:
    """Histogram of the beams per scan in the recordings (and of a seeded sim run)."""
    plt = _pyplot()
    real = np.concatenate([b.beam_counts for b in bags])
    low = int(min(real.min(), simulated.min() if simulated is not None else real.min()))
    high = int(max(real.max(), simulated.max() if simulated is not None else real.max()))
    bins = np.arange(low - 0.5, high + 1.5)
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    ax.hist(real, bins=bins, density=True, color="tab:blue", alpha=0.6, label=f"recordings ({len(real)} scans)")
    if simulated is not None:
        ax.hist(simulated, bins=bins, density=True, histtype="step", color="tab:red", lw=1.4,
                label=f"realistic sim, seeded ({len(simulated)} scans)")
    ax.set_yscale("log")
    ax.set_xlabel("beams per scan")
    ax.set_ylabel("share of scans (log)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("LDS-02: beams per scan", fontsize=11)
    return _save(fig, out)


def _save(fig: Any, out: Path) -> Path:
    fig.tight_layout()
    with atomic_output(out) as tmp:
        fig.savefig(tmp, format="png")
    _pyplot().close(fig)
    return out


def simulated_beam_counts(config_file: Path, scans: int, seed: int = 1) -> np.ndarray:
    """Beams per scan of ``scans`` seeded scans of the sim under ``config_file``."""
    from sim_bridge.simulator import MazeSim

    maze = load_maze("paper")
    sim = MazeSim(maze, cfgmod.load(SimConfig, [config_file]))
    sim.reset(goal=maze.scenario_goal(1), seed=seed)
    return np.array([len(sim.observe().ranges) for _ in range(scans)])


PRESET = Path(__file__).parent / "configs" / "realistic.yaml"
PLOTS = ("realism_response.png", "realism_beam_counts.png")


def fit_and_plot(paths: list[str | Path], plots: Path | None, *, force: bool = False) -> dict[str, Any]:
    """:func:`fit`, and with ``plots`` the two figures in that folder (refused over existing
    files unless ``force``): command against response of the first recording, and the beam-count
    histogram of the recordings against a seeded run of the preset."""
    if plots is not None:
        for name in PLOTS:
            refuse_existing(plots / name, force, "plot")
    result = fit(paths)
    if plots is not None:
        plots.mkdir(parents=True, exist_ok=True)
        bags = [read_bag(p) for p in paths]
        sim = simulated_beam_counts(PRESET, result["beams"]["scans"])
        result["plots"] = [str(plot_response(bags[0], result["response"], plots / PLOTS[0])),
                           str(plot_beam_counts(bags, sim, plots / PLOTS[1]))]
    return result
