"""The navigation metrics (SPL, Anderson et al. 2018) on known episodes, the benchmarks' classical
reference (the map's shortest way and pure pursuit through the server's safety layer) driving the
real sim over Zenoh on loopback, and ``hddpg bench worlds --json``."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hddpg.messages import Odom
from trainer.evaluation.nav_metrics import navigation, per_world, spl, table

REPO = Path(__file__).resolve().parent.parent
MAZE_BUNDLE = REPO / "models" / "hddpg_maze"
SMALL_WORLD = "random:1:hall"
TB3_WORLD = "tests/data/worlds/tb3_world.yaml"
"""The TurtleBot3 world: 5 x 5 m, its pairs a few metres apart."""


def _record(event: str, shortest: float, path: float, steps: int = 100, world: str = "w") -> dict:
    return {"event": event, "shortest": shortest, "path": path, "steps": steps, "world": world}


def test_spl_is_success_times_the_shortest_path_over_the_longer_of_driven_and_shortest():
    assert spl(True, 4.0, 5.0) == pytest.approx(0.8)
    assert spl(True, 4.0, 4.0) == 1.0
    assert spl(True, 4.0, 3.9) == 1.0  # driven a hair shorter than the grid's geodesic: no more than 1
    assert spl(False, 4.0, 4.0) == 0.0  # a failure scores 0, however short its path
    for shortest in (0.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="shortest path"):
            spl(True, shortest, 3.0)


def test_navigation_metrics_of_known_episodes():
    records = [_record("goal", 4.0, 5.0, steps=100), _record("goal", 2.0, 2.0, steps=50),
               _record("collision", 3.0, 1.0, steps=20), _record("timeout", 5.0, 9.0, steps=1000),
               _record("goal", math.inf, 3.0, steps=70)]  # no way leads there: left out of SPL, counted
    m = navigation(records)
    assert m["episodes"] == 5 and m["success"] == pytest.approx(3 / 5)
    assert m["spl"] == pytest.approx((0.8 + 1.0 + 0.0 + 0.0) / 4)
    assert m["collisions"] == 1 and m["timeouts"] == 1 and m["without_shortest"] == 1
    assert m["time_to_goal_s"] == pytest.approx((100 + 50 + 70) / 3 * 0.2, abs=0.05)
    worlds = per_world([_record("goal", 1.0, 2.0, world="b"), _record("timeout", 1.0, 2.0, world="a"),
                        _record("goal", 1.0, 1.0, world="b")])
    assert list(worlds) == ["b", "a"] and worlds["b"]["spl"] == pytest.approx(0.75) and worlds["a"]["spl"] == 0.0
    assert worlds["a"]["time_to_goal_s"] is None
    text = table([{"world": w, "policy": "p", **m} for w, m in worlds.items()]).splitlines()
    assert text[0].split()[:4] == ["world", "policy", "pairs", "success"] and text[2].split()[-1] == "-"


def test_pure_pursuit_drives_the_arc_at_the_waffles_limits():
    from benches.classical import ROTATE_ABOVE, V_MAX, W_MAX, pursue

    at = Odom(0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert pursue(at, (0.5, 0.0)) == (V_MAX, 0.0)
    v, w = pursue(at, (0.4, 0.2))  # curvature 2 * 0.2 / 0.2 = 2: 0.52 rad/s at full speed
    assert v == V_MAX and w == pytest.approx(2.0 * V_MAX)
    v, w = pursue(at, (0.1, 0.1))  # curvature 10: the turn rate's limit slows the robot
    assert w == pytest.approx(W_MAX) and v == pytest.approx(W_MAX / 10)
    v, w = pursue(at, (-0.3, -0.1))  # behind, to the right: turn in place, clockwise
    assert v == 0.0 and w == -W_MAX
    v, w = pursue(at, (math.cos(ROTATE_ABOVE + 0.1), math.sin(ROTATE_ABOVE + 0.1)))
    assert v == 0.0 and 0 < w <= W_MAX


def test_the_classical_reference_imports_neither_torch_nor_mujoco():
    code = "import sys, benches.classical; print(sorted(m for m in ('torch', 'mujoco') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stderr


def test_the_classical_reference_reaches_its_goals_through_the_real_sim():
    """Served like a bundle: 'hddpg sim' on a generated hall and the reference's server, each in a
    process of its own over Zenoh on loopback, the goal sent on goal_pose."""
    from benches.worlds import served
    from trainer.evaluation.evaluate import evaluate

    result = evaluate(served=served("classical"), pairs=3, seed=1, world=SMALL_WORLD, max_steps=600, quiet=True)
    assert result["policy"] == "classical" and result["pairs"] == 3
    (name, metrics), = result["worlds"].items()
    assert name == SMALL_WORLD and metrics["episodes"] == 3
    assert result["eval_sr"] == 1.0 and result["collisions"] == 0
    assert 0.6 < result["spl"] <= 1.0 and result["time_to_goal_s"] > 0


def test_bench_worlds_prints_one_row_per_world_and_policy():
    out = subprocess.run([sys.executable, "-m", "hddpg", "bench", "worlds", "--bundle", "classical",
                          "--bundle", str(MAZE_BUNDLE), "--worlds", TB3_WORLD, "--pairs", "2", "--seed", "3",
                          "--max-steps", "300", "--json", "--quiet"], capture_output=True, text=True, cwd=REPO,
                         timeout=300, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["pairs"] == 2 and result["policies"] == ["classical", str(MAZE_BUNDLE)]
    assert [(r["world"], r["policy"]) for r in result["rows"]] == [(TB3_WORLD, "classical"),
                                                                     (TB3_WORLD, str(MAZE_BUNDLE))]
    for row in result["rows"]:
        assert row["episodes"] == 2 and 0.0 <= row["success"] <= 1.0
        assert {"spl", "collisions", "timeouts", "time_to_goal_s"} <= set(row)
    full = result["worlds"][TB3_WORLD]
    assert full["classical"]["policy"] == "classical" and full[str(MAZE_BUNDLE)]["bundle"] == str(MAZE_BUNDLE)
    assert full["classical"]["eval_sr"] == 1.0


def test_bench_worlds_refuses_a_world_it_cannot_load():
    from cli_run import hddpg, one_line_error

    one_line_error(hddpg("bench", "worlds", "--bundle", "classical", "--worlds", "random:x:maze", "--pairs", "1"),
                   "--worlds random:x:maze")
