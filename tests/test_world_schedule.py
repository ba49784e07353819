"""Training over many worlds: the schedule of generated worlds and its held-out evaluation worlds,
and configs that extend others."""

from __future__ import annotations

from pathlib import Path

import pytest

from hddpg import config as cfgmod
from hddpg.errors import ConfigError
from trainer.config import CONFIG_DIR, TrainConfig
from trainer.worlds.world_schedule import evaluation_draw, training_draw


def _cfg(*overrides: str) -> TrainConfig:
    return cfgmod.load(TrainConfig, [CONFIG_DIR / "anymap.yaml"], list(overrides))


def test_anymap_extends_the_maze_wide_recipe():
    cfg = _cfg()
    assert cfg.learn.preact_penalty == 0.01 and cfg.anywhere.enabled and cfg.learn.low_critic == "twin"  # improved, maze, far
    assert cfg.anywhere.max_cells == 0 and cfg.anywhere.steps_per_metre == 60                # world.yaml
    assert cfg.hierarchy.map_view and cfg.run.worlds == ["maze", "rooms", "hall"]


def test_a_config_that_extends_itself_is_refused(tmp_path: Path):
    (tmp_path / "a.yaml").write_text("extends: b.yaml\nrun: {episodes: 3}\n")
    (tmp_path / "b.yaml").write_text("extends: [a.yaml]\n")
    with pytest.raises(ConfigError, match="'extends' comes back"):
        cfgmod.load(TrainConfig, [tmp_path / "a.yaml"])
    (tmp_path / "c.yaml").write_text("extends: {x: 1}\n")
    with pytest.raises(ConfigError, match="'extends' must be a file name or a list"):
        cfgmod.load(TrainConfig, [tmp_path / "c.yaml"])


def test_every_reset_names_the_world_of_its_stint():
    draw = training_draw(_cfg("run.world_every=2"))
    worlds = [draw.draw(seed)["world"] for seed in range(7)]
    assert worlds == ["random:1000:maze"] * 2 + ["random:1001:rooms"] * 2 + ["random:1002:hall"] * 2 + \
        ["random:1003:maze"]
    draw.draws = 4                                                     # a resumed trial's episodes
    assert draw.current() == "random:1002:hall"


def test_the_evaluation_deals_its_pairs_over_the_held_out_worlds():
    draw = evaluation_draw(_cfg())
    pairs = [draw.draw(seed) for seed in range(4)]
    assert [p["world"] for p in pairs] == ["random:1:maze", "random:2:rooms", "random:3:hall", "random:1:maze"]
    assert all("max_steps" not in p for p in pairs)                    # the evaluation's own step limit


def test_an_evaluation_world_the_schedule_trains_on_is_refused():
    with pytest.raises(ConfigError, match="random:1005:hall is a training world"):
        training_draw(_cfg("run.eval_worlds=['random:1005:hall']"))
    with pytest.raises(ConfigError, match="expected random:SEED:KIND"):
        training_draw(_cfg("run.eval_worlds=['tests/data/maps/tb3_world.yaml']"))


def test_evaluate_pairs_draw_over_the_sims_own_world_not_the_training_schedule():
    from trainer.worlds.anywhere_draw import anywhere_draw
    from trainer.worlds.episode_draw import MazeDraw
    from trainer.evaluation.evaluate import as_pairs

    cfg = _cfg()
    as_pairs(cfg, None)
    assert isinstance(anywhere_draw(cfg), MazeDraw)                    # the paper maze's cells, anywhere


def test_adapt_fine_tunes_the_anymap_recipe_on_the_one_map_it_is_given():
    cfg = cfgmod.load(TrainConfig, [CONFIG_DIR / "hddpg_s1.yaml", CONFIG_DIR / "adapt.yaml"],
                      ["bridge.world=random:9:rooms", "run.init_from=models/hddpg_anymap"])
    assert cfg.hierarchy.map_view and cfg.learn.freeze_low       # the anymap networks, as they were trained
    assert cfg.run.worlds == [] and cfg.run.eval_worlds == []    # one world: the map's
    assert cfg.run.init_low_bundle == ""                          # the low level comes with the warm start
    assert cfg.anywhere.enabled and cfg.anywhere.max_distance == 0.0
    assert evaluation_draw(cfg) is None                           # its pairs over the sim's own world
