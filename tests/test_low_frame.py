"""The low level's frame (hddpg/low_frame.py): map coordinates near the origin, a frame on
the robot on a map far from it (the Nav2 depot spans 0-30 x 0-15 m), with the shipped low level."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hddpg.messages import Odom
from hddpg.observation import Beams
from policy_server.bundle import Bundle
from policy_server.config import ServeConfig
from policy_server.local_controller import LocalController
from hddpg.low_frame import LowFrame

BUNDLE = Path(__file__).resolve().parents[1] / "models" / "hddpg_maze"
"""Its low level is also the map-aware bundles' (run.init_low_bundle)."""


def pose(x: float, y: float, yaw: float = 0.0) -> Odom:
    return Odom(0, x, y, yaw, 0.0, 0.0)


def corridor_beams() -> Beams:
    """A 1.2 m wide corridor ahead, seen by the 10 beams over -90..90 degrees."""
    angles = np.linspace(-math.pi / 2, math.pi / 2, 10)
    return Beams(np.minimum(3.5, 0.6 / np.maximum(np.abs(np.sin(angles)), 1e-3)), 0, 0)


def test_near_the_origin_the_low_level_reads_map_coordinates():
    frame = LowFrame(7.0)
    p, target, goal = frame.view(pose(1.0, -2.0), (1.5, -2.5), (-6.5, 6.0))
    assert (p.x, p.y, target, goal) == (1.0, -2.0, (1.5, -2.5), (-6.5, 6.0)) and frame.shifted == 0


def test_far_from_the_origin_the_frame_is_placed_on_the_robot_at_each_new_subgoal():
    frame = LowFrame(7.0)
    p, target, goal = frame.view(pose(25.0, 4.0), (25.8, 4.0), (28.0, 4.0))
    assert (p.x, p.y) == (0.0, 0.0) and target == pytest.approx((0.8, 0.0)) and goal == pytest.approx((3.0, 0.0))
    p, target, goal = frame.view(pose(25.5, 4.1), (25.8, 4.0), (28.0, 4.0))  # the same subgoal: the frame holds
    assert (p.x, p.y) == pytest.approx((0.5, 0.1)) and target == pytest.approx((0.8, 0.0)) and frame.shifted == 1
    p, target, _ = frame.view(pose(25.7, 4.0), (26.5, 4.2), (28.0, 4.0))  # the next subgoal: placed again
    assert (p.x, p.y) == (0.0, 0.0) and target == pytest.approx((0.8, 0.2)) and frame.shifted == 2


def test_a_goal_beyond_the_span_is_brought_within_it_along_its_bearing():
    frame = LowFrame(7.0)
    _, _, goal = frame.view(pose(2.0, 2.0), (2.7, 2.5), (30.0, 9.0))
    assert goal == pytest.approx((7.0, 1.75))
    _, target, goal = frame.view(pose(2.0, 2.0), (30.0, 9.0), (30.0, 9.0))  # a flat bundle's target: kept whole
    assert target == goal == pytest.approx((28.0, 7.0))


def test_the_span_must_be_positive():
    with pytest.raises(ValueError, match="low_frame_span"):
        LowFrame(0.0)


def test_on_a_map_far_from_its_origin_the_low_level_drives_as_near_the_origin():
    """The served low level at (25, 4) of a map drives toward a subgoal 0.8 m ahead as it does at
    the origin; given the map's coordinates it barely moves there (the depot's stall)."""
    bundle = Bundle.load(BUNDLE)
    local = LocalController(bundle, LowFrame(ServeConfig().low_frame_span))
    near = local.command(corridor_beams(), pose(0.0, 0.0), (0.8, 0.0), (3.0, 0.0))
    far = local.command(corridor_beams(), pose(25.0, 4.0), (25.8, 4.0), (28.0, 4.0))
    assert far == pytest.approx(near) and far[0] > 0.15
