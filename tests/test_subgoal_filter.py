"""The policy server's subgoal filter on the map (sight.*): the trainer's line-of-sight rule on
an occupancy grid."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cli_run import hddpg
from conftest import REPO
from serving import trained_as
from hddpg.messages import encode_odom, encode_scan
from policy_server.bundle import Bundle
from policy_server.config import ServeConfig, SightConfig
from policy_server.controller import NO_MAP, RUNNING, NavigationController
from policy_server.map_digest import digest
from policy_server.subgoal_sight import GridSight
from sim_bridge.config import SimConfig
from sim_bridge.maze import load_maze
from sim_bridge.visuals import map_message
from trainer.hierarchy.line_of_sight import LineOfSight

BUNDLE = REPO / "models" / "hddpg_s1"
MAZE = load_maze("paper")
MAP = map_message(MAZE, SimConfig().walls.thickness)


def test_the_grid_rule_agrees_with_the_maze_rule_it_stands_in_for():
    grid = GridSight(digest(MAP, ServeConfig()), clearance=0.35)       # from the surface of 0.1 m walls ...
    maze = LineOfSight(MAZE, clearance=0.40)                  # ... is 0.40 m from their centre lines
    rng = np.random.default_rng(0)
    starts = rng.uniform(-4.7, 4.7, size=(1000, 2))
    starts = starts[[maze.gap(tuple(p), tuple(p)) > 0.45 for p in starts]]
    angles = rng.uniform(-math.pi, math.pi, len(starts))
    ends = starts + rng.uniform(0.5, 1.0, (len(starts), 1)) * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    same = [grid.blocked(tuple(a), tuple(b)) == maze.blocked(tuple(a), tuple(b)) for a, b in zip(starts, ends)]
    assert len(same) > 300 and np.mean(same) > 0.95
    for a, b in zip(starts[:100], ends[:100]):  # a cut way ends where the maze rule cuts it, within a cell
        g, m = grid.clip(tuple(a), tuple(b)), maze.clip(tuple(a), tuple(b))
        assert not grid.blocked(tuple(a), g)
        assert math.dist(g, m) < 0.12 or grid.blocked(tuple(a), tuple(b)) != maze.blocked(tuple(a), tuple(b))


def _scan(ctl: NavigationController, stamp: int, now: float, x: float, y: float):
    ctl.on_odom_payload(encode_odom(stamp, x, y, 0.0, 0.0, 0.0), now)
    return ctl.on_scan_payload(encode_scan(stamp, np.full(360, 1.0, dtype=np.float32), angle_min=0.0,
                                           angle_increment=2 * math.pi / 360, range_min=0.12, range_max=3.5,
                                           scan_time=0.2), now)


def test_the_filter_waits_for_the_map_then_cuts_a_subgoal_through_a_wall(monkeypatch):
    bundle = Bundle.load(BUNDLE)
    monkeypatch.setattr(bundle, "high", lambda state: np.array([[2.2, 0.5]], dtype=np.float32))
    ctl = NavigationController(bundle, ServeConfig(sight=SightConfig(mode="always")), goal=(4.5, 0.5))
    cmd = _scan(ctl, 1, 0.0, 1.2, 0.5)
    assert ctl.state == NO_MAP and (cmd.v, cmd.w) == (0.0, 0.0)
    assert ctl.status()["subgoal_filter"] == {"map": False, "cut": 0}
    ok, reason = ctl.on_map_payload(MAP)
    assert ok and "filtering subgoals" in reason and ctl.localizing  # by default a map also localises
    _scan(ctl, 2, 0.1, 1.2, 0.5)
    assert ctl.state == RUNNING and ctl.status()["subgoal_filter"] == {"map": True, "cut": 1}
    x, y = ctl.subgoal
    assert x == pytest.approx(1.6, abs=0.06) and y == pytest.approx(0.5)   # 0.35 m before the wall's surface
    assert not LineOfSight(MAZE, 0.35).blocked((1.2, 0.5), ctl.subgoal)


def test_the_filter_leads_a_proposal_that_passes_the_goal_to_the_goal(monkeypatch):
    bundle = Bundle.load(BUNDLE)
    monkeypatch.setattr(bundle, "high", lambda state: np.array([[-2.1, 4.52]], dtype=np.float32))
    ctl = NavigationController(bundle, ServeConfig(sight=SightConfig(mode="always")), goal=(-2.5, 4.5))
    ctl.on_map_payload(MAP)
    _scan(ctl, 1, 0.0, -3.0, 4.5)      # the proposal overshoots S2 into the clearance of the wall behind it
    assert ctl.subgoal == (-2.5, 4.5) and ctl.status()["subgoal_filter"]["cut"] == 1


def _trained_with(tmp_path, **hierarchy) -> Bundle:
    """The S1 bundle, as if trained with these ``hierarchy`` options."""
    return Bundle.load(trained_as(tmp_path, "hierarchy", **hierarchy))


def test_the_filter_snaps_a_subgoal_as_the_bundle_was_trained_to(tmp_path, monkeypatch):
    here, proposal = (-4.5, 4.5), (-3.7, 4.72)       # 0.22 m above the corridor's centre line
    followed = {}
    for snap in (0.0, 0.3):
        bundle = _trained_with(tmp_path / str(snap), subgoal_test="line_of_sight", subgoal_snap=snap)
        monkeypatch.setattr(bundle, "high", lambda state: np.array([proposal], dtype=np.float32))
        ctl = NavigationController(bundle, ServeConfig(), goal=(-2.5, 4.5))
        ctl.on_map_payload(MAP)
        _scan(ctl, 1, 0.0, *here)
        assert not LineOfSight(MAZE, 0.35).blocked(here, ctl.subgoal)
        followed[snap] = ctl.subgoal
    assert math.dist(followed[0.3], proposal) <= 0.3 + 1e-9          # the nearest clear point ...
    assert math.dist(followed[0.3], proposal) < math.dist(followed[0.0], proposal)  # ... not a turn


def test_auto_filters_only_bundles_trained_with_the_subgoal_test(tmp_path):
    ctl = NavigationController(Bundle.load(BUNDLE), ServeConfig(), goal=(-2.5, 2.5))   # trained without it
    assert not ctl.sight_on and not ctl.needs_map and ctl.status()["subgoal_filter"] is None
    ok, reason = ctl.on_map_payload(MAP)
    assert ok and "filtering subgoals" not in reason and ctl.sight is None
    _scan(ctl, 1, 0.0, 0.5, 0.5)
    assert ctl.state == RUNNING
    tested = _trained_with(tmp_path, subgoal_test="line_of_sight")
    ctl = NavigationController(tested, ServeConfig(), goal=(-2.5, 2.5))
    assert ctl.sight_on and ctl.needs_map
    _scan(ctl, 1, 0.0, 0.5, 0.5)
    assert ctl.state == NO_MAP
    assert not NavigationController(tested, ServeConfig(sight=SightConfig(mode="never"))).sight_on


def test_auto_filters_with_the_clearance_the_bundle_was_trained_with(tmp_path):
    default = NavigationController(_trained_with(tmp_path / "a", subgoal_test="line_of_sight"), ServeConfig())
    assert default.sight_clearance == pytest.approx(0.35)       # the S1 bundle's recorded 0.40 less half a wall
    narrow = _trained_with(tmp_path / "b", subgoal_test="line_of_sight", subgoal_clearance=0.30)
    ctl = NavigationController(narrow, ServeConfig())
    ctl.on_map_payload(MAP)
    assert ctl.sight_clearance == pytest.approx(0.25) and ctl.sight.clearance == pytest.approx(0.25)
    fixed = ServeConfig(sight=SightConfig(mode="always", clearance=0.3))
    assert NavigationController(narrow, fixed).sight_clearance == 0.3


def test_a_served_bundle_with_the_filter_fetches_the_map_and_drives():
    """`hddpg serve --set sight.mode=always` subscribes to the sim's latched map over Zenoh: without
    it the robot would stay stopped in no_map and every episode would time out."""
    r = hddpg("evaluate", "--bundle", str(BUNDLE), "--episodes", "2", "--seed", "1", "--quiet", "--json",
              "--serve-set", "sight.mode=always", timeout=300)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["serve_set"] == ["sight.mode=always"] and result["eval_sr"] == 1.0
