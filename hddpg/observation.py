"""The scan adapter and the observation builder (SPEC section 2, "Observations").

One scan's path through the stack: :func:`hddpg.messages.decode_scan` -> :func:`pick_beams`
(any LaserScan -> the 10 beams from -90 to +90 degrees) -> :func:`low_observation` -> actor.
The trainer, the policy server and offline evaluation all call these functions, so the same
messages give bit-identical observations everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from hddpg.messages import Odom, Scan
from hddpg.task import heading_to, distance

LOW_TAIL = ("prev_v", "prev_w", "subgoal_heading", "subgoal_distance", "goal_x", "goal_y")
"""The low-level state's columns after the beams (``n_beams`` of them, 10 in the paper), in order."""
HIGH_COLUMNS = ("x", "y", "goal_x", "goal_y")
"""High-level state: robot (x, y), final goal (x, y)."""
HIGH_DIM = len(HIGH_COLUMNS)
HIGH_POSITION = slice(HIGH_COLUMNS.index("x"), HIGH_COLUMNS.index("y") + 1)
"""The robot's (x, y) in a high-level state."""
HIGH_GOAL = slice(HIGH_COLUMNS.index("goal_x"), HIGH_COLUMNS.index("goal_y") + 1)
"""The final goal's (x, y) in a high-level state."""


@dataclass(frozen=True)
class ObservationSpec:
    """How a scan becomes the beams of the observation."""

    n_beams: int = 10
    fov_min_deg: float = -90.0
    fov_max_deg: float = 90.0
    range_max: float = 3.5
    """Ranges are clipped to this and divided by it; missing returns read as this (m)."""
    beam_tolerance: float = 1.5
    """A target angle with no beam within this many increments is a gap (reads as range_max)."""
    beam_mode: str = "nearest"
    """How a beam is picked for each angle: ``nearest``, the beam nearest it (the paper's 10
    measurements; the one mode, named in manifests)."""
    beam_angles: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.beam_mode != "nearest":
            raise ValueError(f"beam_mode must be 'nearest', got {self.beam_mode!r}")
        angles = np.deg2rad(np.linspace(self.fov_min_deg, self.fov_max_deg, self.n_beams))
        object.__setattr__(self, "beam_angles", angles)

    @property
    def low_dim(self) -> int:
        """Size of the low-level state built with this spec."""
        return self.n_beams + len(LOW_TAIL)

    @property
    def low_columns(self) -> tuple[str, ...]:
        """The names of the low-level state's columns: ``beam_0`` .. then :data:`LOW_TAIL`."""
        return (*(f"beam_{i}" for i in range(self.n_beams)), *LOW_TAIL)

    def column(self, name: str) -> int:
        """The index of a named column of the low-level state (``subgoal_heading``, ...)."""
        return self.n_beams + LOW_TAIL.index(name)

    @property
    def goal_columns(self) -> slice:
        """The final goal's (x, y) in a low-level state."""
        return slice(self.column("goal_x"), self.column("goal_y") + 1)

    def low_bounds(self, v_max: float, w_max: float) -> tuple[np.ndarray, np.ndarray]:
        """Each low-level column's (lowest, highest) value, float32: beams in [0, 1], the previous
        command within the policy limits, the heading in [-pi, pi], the distance >= 0, the goal
        anywhere."""
        tail = {"prev_v": (0.0, v_max), "prev_w": (-w_max, w_max), "subgoal_heading": (-np.pi, np.pi),
                "subgoal_distance": (0.0, np.inf), "goal_x": (-np.inf, np.inf), "goal_y": (-np.inf, np.inf)}
        bounds = [(0.0, 1.0)] * self.n_beams + [tail[name] for name in LOW_TAIL]
        low, high = np.array(bounds, dtype=np.float32).T
        return low, high

    def as_dict(self) -> dict[str, float | int]:
        """The spec as plain values (for manifests)."""
        return {
            "n_beams": self.n_beams, "fov_min_deg": self.fov_min_deg,
            "fov_max_deg": self.fov_max_deg, "range_max": self.range_max,
            "beam_tolerance": self.beam_tolerance, "beam_mode": self.beam_mode,
        }


@dataclass(frozen=True)
class Beams:
    """The beams picked from one scan, in metres, with what had to be filled in."""

    ranges: np.ndarray
    """float64, shape (n_beams,), each in (0, range_max]."""
    missing: int
    """Beams that had no return (inf, nan, <= 0) and read as range_max."""
    gaps: int
    """Target angles no beam of the scan covered (read as range_max)."""


class ScanError(ValueError):
    """A scan that cannot be adapted at all (no ranges, or a non-finite angle grid)."""


@lru_cache(maxsize=1024)
def _beam_indices(n: int, angle_min: float, increment: float, spec: ObservationSpec
                  ) -> tuple[np.ndarray, np.ndarray]:
    """For each target angle, the index of the angularly nearest beam, and whether that beam is
    farther than the tolerance (a gap). Beams sit at positions 0..n-1 on a circle of
    2*pi/|increment| positions; a target's position is (angle - angle_min) / increment."""
    period = 2.0 * math.pi / abs(increment)
    rel = np.mod((spec.beam_angles - angle_min) / increment, period)
    k = np.rint(rel)
    inside = k <= n - 1
    to_last, to_first = rel - (n - 1), period - rel
    idx = np.where(inside, k, np.where(to_last <= to_first, n - 1, 0)).astype(np.intp)
    off = np.where(inside, np.abs(rel - k), np.minimum(to_last, to_first))
    gap = off > spec.beam_tolerance
    idx.setflags(write=False)
    gap.setflags(write=False)
    return idx, gap


def pick_beams(scan: Scan, spec: ObservationSpec) -> Beams:
    """The ``spec.n_beams`` ranges nearest to equidistant angles across the field of view.

    Works on any LaserScan: any beam count, angle range or direction (a negative increment is a
    clockwise scanner), ``inf``/``nan``/non-positive ranges, and whatever ``range_min`` and
    ``range_max`` the message claims (they are ignored: the spec's ``range_max`` is used).
    """
    n = len(scan.ranges)
    if n == 0:
        raise ScanError("scan has no ranges")
    if not (math.isfinite(scan.angle_min) and math.isfinite(scan.angle_increment)) or (
        n > 1 and scan.angle_increment == 0.0
    ):
        raise ScanError(
            f"scan angle grid is unusable (angle_min={scan.angle_min}, "
            f"angle_increment={scan.angle_increment})"
        )
    increment = scan.angle_increment if n > 1 else 2.0 * math.pi
    idx, gap = _beam_indices(n, float(scan.angle_min), float(increment), spec)
    values = scan.ranges[idx].astype(np.float64)
    missing = ~np.isfinite(values) | (values <= 0.0)
    values[missing | gap] = spec.range_max
    np.minimum(values, spec.range_max, out=values)
    return Beams(ranges=values, missing=int(np.count_nonzero(missing & ~gap)), gaps=int(gap.sum()))


def min_valid_range(ranges: np.ndarray) -> float:
    """The smallest finite, positive range of a scan's ranges (inf when there is none): the
    input of the lidar collision rule."""
    valid = ranges[np.isfinite(ranges) & (ranges > 0.0)]
    return float(valid.min()) if valid.size else math.inf


def low_observation(beams: Beams, prev_action: tuple[float, float], odom: Odom,
                    subgoal: tuple[float, float], goal: tuple[float, float],
                    spec: ObservationSpec) -> np.ndarray:
    """The 16-value low-level state of the paper, float32: the beams divided by ``range_max``,
    then the :data:`LOW_TAIL` columns (previous v and w, heading and distance to the subgoal,
    final goal x and y). The flat task (DDPG, D4PG, TD3) passes the final goal as ``subgoal``.
    """
    heading = heading_to(odom.x, odom.y, odom.yaw, subgoal[0], subgoal[1])
    dist = distance(odom.x, odom.y, subgoal[0], subgoal[1])
    tail = {"prev_v": prev_action[0], "prev_w": prev_action[1], "subgoal_heading": heading,
            "subgoal_distance": dist, "goal_x": goal[0], "goal_y": goal[1]}
    out = np.empty(spec.low_dim, dtype=np.float64)
    out[: spec.n_beams] = beams.ranges / spec.range_max
    out[spec.n_beams:] = [tail[name] for name in LOW_TAIL]
    return out.astype(np.float32)


def high_observation(odom: Odom, goal: tuple[float, float]) -> np.ndarray:
    """The 4-value high-level state: robot (x, y) and final goal (x, y), float32."""
    return high_state((odom.x, odom.y), goal)


def high_state(position: tuple[float, float], goal: tuple[float, float]) -> np.ndarray:
    """A high-level state (:data:`HIGH_COLUMNS`) of a position and a goal, float32."""
    out = np.empty(HIGH_DIM, dtype=np.float32)
    out[HIGH_POSITION], out[HIGH_GOAL] = position, goal
    return out
