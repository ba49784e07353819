"""The navigation task: geometry, events and the reward tables of the paper (SPEC section 2).

Everything here is plain numpy/float arithmetic shared by the simulator, the trainer, the policy
server and offline evaluation, so that "collision", "reached" and the rewards mean the same
thing everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class TaskSpec:
    """Thresholds and reward constants of the task (paper table 1 and section 4)."""

    collision_range: float = 0.13
    """l_a: a scan whose minimum valid range is below this is a collision (m)."""
    reach_radius: float = 0.2
    """l_b: a (sub)goal closer than this is reached (m)."""
    subgoal_radius: float = 1.0
    """Subgoals lie within this distance of the robot's position when chosen (m)."""
    subgoal_steps: int = 100
    """A new subgoal is chosen after this many low-level steps without reaching the current one."""
    v_max: float = 0.22
    """Policy limit of the forward speed (m/s); the policy's v lies in [0, v_max]."""
    w_max: float = 1.0
    """Policy limit of the yaw rate (rad/s); the policy's w lies in [-w_max, w_max]."""
    collision_reward: float = -500.0
    reach_reward: float = 100.0
    progress_gain: float = 20.0
    regress_reward: float = -8.0
    progress_epsilon: float = 1e-3
    """A distance decrease counts as progress only above this (m): odometry jitters by fractions
    of a millimetre while the robot stands still, and that must not pay 20 * d > 0 instead of -8."""
    kappa: float = 0.4
    """Weight of the summed low-level rewards in the high-level reward."""
    high_collision_reward: float = -500.0
    high_goal_reward: float = 1000.0


def wrap_angle(angle: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def distance(x: float, y: float, tx: float, ty: float) -> float:
    """Euclidean distance from (x, y) to (tx, ty)."""
    return math.hypot(tx - x, ty - y)


def heading_to(x: float, y: float, yaw: float, tx: float, ty: float) -> float:
    """Angle from the robot's heading to the direction of (tx, ty), in [-pi, pi)."""
    return wrap_angle(math.atan2(ty - y, tx - x) - yaw)


def reached(x: float, y: float, tx: float, ty: float, spec: TaskSpec) -> bool:
    """True when (tx, ty) is within the reach radius l_b of (x, y)."""
    return distance(x, y, tx, ty) < spec.reach_radius


def progress_reward(prev_distance: float, new_distance: float, *, collided: bool, arrived: bool,
                    spec: TaskSpec) -> float:
    """The reshaped reward R^l of the paper, also the flat score of SPEC section 3.

    -500 on collision; +100 when the target is reached; otherwise 20 * d if the distance to the
    target decreased by d > 0, else -8 (``d`` must exceed ``spec.progress_epsilon``, 1 mm, so
    that a robot standing still does not collect sensor jitter as progress). The low level
    applies it to the subgoal, the flat task and the AS metric to the final goal.
    """
    if collided:
        return spec.collision_reward
    if arrived:
        return spec.reach_reward
    decrease = prev_distance - new_distance
    return spec.progress_gain * decrease if decrease > spec.progress_epsilon else spec.regress_reward


def progress_rewards(prev_distance: np.ndarray, new_distance: np.ndarray, *, collided: np.ndarray,
                     arrived: np.ndarray, spec: TaskSpec) -> np.ndarray:
    """:func:`progress_reward` for arrays of steps (hindsight relabelling)."""
    decrease = prev_distance - new_distance
    moved = np.where(decrease > spec.progress_epsilon, spec.progress_gain * decrease, spec.regress_reward)
    return np.where(collided, spec.collision_reward, np.where(arrived, spec.reach_reward, moved))


def high_reward(low_reward_sum: float, *, collided: bool, goal_reached: bool, spec: TaskSpec) -> float:
    """R^h = r^h + kappa * (sum of R^l over the subgoal's segment); r^h is -500 / +1000 / 0."""
    return float(high_rewards(np.float64(low_reward_sum), collided=np.bool_(collided),
                              goal_reached=np.bool_(goal_reached), spec=spec))


def high_rewards(low_reward_sum: np.ndarray, *, collided: np.ndarray, goal_reached: np.ndarray,
                 spec: TaskSpec) -> np.ndarray:
    """:func:`high_reward` for arrays of segments."""
    return high_bonuses(collided, goal_reached, spec) + weighted_low(low_reward_sum, spec)


def high_bonuses(collided: np.ndarray, goal_reached: np.ndarray, spec: TaskSpec) -> np.ndarray:
    """r^h of R^h: -500 on a collision, +1000 at the goal (a collision outweighs it), else 0."""
    return np.where(collided, spec.high_collision_reward, np.where(goal_reached, spec.high_goal_reward, 0.0))


def weighted_low(low_reward_sum: float | np.ndarray, spec: TaskSpec) -> float | np.ndarray:
    """The low-level part of R^h: kappa times the segment's summed step rewards."""
    return spec.kappa * low_reward_sum


def within_reach(distances: np.ndarray, spec: TaskSpec) -> np.ndarray:
    """:func:`reached` for arrays of distances to the (sub)goal."""
    return distances < spec.reach_radius


HIGH_REWARD_MODES = ("paper", "progress", "extrinsic")
"""What kappa weighs in R^h (``hierarchy.high_reward``): the whole R^l toward the subgoal, R^l
without the subgoal bonus, or the flat score's progress toward the final goal."""


def segment_step_reward(mode: str, r_low: float, *, arrived: bool, collided: bool,
                        goal_progress: tuple[float, float], spec: TaskSpec) -> float:
    """What one low-level step adds to the sum kappa weighs in R^h under ``mode``;
    ``goal_progress`` is the (previous, new) distance to the final goal."""
    if mode == "paper":
        return r_low
    if mode == "progress":
        return r_low - (spec.reach_reward if arrived and not collided else 0.0)
    if mode == "extrinsic":
        return progress_reward(*goal_progress, collided=False, arrived=False, spec=spec)
    raise ValueError(f"high reward mode must be one of {HIGH_REWARD_MODES}, got {mode!r}")


def segment_step_rewards(mode: str, r_low: np.ndarray, *, arrived: np.ndarray, collided: np.ndarray,
                         goal_distances: tuple[np.ndarray, np.ndarray], spec: TaskSpec) -> np.ndarray:
    """:func:`segment_step_reward` for arrays of steps (hindsight windows)."""
    if mode == "paper":
        return r_low
    if mode == "progress":
        return r_low - np.where(arrived & ~collided, spec.reach_reward, 0.0)
    if mode == "extrinsic":
        no = np.zeros_like(arrived)
        return progress_rewards(*goal_distances, collided=no, arrived=no, spec=spec)
    raise ValueError(f"high reward mode must be one of {HIGH_REWARD_MODES}, got {mode!r}")


Measure = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""Distances between rows of points and rows of goals (default: Euclidean)."""


def euclidean(points: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """Straight-line distances between rows of (x, y) points and goals."""
    d = np.atleast_2d(np.asarray(points, dtype=np.float64) - np.asarray(goals, dtype=np.float64))
    return np.hypot(d[:, 0], d[:, 1])


def subgoal_due(subgoal: tuple[float, float] | None, steps_on_subgoal: int, x: float, y: float,
                spec: TaskSpec) -> bool:
    """Whether the high level chooses a new subgoal at (x, y): at the start (no subgoal yet), when
    the subgoal is reached, or after ``spec.subgoal_steps`` low-level steps toward it. The trainer
    and the policy server both ask this."""
    return (subgoal is None or steps_on_subgoal >= spec.subgoal_steps
            or reached(x, y, subgoal[0], subgoal[1], spec))


@dataclass(frozen=True)
class Workspace:
    """The axis-aligned area subgoals and goals must lie in (the maze's inside, or a robot's lab)."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def contains(self, x: float, y: float) -> bool:
        """True when (x, y) lies inside the workspace (boundary included)."""
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max

    def clip(self, x: float, y: float) -> tuple[float, float]:
        """The point of the workspace nearest to (x, y)."""
        return (min(max(x, self.x_min), self.x_max), min(max(y, self.y_min), self.y_max))

    def as_list(self) -> list[float]:
        """``[x_min, x_max, y_min, y_max]``, as stored in configs and manifests."""
        return [self.x_min, self.x_max, self.y_min, self.y_max]


def clip_subgoal(x: float, y: float, proposal: np.ndarray, spec: TaskSpec,
                 workspace: Workspace) -> tuple[float, float]:
    """Constrain a proposed absolute subgoal to the disc of the subgoal radius around (x, y),
    then to the workspace."""
    dx, dy = float(proposal[0]) - x, float(proposal[1]) - y
    norm = math.hypot(dx, dy)
    if norm > spec.subgoal_radius:
        dx, dy = dx * spec.subgoal_radius / norm, dy * spec.subgoal_radius / norm
    return workspace.clip(x + dx, y + dy)
