"""Which subgoal to follow when the way to a proposed one is blocked (shared by the trainer's
subgoal test, :mod:`trainer.line_of_sight`, and the policy server's subgoal filter on a map).

A *sight* knows whether the straight way from the robot to a point is blocked and how far along
it the way is clear. The rule is the same wherever it runs: follow the proposal when its way is
clear; else its clear part, when that is at least ``shortest`` long; else the clear part of the
direction nearest the proposal's (15 degree steps to either side, at the proposal's length) that
is long enough; else the longest clear part found.
"""

from __future__ import annotations

import math
from typing import Protocol

Point = tuple[float, float]

TURN_STEP = math.radians(15.0)
"""Angle between the directions tried around a blocked proposal."""


def shortest_subgoal(reach_radius: float) -> float:
    """The shortest clear part worth following: twice the reach radius (a shorter one is reached
    almost where the robot stands)."""
    return 2.0 * reach_radius


class Sight(Protocol):
    """The straight way from the robot to a point, against what blocks it."""

    def blocked(self, a: Point, b: Point) -> bool: ...
    def clip(self, a: Point, b: Point) -> Point: ...


def clear_subgoal(sight: Sight, here: Point, proposal: Point, shortest: float) -> Point:
    """The subgoal to follow in place of ``proposal`` from ``here`` (the rule above)."""
    if not sight.blocked(here, proposal):
        return proposal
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
