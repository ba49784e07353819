"""Recipes (``hddpg train --recipe NAME``): each shipped recipe resolves to its bundle's recorded
training config, an unknown name is a clear error, and a two-stage recipe runs end to end,
the second stage starting from the first's chosen checkpoint, and resumes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from cli_run import hddpg, one_line_error
from hddpg import config as cfgmod
from trainer.config import TrainConfig
from trainer.recipe import load_recipe, names, recipe_path

ROOT = Path(__file__).parent.parent
BUNDLES = {"s1": "hddpg_s1", "s2": "hddpg_s2", "s3": "hddpg_s3", "maze": "hddpg_maze", "anymap": "hddpg_anymap"}
NOT_LEARNING = {"run.episodes", "run.eval_every", "run.eval_episodes", "run.checkpoint_every", "run.torch_threads",
                "run.device", "run.tensorboard_every", "run.init_from"}
"""Keys that do not change what a trial learns up to where it stops (its length, what it measures
and saves on the way, its threads, where it warm-starts from: the recipe's own stage)."""
SAME_MATHEMATICS = {"s1": {"learn.update_path"}}
"""Keys a recipe sets apart from its bundle's run that compute the same updates another way: the
S1 bundle's plain path, its recipe's fused one (float rounding differs, so the trajectories do)."""


def _flat(cfg: TrainConfig) -> dict[str, object]:
    return {key: getattr(getattr(cfg, key.split(".")[0]), key.split(".")[1])
            for key, _, _ in cfgmod.describe(TrainConfig)}


def test_there_is_one_recipe_per_shipped_model():
    assert names() == sorted(BUNDLES)


@pytest.mark.parametrize("name", sorted(BUNDLES))
def test_a_recipe_resolves_to_its_bundles_recorded_training_config(name: str, tmp_path: Path):
    last = load_recipe(recipe_path(name), [], tmp_path)[-1]
    manifest = yaml.safe_load((ROOT / "models" / BUNDLES[name] / "policy.yaml").read_text())
    shipped = _flat(cfgmod.from_dict(TrainConfig, manifest["training"]["config"]))
    ours = _flat(last.config)
    allowed = NOT_LEARNING | SAME_MATHEMATICS.get(name, set())
    assert {k: (ours[k], shipped[k]) for k in ours if ours[k] != shipped[k] and k not in allowed} == {}
    assert last.checkpoint == "best" and last.config.run.eval_every > 0


def test_a_later_stage_starts_from_the_earlier_stages_chosen_checkpoint(tmp_path: Path):
    far, mapped, targets = load_recipe(recipe_path("maze"), ["run.torch_threads=1"], tmp_path)
    assert far.config.run.init_from == ""
    assert mapped.config.run.init_from == str(tmp_path / "far" / "trial_0" / "checkpoint.pt")
    assert targets.config.run.init_from == str(tmp_path / "map" / "trial_0" / "checkpoint.pt")
    assert all(s.config.run.torch_threads == 1 for s in (far, mapped, targets))
    assert (mapped.config.anywhere.max_cells, targets.config.anywhere.targets) == (9, 0.3)


def test_an_unknown_recipe_is_an_error_naming_the_recipes(tmp_path: Path):
    one_line_error(hddpg("train", "--recipe", "s9", "--out", str(tmp_path / "run")), "s9", ", ".join(names()))
    assert not (tmp_path / "run").exists()


def test_train_help_lists_the_recipes_and_every_algorithm():
    text = " ".join(hddpg("train", "--help").stdout.split())
    assert all(name in text for name in names()) and "td3" in text and "TD3" in text


def test_a_recipe_takes_its_values_from_the_recipe_only(tmp_path: Path):
    one_line_error(hddpg("train", "--recipe", "s1", "--seed", "3", "--out", str(tmp_path / "run")), "--seed")


def test_a_best_checkpoint_needs_the_periodic_evaluation(tmp_path: Path):
    recipe = tmp_path / "r.yaml"
    recipe.write_text("stages:\n  - {name: a, checkpoint: best}\n")
    one_line_error(hddpg("train", "--recipe", str(recipe), "--out", str(tmp_path / "run")), "run.eval_every")


TWO_STAGES = """\
stages:
  - name: first
    checkpoint: best
    extends: {configs}/hddpg_s1.yaml
    run: {{episodes: 2, max_steps: 20, eval_every: 1, eval_episodes: 1, checkpoint_every: 1}}
    learn: {{batch_size: 16}}
    hierarchy: {{subgoal_steps: 10, high_warmup: 4}}
    eval: {{jitter_xy: 0.0}}
  - name: second
    checkpoint: last
    extends: {configs}/hddpg_s1.yaml
    run: {{episodes: 1, max_steps: 20, seed: 3}}
    learn: {{batch_size: 16}}
    hierarchy: {{subgoal_steps: 10, high_warmup: 4}}
"""


def test_two_stages_chain_end_to_end_and_resume(tmp_path: Path):
    recipe = tmp_path / "two.yaml"
    recipe.write_text(TWO_STAGES.format(configs=ROOT / "trainer" / "configs"))
    out = tmp_path / "run"
    r = hddpg("train", "--recipe", str(recipe), "--out", str(out), "--set", "run.torch_threads=1", "--quiet",
              "--json", timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    result = json.loads(r.stdout.splitlines()[-1])
    assert result["checkpoint"] == str(out / "second" / "trial_0" / "checkpoint.pt")
    assert [s["name"] for s in result["stages"]] == ["first", "second"]
    second = yaml.safe_load((out / "second" / "config.yaml").read_text())
    assert second["run"]["init_from"] == str(out / "first" / "trial_0" / "best.pt")
    assert second["run"]["torch_threads"] == 1 and "networks (all) from" in r.stderr
    assert (out / "first" / "trial_0" / "best.pt").is_file() and (out / "chosen.json").is_file()

    (out / "second" / "summary.json").unlink()  # as if the second stage had been stopped
    (out / "second" / "trial_0" / "summary.json").unlink()
    again = hddpg("train", "--resume", str(out), "--quiet", timeout=600)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "stage first: already finished" in again.stderr and "stage 2 of 2: second (resumed)" in again.stderr
    one_line_error(hddpg("train", "--recipe", str(recipe), "--out", str(out)), "--resume")
