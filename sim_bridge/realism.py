"""The real TurtleBot3's imperfections in the sim: its LDS-02 scans, wheel odometry, command
response and wheel slip (docs/simulator.md, "Realism", has the fitted values and the method).

Four parts, each a set of config keys (:data:`PARTS`) whose defaults are the ideal sim; the
preset ``sim_bridge/configs/realistic.yaml`` sets them to the values measured on the real
recordings, and ``realism.parts`` says which parts are in force. A reset may carry per-episode
values of any of these keys (domain randomisation; :func:`episode_config`).

- **lidar** (:class:`ScanModel`): beams per revolution varying from scan to scan, a random
  phase, beams missing at the start and end of a scan, runs of dropouts (NaN, inf or zero),
  a blind zone, range noise growing with the range, and a jittered scan period.
- **odometry** (:class:`WheelOdometry`): the TurtleBot3's odometry, distance from the wheels
  and heading from its gyro (its yaw rate is noisy at a standstill, its speed is not): a
  distance scale error that random-walks with the distance, a heading random walk in time,
  noise on the published yaw rate and rare bogus yaw-rate spikes.
- **response**: a command latency, a first-order lag and a steady-state gain of the forward
  speed and the yaw rate (the lag is MuJoCo's exact first-order filter on the base servos).
- **slip**: each wheel loses a random share of its speed; the wheel odometry does not see it.

Every draw comes from the episode's seeded generator: the same seed and commands give the same
noise. Episode events (collisions, goal) are decided on the ideal lidar and the true pose.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from hddpg.config import from_dict, to_dict
from hddpg.errors import ConfigError
from hddpg.task import wrap_angle
from sim_bridge.config import LidarConfig, OdomConfig, SimConfig

PARTS: dict[str, tuple[str, ...]] = {
    "lidar": ("lidar.beams", "lidar.noise_per_m", "lidar.per_revolution_std", "lidar.random_phase",
              "lidar.missing_beams", "lidar.short_scan_missing", "lidar.dropout_prob", "lidar.dropout_run",
              "lidar.dropout_value", "lidar.blind_range", "lidar.period_jitter"),
    "odometry": ("odom.scale_error_std", "odom.scale_walk", "odom.heading_walk", "odom.twist_noise_w",
                 "odom.spike_prob", "odom.spike_rate"),
    "response": ("base.latency", "base.time_constant_v", "base.time_constant_w", "base.gain_v", "base.gain_w"),
    "slip": ("base.slip_std",),
}
"""The config keys of each realism part."""
EPISODE_KEYS = tuple(key for keys in PARTS.values() for key in keys)
"""The keys a reset request may set for one episode."""
DROPOUT_VALUES = {"nan": math.nan, "inf": math.inf, "zero": 0.0}


def episode_config(base: SimConfig, overrides: Mapping[str, Any] | None = None) -> SimConfig:
    """``base`` with one episode's realism values (dotted keys of :data:`EPISODE_KEYS`), and the
    keys of every part ``realism.parts`` leaves out back at their defaults. A ConfigError names
    a key that is unknown or a value out of its bounds (:class:`ScanModel` checks how the lidar
    values combine)."""
    tree = to_dict(base)
    for key, value in (overrides or {}).items():
        if key not in EPISODE_KEYS:
            raise ConfigError(f"realism key '{key}' is unknown; expected any of {', '.join(EPISODE_KEYS)}")
        section, name = key.split(".")
        tree[section][name] = value
    defaults = to_dict(SimConfig())
    for part, keys in PARTS.items():
        if part not in base.realism.parts:
            for key in keys:
                section, name = key.split(".")
                tree[section][name] = defaults[section][name]
    return from_dict(SimConfig, tree)


def dropout_mask(n: int, prob: float, run: float, rng: np.random.Generator) -> np.ndarray:
    """Dropouts along ``n`` beams from a two-state Markov chain with stationary rate ``prob`` and
    mean dropout run ``run``: alternating runs of returns and dropouts of geometric lengths."""
    to_drop = prob / (run * (1.0 - prob))   # P(dropout | previous beam returned)
    mean_cycle = 1.0 / to_drop + run
    lengths: list[np.ndarray] = []
    covered = 0
    first_drop = rng.uniform() < prob
    while covered < n:
        pairs = int(n / mean_cycle) + 4
        ok = rng.geometric(to_drop, pairs)
        drop = rng.geometric(1.0 / run, pairs)
        seq = np.stack([drop, ok] if first_drop else [ok, drop], axis=1).reshape(-1)
        lengths.append(seq)
        covered += int(seq.sum())
    seq = np.concatenate(lengths)
    states = np.zeros(len(seq), dtype=bool)
    states[0 if first_drop else 1::2] = True
    return np.repeat(states, seq)[:n]


class ScanModel:
    """An LDS-02's scan geometry and range corruption (the lidar part)."""

    def __init__(self, lc: LidarConfig) -> None:
        self.cfg = lc
        p = lc.missing_beams
        if sum(p) > 1.0 + 1e-9:
            raise ConfigError(f"config key 'lidar.missing_beams': probabilities {p} add up to more than 1")
        self._short = sum(p) < 1.0 - 1e-9 if p else False
        if self._short and (len(lc.short_scan_missing) != 2 or lc.short_scan_missing[0] > lc.short_scan_missing[1]):
            raise ConfigError(f"config key 'lidar.short_scan_missing': {lc.short_scan_missing} is not allowed: "
                              f"expected [low, high] with low <= high, since lidar.missing_beams adds up to "
                              f"{sum(p):g} < 1")
        if lc.dropout_prob > lc.dropout_run / (1.0 + lc.dropout_run):
            raise ConfigError(f"config key 'lidar.dropout_prob': {lc.dropout_prob} is impossible with "
                              f"lidar.dropout_run {lc.dropout_run}: at most run / (1 + run) = "
                              f"{lc.dropout_run / (1 + lc.dropout_run):.3f}")
        self._cumulative = np.cumsum(p) if p else None
        self.varies = bool(lc.per_revolution_std or lc.random_phase or p)
        """True when scans differ in beam count or angles (else the fixed grid of ``beams``)."""
        self.corrupts = bool(lc.noise_per_m or lc.dropout_prob or lc.blind_range)

    def geometry(self, rng: np.random.Generator) -> tuple[float, float, int]:
        """(angle_min, angle_increment, beam count) of the next scan."""
        lc = self.cfg
        per_rev = lc.beams + (rng.normal(0.0, lc.per_revolution_std) if lc.per_revolution_std else 0.0)
        per_rev = max(per_rev, 1.0)
        increment = 2.0 * math.pi / per_rev
        missing = self._missing(rng)
        start = int(rng.integers(0, missing + 1)) if missing else 0
        phase = rng.uniform() if lc.random_phase else 0.0
        count = max(1, int(round(per_rev)) - missing)
        return (start + phase) * increment, increment, count

    def _missing(self, rng: np.random.Generator) -> int:
        if self._cumulative is None:
            return 0
        k = int(np.searchsorted(self._cumulative, rng.uniform(), side="right"))
        if k < len(self._cumulative):
            return k
        low, high = self.cfg.short_scan_missing
        return int(rng.integers(low, high + 1))

    def corrupt(self, ranges: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The published ranges: noise growing with the range, then the blind zone and the
        dropout runs read as ``dropout_value``."""
        lc = self.cfg
        out = ranges.copy()
        hit = np.isfinite(out)
        if lc.noise_per_m:
            out[hit] += (rng.normal(0.0, 1.0, int(hit.sum())) * lc.noise_per_m * out[hit]).astype(np.float32)
        drop = np.zeros(len(out), dtype=bool)
        if lc.blind_range:
            drop |= hit & (out < lc.blind_range)
        if lc.dropout_prob:
            drop |= dropout_mask(len(out), lc.dropout_prob, lc.dropout_run, rng)
        out[drop] = DROPOUT_VALUES[lc.dropout_value]
        return out


class WheelOdometry:
    """The pose as the robot dead-reckons it (the odometry and slip parts): each update takes the
    true motion since the last one, counts its distance as the wheels turned (slip hidden, the
    scale error applied) and its turn as the gyro saw it (with the heading's random walk), and
    integrates them."""

    def __init__(self, oc: OdomConfig, half_separation: float, slips: bool) -> None:
        self.cfg = oc
        self.half = half_separation
        self.active = bool(oc.scale_error_std or oc.scale_walk or oc.heading_walk or slips)
        """False: the published pose is the true one."""
        self.scale = 0.0
        self.true: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.estimate: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def reset(self, pose: tuple[float, float, float], rng: np.random.Generator) -> None:
        """Start from the true pose with a fresh scale error."""
        self.true = self.estimate = pose
        sd = self.cfg.scale_error_std
        self.scale = float(rng.normal(0.0, sd)) if sd else 0.0

    def update(self, pose: tuple[float, float, float], slip: tuple[float, float], dt: float,
               rng: np.random.Generator) -> tuple[float, float, float]:
        """The odometry pose after the robot moved to the true ``pose`` in ``dt`` seconds with
        wheel ``slip``."""
        oc = self.cfg
        x0, y0, yaw0 = self.true
        turn = wrap_angle(pose[2] - yaw0)
        mid = yaw0 + turn / 2.0
        ds = (pose[0] - x0) * math.cos(mid) + (pose[1] - y0) * math.sin(mid)
        self.true = pose
        forward = ((ds - turn * self.half) / (1.0 - slip[0]) + (ds + turn * self.half) / (1.0 - slip[1])) / 2.0
        if oc.scale_walk:
            self.scale += rng.normal(0.0, oc.scale_walk * math.sqrt(abs(forward)))
        forward *= 1.0 + self.scale
        if oc.heading_walk:
            turn += rng.normal(0.0, oc.heading_walk * math.sqrt(dt))
        x, y, yaw = self.estimate
        heading = yaw + turn / 2.0
        self.estimate = (x + forward * math.cos(heading), y + forward * math.sin(heading), wrap_angle(yaw + turn))
        return self.estimate


def published_yaw_rate(w: float, oc: OdomConfig, rng: np.random.Generator) -> float:
    """The yaw rate an odometry message carries: noisy, and now and then a bogus spike."""
    if oc.twist_noise_w:
        w += rng.normal(0.0, oc.twist_noise_w)
    if oc.spike_prob and rng.uniform() < oc.spike_prob:
        w = oc.spike_rate * (1.0 if rng.uniform() < 0.5 else -1.0)
    return w
