"""The collision monitor (issue 35): no command makes the footprint touch what the scan shows,
turning included, and the robot can always move away."""

from __future__ import annotations

import math

import numpy as np

from hddpg.messages import Scan
from policy_server.collision_monitor import CollisionMonitor
from policy_server.config import MonitorConfig, RobotConfig

ROBOT = RobotConfig()
LIDAR_X = ROBOT.lidar_x


def wall_scan(*, ahead: float | None = None, left: float | None = None, behind: float | None = None,
              n: int = 360) -> Scan:
    """A scan of straight walls ``ahead`` (x = ahead), ``left`` (y = left) and ``behind``
    (x = -behind) in base_footprint, seen from the Waffle's lidar."""
    angles = 2 * math.pi * np.arange(n) / n
    r = np.full(n, np.inf)
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore", invalid="ignore"):
        if ahead is not None:
            r = np.where(c > 1e-6, np.minimum(r, (ahead - LIDAR_X) / c), r)
        if left is not None:
            r = np.where(s > 1e-6, np.minimum(r, left / s), r)
        if behind is not None:
            r = np.where(c < -1e-6, np.minimum(r, (-behind - LIDAR_X) / c), r)
    r = np.where(r > 3.5, np.inf, r)
    return Scan(0, 0.0, 2 * math.pi / n, 0.12, 3.5, r.astype(np.float32))


def monitor(scan: Scan, **options) -> CollisionMonitor:
    m = CollisionMonitor(MonitorConfig(**options), ROBOT.footprint, LIDAR_X)
    m.observe(scan)
    return m


def test_free_space_lets_every_command_through():
    m = monitor(wall_scan(ahead=3.0))
    assert m.check(0.22, 0.0).scale == 1.0
    assert m.check(0.1, 1.0).scale == 1.0


def test_driving_at_a_wall_slows_then_stops_before_the_margin():
    front = ROBOT.footprint[1]
    far, near, touching = (monitor(wall_scan(ahead=front + d)) for d in (0.5, 0.12, 0.045))
    assert far.check(0.22, 0.0).scale == 1.0
    slowed = near.check(0.22, 0.0)
    assert 0.0 < slowed.scale < 1.0 and slowed.v < 0.22
    assert touching.check(0.22, 0.0).v == 0.0


def test_a_robot_driven_at_full_speed_never_reaches_the_wall():
    """Integrate the monitored command at the control period: the gap shrinks but never closes."""
    front, gap = ROBOT.footprint[1], 1.0
    for _ in range(200):
        v = monitor(wall_scan(ahead=front + gap)).check(0.22, 0.0).v
        gap -= v * 0.2
    assert 0.0 < gap < 0.1


def test_turning_in_place_beside_a_wall_is_stopped_before_a_rear_corner_touches_it():
    # the rear corners are 0.2045 m behind and 0.153 m beside the wheel axis: 0.255 m away
    m = monitor(wall_scan(left=0.17))
    assert m.check(0.0, 1.0).scale < 0.5  # turning swings a rear corner into the wall
    assert m.time_to_collision(0.0, 1.0, 1.0) < 1.0


def test_the_robot_may_always_move_away_from_a_wall_it_is_close_to():
    m = monitor(wall_scan(ahead=ROBOT.footprint[1] + 0.02))
    assert m.check(0.22, 0.0).v == 0.0
    back = m.check(-0.1, 0.0)
    assert back.scale == 1.0 and back.v == -0.1


def test_backing_up_into_a_wall_is_stopped():
    m = monitor(wall_scan(behind=-ROBOT.footprint[0] + 0.03))
    assert m.check(-0.1, 0.0).v == 0.0


def test_off_lets_everything_through():
    m = monitor(wall_scan(ahead=ROBOT.footprint[1] + 0.01), enabled=False)
    assert m.check(0.22, 0.0).scale == 1.0
