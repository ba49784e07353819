"""hddpg evaluate --bundle B --sim-config FILE --set KEY=VALUE: a bundle measured under a sim
configuration (issue 16, item 4), through the real command line and an embedded sim."""

from __future__ import annotations

import json

from cli_run import hddpg, one_line_error
from conftest import REPO
from hddpg.zenoh_link import free_port

BUNDLE = str(REPO / "models" / "hddpg_s1")
PRESET = str(REPO / "sim_bridge" / "configs" / "realistic.yaml")


def test_evaluate_runs_the_bundle_under_the_sim_configuration_it_is_given():
    r = hddpg("evaluate", "--bundle", BUNDLE, "--episodes", "2", "--seed", "3", "--max-steps", "5",
              "--sim-config", PRESET, "--set", "task.collision_range=3.0", "--quiet", "--json", timeout=180)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["sim_config"] == [PRESET] and result["sim_set"] == ["task.collision_range=3.0"]
    # a 3 m collision range is the embedded sim's, not the default: every episode ends colliding
    assert result["episodes"] == 2 and result["collisions"] == 2 and result["eval_sr"] == 0.0


def test_a_bad_sim_key_fails_before_anything_starts():
    r = hddpg("evaluate", "--bundle", BUNDLE, "--set", "lidar.dropout_prob=7", timeout=60)
    one_line_error(r, "lidar.dropout_prob", "<= 0.9")


def test_the_sim_configuration_is_refused_for_a_sim_started_elsewhere():
    r = hddpg("evaluate", "--bundle", BUNDLE, "--sim-config", PRESET, "--connect",
              f"tcp/127.0.0.1:{free_port()}", timeout=60)
    one_line_error(r, "--sim-config and --set configure the embedded sim")
