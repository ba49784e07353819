"""Recipes: one YAML file per shipped model (``trainer/recipes/NAME.yaml``), run by
``hddpg train --recipe NAME``.

A recipe lists its stages in order. Each stage is a training config (what it ``extends:``, then
its own sections) with a ``checkpoint`` rule: ``best``, the periodic evaluation's ``best.pt``
(``run.eval_every`` > 0), or ``last``, the trial's ``checkpoint.pt``. Every stage after the first
warm-starts (``run.init_from``) from the previous stage's chosen checkpoint; the last stage's is
the one to ship. A recipe's run folder holds ``recipe.yaml`` (every stage's whole config,
resolved at the start, so ``--resume`` needs nothing else), one run folder per stage and
``chosen.json`` naming the checkpoint to ship.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from hddpg import config as cfgmod
from hddpg.errors import ConfigError
from trainer.config import TrainConfig
from trainer.run_files import BEST, CHECKPOINT

RECIPE_DIR = Path(__file__).parent / "recipes"
RULES = {"best": BEST, "last": CHECKPOINT}
"""A stage's checkpoint rule -> the file of its trial it chooses."""
RECIPE_FILE, CHOSEN = "recipe.yaml", "chosen.json"
_STAGE_KEYS = ("name", "checkpoint")


@dataclass(frozen=True)
class Stage:
    """One stage of a recipe: its name, its whole config and its checkpoint rule."""

    name: str
    config: TrainConfig
    checkpoint: str

    def chosen(self, out: Path) -> Path:
        """The checkpoint this stage hands on (or ships), in the recipe's run folder ``out``."""
        return out / self.name / "trial_0" / RULES[self.checkpoint]


def names() -> list[str]:
    """The shipped recipes' names."""
    return sorted(p.stem for p in RECIPE_DIR.glob("*.yaml"))


def recipe_path(name: str) -> Path:
    """The file of a recipe: a shipped one's name, or a path to a YAML file."""
    if name.endswith((".yaml", ".yml")) or "/" in name:
        path = Path(name)
        if not path.is_file():
            raise ConfigError(f"--recipe {name}: no such file")
        return path
    path = RECIPE_DIR / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"--recipe {name}: no such recipe; the recipes are {', '.join(names())} "
                          f"(trainer/recipes/), or give a path to a recipe file")
    return path


def load_recipe(path: Path, overrides: list[str], out: Path) -> list[Stage]:
    """The stages of the recipe at ``path`` with ``overrides`` (``--set``) applied to each, and
    each later stage's ``run.init_from`` the previous stage's chosen checkpoint under ``out``."""
    data = cfgmod.read_yaml(path)
    unknown = sorted(set(data) - {"stages"})
    stages = data.get("stages")
    if unknown or not isinstance(stages, list) or not stages:
        raise ConfigError(f"{path}: a recipe is a mapping with a non-empty list 'stages' and nothing else"
                          + (f" (unknown: {', '.join(unknown)})" if unknown else ""))
    out_stages: list[Stage] = []
    for i, raw in enumerate(stages):
        where = f"{path}: stage {i + 1}"
        if not isinstance(raw, dict) or not isinstance(raw.get("name"), str) or raw.get("checkpoint") not in RULES:
            raise ConfigError(f"{where}: expected a mapping with 'name' and 'checkpoint' ({' or '.join(RULES)}) "
                              "beside its config sections")
        if raw["name"] in {s.name for s in out_stages}:
            raise ConfigError(f"{where}: the name {raw['name']!r} is taken by an earlier stage")
        tree = cfgmod.with_extends({k: v for k, v in raw.items() if k not in _STAGE_KEYS}, path.parent,
                                   source=where)
        warm = list(overrides)
        if out_stages:
            warm.append(f"run.init_from={out_stages[-1].chosen(out)}")
        try:
            cfg = cfgmod.load(TrainConfig, [], warm, base=tree)
        except ConfigError as err:
            raise ConfigError(f"{where} ({raw['name']}): {err}") from None
        check_stage(cfg, raw["checkpoint"], where, last=i == len(stages) - 1)
        out_stages.append(Stage(raw["name"], cfg, raw["checkpoint"]))
    return out_stages


def check_stage(cfg: TrainConfig, rule: str, where: str, *, last: bool) -> None:
    """A stage must be able to choose its checkpoint by its rule, and hand on one trial's."""
    if rule == "best" and not cfg.run.eval_every:
        raise ConfigError(f"{where}: checkpoint 'best' is the periodic evaluation's best.pt: it needs "
                          "run.eval_every > 0")
    if not last and cfg.run.trials != 1:
        raise ConfigError(f"{where}: a stage another warm-starts from trains one trial (run.trials: 1), "
                          f"got {cfg.run.trials}")


def save_recipe(stages: list[Stage], source: Path, out: Path) -> None:
    """``out/recipe.yaml``: where the recipe came from and every stage's whole config."""
    doc = {"recipe": str(source),
           "stages": [{"name": s.name, "checkpoint": s.checkpoint, "config": cfgmod.to_dict(s.config)}
                      for s in stages]}
    (out / RECIPE_FILE).write_text(yaml.safe_dump(doc, sort_keys=False))


def saved_recipe(out: Path) -> list[Stage]:
    """The stages ``out/recipe.yaml`` holds (a recipe's run folder, for ``--resume``)."""
    doc = cfgmod.read_yaml(out / RECIPE_FILE)
    return [Stage(s["name"], cfgmod.from_dict(TrainConfig, s["config"]), s["checkpoint"]) for s in doc["stages"]]
