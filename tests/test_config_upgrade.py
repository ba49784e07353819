"""Configs of earlier versions: retired keys read at their old default (with a notice) and
refused at any other value, the flat ``run.anywhere_*`` keys read into ``anywhere:``; keys the
chosen algorithm does not read are named in a warning."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
import yaml

from cli_run import hddpg
from hddpg import config as cfgmod
from hddpg.errors import ConfigError
from trainer.config import TrainConfig, unread_keys
from trainer.config_upgrade import MOVED, RETIRED

ROOT = Path(__file__).parent.parent


def _flat_anywhere(cfg: TrainConfig) -> dict:
    """``cfg`` as an earlier version wrote it: the anywhere keys flat under run, every retired key
    at its old default."""
    tree = cfgmod.to_dict(cfg)
    for old, new in MOVED.items():
        section, leaf = new.split(".")
        tree["run"][old.split(".")[1]] = tree[section].pop(leaf)
    del tree["anywhere"]
    for key, default in RETIRED.items():
        section, leaf = key.split(".")
        tree[section][leaf] = default
    return tree


def test_an_earlier_versions_config_reads_as_the_same_config(caplog):
    cfg = cfgmod.load(TrainConfig, [ROOT / "trainer/configs/to_target.yaml"])
    with caplog.at_level(logging.WARNING, logger="trainer.config"):
        again = cfgmod.from_dict(TrainConfig, _flat_anywhere(cfg))
    assert again == cfg and again.anywhere.to_target and again.anywhere.max_cells == 2
    assert len(caplog.records) <= 1  # one line for the whole config (none when told before)


@pytest.mark.parametrize("bundle", sorted(p.name for p in (ROOT / "models").iterdir()))
def test_every_shipped_bundles_training_config_loads(bundle: str):
    manifest = yaml.safe_load((ROOT / "models" / bundle / "policy.yaml").read_text())
    cfgmod.from_dict(TrainConfig, manifest["training"]["config"])


def test_a_bundles_recorded_config_is_read_without_the_notice(caplog, monkeypatch):
    from trainer import config_upgrade
    from trainer.evaluation.evaluate import bundle_config

    monkeypatch.setattr(config_upgrade, "_told", set())          # as in a fresh process
    with caplog.at_level(logging.WARNING, logger="trainer.config"):
        cfg = bundle_config(ROOT / "models" / "hddpg_s1")        # recorded before the keys retired
    assert cfg.run.algo == "hddpg" and not caplog.records


@pytest.mark.parametrize("key, value", [("run.anywhere_frontier", 0.5), ("learn.her_high_ratio", 0.5),
                                        ("noise.adapt_against", "acting"), ("obs.beam_mode", "sector_min")])
def test_a_retired_key_away_from_its_default_is_an_error_naming_it(key: str, value):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.") + "' was retired"):
        cfgmod.load(TrainConfig, [], [f"{key}={value}"])


def test_a_moved_key_and_its_new_place_must_agree():
    assert cfgmod.load(TrainConfig, [], ["run.anywhere_max_cells=4"]).anywhere.max_cells == 4
    with pytest.raises(ConfigError, match="is now 'anywhere.max_cells'"):
        cfgmod.load(TrainConfig, [], ["run.anywhere_max_cells=4", "anywhere.max_cells=3"])


def test_keys_a_flat_algorithm_does_not_read_are_named():
    cfg = cfgmod.load(TrainConfig, [ROOT / "trainer/configs/ddpg_s1.yaml", ROOT / "trainer/configs/improved.yaml"])
    unread = unread_keys(cfg)
    assert "hierarchy.subgoal_frame='goal'" in unread and "learn.her_ratio=0.8" in unread
    assert not any(k.startswith("learn.preact_penalty") for k in unread)  # DDPG reads it
    cfg.run.algo = "hddpg"
    assert unread_keys(cfg) == []
    cfg.noise.gaussian_sigma = 0.3
    assert unread_keys(cfg) == ["noise.gaussian_sigma=0.3"]  # TD3's


def test_train_warns_of_a_key_its_algorithm_does_not_read():
    r = hddpg("train", "--algo", "ddpg", "--set", "hierarchy.subgoal_steps=50", "--print-config")
    assert r.returncode == 0 and "does not read" in r.stderr and "hierarchy.subgoal_steps=50" in r.stderr
    quiet = hddpg("train", "--algo", "hddpg", "--set", "hierarchy.subgoal_steps=50", "--print-config")
    assert quiet.returncode == 0 and "does not read" not in quiet.stderr


def test_a_run_of_an_earlier_version_resumes(tmp_path: Path):
    """A run whose config.yaml has the flat keys (as the trainings begun before the change wrote
    it) continues with --resume."""
    out = tmp_path / "run"
    first = hddpg("train", "--scenario", "2", "--config", str(ROOT / "trainer/configs/improved.yaml"),
                  "--config", str(ROOT / "trainer/configs/to_target.yaml"), "--episodes", "1", "--max-steps", "20",
                  "--set", "run.torch_threads=1", "--set", "learn.batch_size=16", "--set", "run.checkpoint_every=1",
                  "--quiet", "--out", str(out), timeout=300)
    assert first.returncode == 0, first.stderr[-2000:]
    cfg = cfgmod.load(TrainConfig, [out / "config.yaml"])
    cfg.run.episodes = 2
    (out / "config.yaml").write_text(yaml.safe_dump(_flat_anywhere(cfg), sort_keys=False))
    for done in (out / "summary.json", out / "trial_0" / "summary.json"):
        done.unlink()
    again = hddpg("train", "--resume", str(out), "--quiet", timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]
    assert "resumed from" in again.stderr and "an earlier version" in again.stderr
    assert len((out / "trial_0" / "episodes.jsonl").read_text().splitlines()) == 2
