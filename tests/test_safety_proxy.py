"""The offline safety proxy on real data (issue 16, item 5): the share of scans whose commanded
motion, held for a control period, would bring the lidar within l_a of what that scan sees."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import REAL_BAG_DIRS, REPO
from hddpg.messages import Scan
from policy_server.offline import closes_in, evaluate_recording

BUNDLE = REPO / "models" / "hddpg_s1"


def _scan_with_point(angle: float, rng: float) -> Scan:
    """A 360-beam scan that sees one point at (angle, rng) and nothing else."""
    ranges = np.full(360, np.inf, dtype=np.float32)
    ranges[int(round(math.degrees(angle))) % 360] = rng
    return Scan(0, 0.0, 2 * math.pi / 360, 0.12, 3.5, ranges)


@pytest.mark.parametrize("angle,rng,v,w,closes", [
    (0.0, 0.17, 0.22, 0.0, True),      # straight at a point 17 cm ahead: 12.6 cm after 0.2 s
    (0.0, 0.20, 0.22, 0.0, False),     # 20 cm ahead: 15.6 cm
    (0.0, 0.17, 0.0, 0.0, False),      # standing still
    (math.pi, 0.17, 0.22, 0.0, False), # driving away from a point behind
    (1.5 * math.pi, 0.14, 0.0, 1.8, True),  # turning left in place swings the lidar (behind the axle) right
])
def test_the_proxy_follows_the_arc_of_the_command(angle, rng, v, w, closes):
    assert closes_in(_scan_with_point(angle, rng), v, w, 0.13) is closes


@pytest.mark.parametrize("bag", REAL_BAG_DIRS, ids=lambda p: p.name)
def test_the_offline_report_has_the_proxy_on_the_real_bags(bag):
    report = evaluate_recording(bag, BUNDLE, goal=(1.0, 0.5))
    proxy = report["safety_proxy"]
    assert proxy["scans"] == report["scans_used"] + report["dropped"].get("scan_on_rejected_odom", 0) > 500
    assert proxy["horizon_s"] == 0.2 and proxy["collision_range"] == 0.13
    assert 0.0 <= proxy["policy_share"] <= 1.0 and proxy["recorded_scans"] > 0.8 * proxy["scans"]
    assert proxy["policy_unsafe"] == round(proxy["policy_share"] * proxy["scans"])
