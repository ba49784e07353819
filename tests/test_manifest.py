"""The typed bundle manifest (hddpg/manifest.py): the shipped manifest reads as the server needs
it, a manifest survives writing and reading, older manifests still load, and what is wrong is
named by its field."""

from __future__ import annotations

import copy
import shutil
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from conftest import REPO
from hddpg.manifest import MANIFEST, Manifest, ManifestError
from hddpg.observation import ObservationSpec
from hddpg.task import TaskSpec, Workspace
from policy_server.bundle import Bundle, BundleError, seal

SHIPPED = REPO / "models" / "hddpg_s1"


@pytest.fixture()
def plain() -> dict:
    return yaml.safe_load((SHIPPED / MANIFEST).read_text())


def test_the_shipped_manifest_reads_as_the_server_needs_it():
    m = Manifest.read(SHIPPED)
    assert m.kind == "hierarchical" and m.hierarchical and m.algo == "hddpg" and set(m.models) == {"low", "high"}
    assert m.observation == ObservationSpec(n_beams=10, range_max=3.5, beam_mode="nearest")
    assert m.task == TaskSpec(v_max=0.22, w_max=1.0, subgoal_radius=1.0, subgoal_steps=100, reach_radius=0.2,
                              collision_range=0.13)
    assert m.workspace == Workspace(-4.7, 4.7, -4.7, 4.7) and m.goal == (-2.5, 2.5) and m.maze == "paper"
    assert m.training.episodes == 400 and m.training.average_score == -697.47
    assert m.training.config["hierarchy"]["subgoal_frame"] == "goal" and m.metrics["eval_sr"] == 1.0


def test_a_manifest_survives_writing_and_reading(tmp_path: Path):
    m = replace(Manifest.read(SHIPPED), observation=ObservationSpec(n_beams=10, fov_min_deg=-80.0, fov_max_deg=80.0,
                                                                     beam_tolerance=2.0))
    assert Manifest.read(m.write(tmp_path).parent) == m
    low = yaml.safe_load((tmp_path / MANIFEST).read_text())["observation"]["low"]
    assert low["layout"] == list(m.observation.low_columns) and len(low["layout"]) == 16


def test_what_the_first_manifests_left_out_takes_its_default(plain: dict):
    low = plain["observation"]["low"]
    assert "fov_deg" in low and "beam_tolerance" not in low and "fov_min_deg" not in low
    low["fov_deg"] = [-45.0, 45.0]
    spec = Manifest.from_dict(plain).observation
    assert (spec.fov_min_deg, spec.fov_max_deg, spec.beam_tolerance) == (-45.0, 45.0, 1.5)
    del plain["maze"], plain["metrics"], plain["versions"], low["beam_mode"]
    m = Manifest.from_dict(plain)
    assert m.maze is None and m.metrics == {} and m.observation.beam_mode == "nearest"


@pytest.mark.parametrize(("edit", "message"), [
    (lambda m: m.pop("format"), "expected a manifest of format 1"),
    (lambda m: m["thresholds"].pop("collision_range"), "no 'thresholds.collision_range'"),
    (lambda m: m["action"].update(v=[0.0]), r"'action.v': expected 2 numbers"),
    (lambda m: m["subgoal"].update(steps="many"), r"'subgoal.steps': expected int, got 'many'"),
    (lambda m: m["models"].pop("low"), "no 'low' model listed"),
    (lambda m: m["models"].pop("high"), r"a hierarchical policy with the models \['low'\]"),
    (lambda m: m["models"]["low"].pop("sha256"), "no 'models.low.sha256'"),
    (lambda m: m["observation"]["low"].update(n_beams=12, layout=None),
     r"16 columns, but the observation has 18 \(12 beams\)"),
    (lambda m: m["observation"]["low"].update(n_beams=12), r"observation.low.layout': expected the 18 columns"),
    (lambda m: m["observation"]["low"]["layout"].reverse(), r"column 0 is 'goal_y', but this version builds 'beam_0'"),
    (lambda m: m["observation"]["low"].update(beam_mode="widest"), "'observation.low': beam_mode must be"),
    (lambda m: m["training"].pop("as"), "no 'training.as'"),
])
def test_what_is_wrong_is_named_by_its_field(plain: dict, edit, message: str):
    broken = copy.deepcopy(plain)
    edit(broken)
    with pytest.raises(ManifestError, match=message):
        Manifest.from_dict(broken)


def test_a_bundle_with_a_broken_manifest_is_refused_naming_the_file(tmp_path: Path, plain: dict):
    bundle = tmp_path / "bundle"
    shutil.copytree(SHIPPED, bundle)
    del plain["goal"]
    (bundle / MANIFEST).write_text(yaml.safe_dump(plain, sort_keys=False))
    seal(bundle, force=True)
    with pytest.raises(BundleError, match=f"{bundle / MANIFEST}: no 'goal'"):
        Bundle.load(bundle)
