"""Which subgoal to follow when the way to a proposed one is blocked (shared by the trainer's
subgoal test, :mod:`trainer.hierarchy.line_of_sight`, and the policy server's subgoal filter on a map).

A *sight* knows whether the straight way from the robot to a point is blocked and how far along
it the way is clear. The rule is the same wherever it runs: follow the proposal when its way is
clear; else the final goal, when the proposal's way passes within reach of it and the way to the
goal is clear (a goal 0.5 m from walls would otherwise only be approached by proposals that
overshoot it into the clearance); else, with a ``snap`` distance (``hierarchy.subgoal_snap``), the
clear point nearest the proposal within that distance and at least ``shortest`` from the robot
(in a 1 m corridor a subgoal must lie in the middle 0.2 m, and half the blocked proposals are
blocked by the clearance alone); else its
clear part, when that is at least ``shortest`` long; else the clear part of the direction nearest
the proposal's (15 degree steps to either side, at the proposal's length) that is long enough;
else the longest clear part found.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

Point = tuple[float, float]

TURN_STEP = math.radians(15.0)
"""Angle between the directions tried around a blocked proposal."""

SNAP_STEP = 0.05
"""Spacing (m) of the rings around a blocked proposal that a snap tries, nearest first."""

SNAP_DIRECTIONS = 16
"""Points tried on each ring of a snap."""

HALF_WALL = 0.05
"""``hierarchy.subgoal_clearance`` is measured from the walls' centre lines; a grid has only their
surface, so on a grid the clearance is this less: half the paper maze's 0.1 m walls, which makes
the trained default (0.40) the policy server's (``sight.clearance`` 0.35 from the surface)."""


def surface_clearance(centre_line_clearance: float) -> float:
    """The clearance from a grid's wall surface that a subgoal clearance from centre lines means."""
    return max(centre_line_clearance - HALF_WALL, 0.0)


def shortest_subgoal(reach_radius: float) -> float:
    """The shortest clear part worth following: twice the reach radius (a shorter one is reached
    almost where the robot stands)."""
    return 2.0 * reach_radius


class Sight(Protocol):
    """The straight way from the robot to a point, against what blocks it."""

    def blocked(self, a: Point, b: Point) -> bool: ...
    def blocked_many(self, a: Point, points: np.ndarray) -> np.ndarray: ...
    def clip(self, a: Point, b: Point) -> Point: ...


def passes_goal(sight: Sight, here: Point, proposal: Point, goal: Point, reach: float) -> bool:
    """Whether the straight way from ``here`` to ``proposal`` passes within ``reach`` of ``goal``
    and the way to the goal itself is clear."""
    dx, dy = proposal[0] - here[0], proposal[1] - here[1]
    t = ((goal[0] - here[0]) * dx + (goal[1] - here[1]) * dy) / max(dx * dx + dy * dy, 1e-12)
    t = min(max(t, 0.0), 1.0)
    nearest = math.hypot(here[0] + t * dx - goal[0], here[1] + t * dy - goal[1])
    return nearest < reach and not sight.blocked(here, goal)


def snapped(sight: Sight, here: Point, proposal: Point, snap: float, shortest: float) -> Point | None:
    """The clear point nearest ``proposal`` within ``snap`` of it and at least ``shortest`` from
    ``here`` (rings :data:`SNAP_STEP` apart, nearest first; on a ring, the point whose distance
    from ``here`` is nearest the proposal's), or None when there is none."""
    radii = SNAP_STEP * np.arange(1, int(snap / SNAP_STEP + 1e-9) + 1)
    if radii.size == 0:
        return None
    angles = 2.0 * np.pi * np.arange(SNAP_DIRECTIONS) / SNAP_DIRECTIONS
    rings = np.asarray(proposal) + radii[:, None, None] * np.stack([np.cos(angles), np.sin(angles)], -1)[None]
    far = np.hypot(*(rings - np.asarray(here)).transpose(2, 0, 1)) >= shortest
    clear = far & ~sight.blocked_many(here, rings.reshape(-1, 2)).reshape(rings.shape[:2])
    if not clear.any():
        return None
    first = int(np.argmax(clear.any(axis=1)))
    ring = rings[first][clear[first]]
    best = ring[np.argmin(np.abs(np.hypot(*(ring - np.asarray(here)).T) - math.dist(here, proposal)))]
    return float(best[0]), float(best[1])


def unblocked(sight: Sight, here: Point, proposal: Point, goal: Point | None = None, reach: float = 0.0,
              snap: float = 0.0, shortest: float = 0.0) -> tuple[Point, str] | None:
    """What is followed in place of ``proposal`` without cutting it, and why: the proposal itself
    when its way is clear (``"clear"``), the final ``goal`` when the way passes it (``"goal"``),
    the nearest clear point within ``snap`` and at least ``shortest`` away (``"snapped"``); None
    when the proposal is blocked."""
    if not sight.blocked(here, proposal):
        return proposal, "clear"
    if goal is not None and passes_goal(sight, here, proposal, goal, reach):
        return (float(goal[0]), float(goal[1])), "goal"
    moved = snapped(sight, here, proposal, snap, shortest) if snap > 0.0 else None
    return (moved, "snapped") if moved is not None else None


def clear_subgoal(sight: Sight, here: Point, proposal: Point, shortest: float,
                  goal: Point | None = None, reach: float = 0.0, snap: float = 0.0) -> Point:
    """The subgoal to follow in place of ``proposal`` from ``here`` toward the final ``goal``
    (reached within ``reach``; the rule above)."""
    followed = unblocked(sight, here, proposal, goal, reach, snap, shortest)
    return followed[0] if followed is not None else cut_subgoal(sight, here, proposal, shortest)


def cut_subgoal(sight: Sight, here: Point, proposal: Point, shortest: float) -> Point:
    """A blocked ``proposal``'s clear part, or that of the nearest direction with one at least
    ``shortest`` long, or the longest clear part found."""
    dx, dy = proposal[0] - here[0], proposal[1] - here[1]
    length, heading = math.hypot(dx, dy), math.atan2(dy, dx)
    best, best_length = here, 0.0
    half = round(math.pi / TURN_STEP)
    turns = [0.0] + [sign * k * TURN_STEP for k in range(1, half) for sign in (1, -1)] + [math.pi]
    for turn in turns:
        angle = heading + turn
        end = (here[0] + length * math.cos(angle), here[1] + length * math.sin(angle))
        clear = sight.clip(here, end)
        clear_length = math.hypot(clear[0] - here[0], clear[1] - here[1])
        if clear_length >= shortest:
            return clear
        if clear_length > best_length:
            best, best_length = clear, clear_length
    return best
