"""The scan adapter, the observation builder and the task's reward tables (shared by all parts)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hddpg.messages import Odom, Scan
from hddpg.observation import (HIGH_DIM, ObservationSpec, ScanError, high_observation,
                               low_observation, min_valid_range, pick_beams)
from hddpg.task import TaskSpec, Workspace, clip_subgoal, heading_to, high_reward, progress_reward

SPEC = ObservationSpec()
TASK = TaskSpec()


def _scan(ranges, angle_min=0.0, increment=None, range_min=0.12, range_max=3.5) -> Scan:
    ranges = np.asarray(ranges, dtype=np.float32)
    if increment is None:
        increment = 2 * math.pi / len(ranges)
    return Scan(0, angle_min, increment, range_min, range_max, ranges)


def test_sim_scan_picks_the_ten_beams_from_minus_90_to_plus_90_degrees():
    ranges = np.arange(360, dtype=np.float32) / 100.0 + 0.01  # beam k reads k/100 + 0.01 m
    beams = pick_beams(_scan(ranges), SPEC)
    expected_idx = [270, 290, 310, 330, 350, 10, 30, 50, 70, 90]
    expected = np.minimum(np.array(expected_idx) / 100.0 + 0.01, 3.5)
    assert beams.ranges == pytest.approx(expected.astype(np.float32), abs=1e-6)
    assert (beams.missing, beams.gaps) == (0, 0)


def test_clockwise_scanner_gives_the_same_beams():
    # A scanner sweeping clockwise from the back: angle_min = pi, increment -1 degree.
    angles_ccw = np.arange(360) * math.pi / 180
    world = 1.0 + np.cos(angles_ccw)  # a range that depends on the direction only
    cw_angles = math.pi - np.arange(360) * math.pi / 180
    cw = _scan(1.0 + np.cos(cw_angles), angle_min=math.pi, increment=-math.pi / 180)
    ccw = _scan(world)
    assert pick_beams(cw, SPEC).ranges == pytest.approx(pick_beams(ccw, SPEC).ranges, abs=1e-5)


@pytest.mark.parametrize("n", [150, 229, 230, 235])
def test_any_beam_count_picks_the_nearest_angles(n):
    inc = 2 * math.pi / 230
    angles = np.arange(n) * inc
    beams = pick_beams(_scan(2.0 + np.sin(angles), increment=inc), SPEC)
    for target, value in zip(np.deg2rad(np.linspace(-90, 90, 10)), beams.ranges):
        if (target % (2 * math.pi)) > angles[-1] + 1.5 * inc:
            assert value == 3.5  # a gap in a short scan reads as no return
        else:
            assert abs(value - (2.0 + math.sin(target))) < math.sin(inc) * 1.6


def test_counts_that_change_between_scans_each_work():
    a = pick_beams(_scan(np.full(230, 1.0), increment=2 * math.pi / 230), SPEC)
    b = pick_beams(_scan(np.full(229, 2.0), increment=2 * math.pi / 230), SPEC)
    assert set(a.ranges) == {1.0} and set(b.ranges) == {2.0}


def test_inf_nan_and_zero_read_as_range_max_and_are_counted():
    ranges = np.full(360, 1.0, dtype=np.float32)
    ranges[[270, 290, 310]] = [np.inf, np.nan, 0.0]
    beams = pick_beams(_scan(ranges), SPEC)
    assert list(beams.ranges[:3]) == [3.5, 3.5, 3.5] and beams.missing == 3


def test_nonsense_range_limits_are_ignored():
    beams = pick_beams(_scan(np.full(360, 50.0), range_min=0.0, range_max=100.0), SPEC)
    assert set(beams.ranges) == {3.5}


def test_a_narrow_scanner_leaves_gaps():
    inc = math.pi / 180
    scan = _scan(np.full(91, 1.0), angle_min=-math.pi / 4, increment=inc)  # -45 .. +45 degrees
    beams = pick_beams(scan, SPEC)
    assert beams.gaps == 6 and list(beams.ranges[3:7]) == [1.0] * 4


@pytest.mark.parametrize("scan, match", [
    (Scan(0, 0.0, 0.1, 0, 1, np.zeros(0, np.float32)), "no ranges"),
    (Scan(0, float("nan"), 0.1, 0, 1, np.ones(5, np.float32)), "angle grid is unusable"),
    (Scan(0, 0.0, 0.0, 0, 1, np.ones(5, np.float32)), "angle grid is unusable"),
])
def test_unusable_scans_raise_scan_error(scan, match):
    with pytest.raises(ScanError, match=match):
        pick_beams(scan, SPEC)


def test_min_valid_range_ignores_invalid_values():
    assert min_valid_range(np.array([np.inf, np.nan, 0.0, 0.5, 2.0], np.float32)) == 0.5
    assert min_valid_range(np.array([np.inf], np.float32)) == math.inf


def test_low_observation_layout():
    beams = pick_beams(_scan(np.full(360, 1.75)), SPEC)
    odom = Odom(0, 1.0, 1.0, math.pi / 2, 0.1, 0.0)
    obs = low_observation(beams, (0.1, -0.5), odom, (0.0, 1.0), (-2.5, 2.5), SPEC)
    assert obs.dtype == np.float32 and obs.shape == (16,) == (ObservationSpec().low_dim,)
    assert obs[:10] == pytest.approx([0.5] * 10)
    assert obs[10:12] == pytest.approx([0.1, -0.5])
    assert obs[12] == pytest.approx(math.pi / 2)   # subgoal to the left: +90 degrees
    assert obs[13] == pytest.approx(1.0)
    assert obs[14:] == pytest.approx([-2.5, 2.5])
    high = high_observation(odom, (-2.5, 2.5))
    assert high.shape == (HIGH_DIM,) and list(high) == [1.0, 1.0, -2.5, 2.5]


def test_heading_wraps_to_minus_pi_pi():
    # Facing almost -x, a target just left of straight ahead: a small positive angle, not -2pi + it.
    assert heading_to(0, 0, math.pi - 0.1, -1, -0.2) == pytest.approx(0.1 + math.atan2(0.2, 1), abs=1e-9)
    assert -math.pi <= heading_to(0, 0, -3.0, 1, 0.01) < math.pi


def test_low_reward_table():
    kw = dict(spec=TASK)
    assert progress_reward(1.0, 0.9, collided=True, arrived=True, **kw) == -500
    assert progress_reward(1.0, 0.1, collided=False, arrived=True, **kw) == 100
    assert progress_reward(1.0, 0.95, collided=False, arrived=False, **kw) == pytest.approx(20 * 0.05)
    assert progress_reward(1.0, 1.0, collided=False, arrived=False, **kw) == -8
    assert progress_reward(1.0, 1.2, collided=False, arrived=False, **kw) == -8
    assert progress_reward(1.0, 1.0 - 1e-9, collided=False, arrived=False, **kw) == -8  # jitter is no progress


def test_high_reward_table():
    assert high_reward(100.0, collided=True, goal_reached=False, spec=TASK) == pytest.approx(-500 + 40)
    assert high_reward(100.0, collided=False, goal_reached=True, spec=TASK) == pytest.approx(1000 + 40)
    assert high_reward(-30.0, collided=False, goal_reached=False, spec=TASK) == pytest.approx(-12)


def test_subgoals_are_clipped_to_the_radius_and_the_workspace():
    ws = Workspace(-4.7, 4.7, -4.7, 4.7)
    assert clip_subgoal(0.0, 0.0, np.array([3.0, 4.0]), TASK, ws) == pytest.approx((0.6, 0.8))
    assert clip_subgoal(4.5, 0.0, np.array([5.3, 0.0]), TASK, ws) == pytest.approx((4.7, 0.0))
    assert clip_subgoal(1.0, 1.0, np.array([1.2, 0.9]), TASK, ws) == pytest.approx((1.2, 0.9))


def test_direct_beam_picks_equal_a_brute_force_nearest_search():
    """The index arithmetic of the adapter picks the angularly nearest beam on any grid."""
    from hddpg.observation import _beam_indices

    rng = np.random.default_rng(0)
    for _ in range(2000):
        inc = rng.choice([-1.0, 1.0]) * rng.uniform(0.002, 0.05)
        n = int(rng.integers(1, int(2 * math.pi / abs(inc)) + 1))
        angle_min = rng.uniform(-4.0, 4.0)
        idx, gap = _beam_indices(n, angle_min, inc, SPEC)
        angles = angle_min + inc * np.arange(n)
        diff = np.abs((angles[None, :] - SPEC.beam_angles[:, None] + math.pi) % (2 * math.pi) - math.pi)
        best = diff.min(axis=1)
        assert np.allclose(diff[np.arange(10), idx], best, atol=1e-9)
        assert np.array_equal(gap, best > SPEC.beam_tolerance * abs(inc))
