"""Training over many worlds (``run.worlds``): a schedule of generated worlds, a new one every
``run.world_every`` episodes, and the periodic evaluation's held-out worlds (``run.eval_worlds``).

Stint k of the training runs in ``random:(world_seed + k):KIND``, the kinds in turn; every reset
names its world (the reset's ``world`` field), and the sim rebuilds its model when the world
changes (:mod:`sim_bridge.bridge`; 0.04-0.07 s for a generated world). Within a world, pairs are
drawn as :class:`trainer.worlds.world_draw.WorldDraw` draws them; the curriculum's bound (metres of
geodesic) is one for all worlds. An evaluation world must not be a training world: the schedule
refuses one whose seed a stint of the run would use.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Any, Callable

from hddpg.errors import ConfigError
from trainer.config import TrainConfig
from trainer.worlds.world_draw import WorldDraw
from trainer.worlds.world_source import load_training_world

RANDOM = "random:"
DRAWS_KEPT = 4
"""Worlds whose draws (free space, geodesic fields) a schedule keeps at once."""


def stint_world(cfg: TrainConfig, stint: int) -> str:
    """The world of training stint ``stint`` (``run.worlds``)."""
    kinds = cfg.run.worlds
    return f"{RANDOM}{cfg.run.world_seed + stint}:{kinds[stint % len(kinds)]}"


def stints(cfg: TrainConfig) -> int:
    """How many stints a trial of ``cfg`` runs (its pretraining's worlds included)."""
    return max(math.ceil(cfg.run.episodes / cfg.run.world_every), cfg.hierarchy.map_pretrain_worlds)


def check_held_out(cfg: TrainConfig) -> None:
    """Refuse an evaluation world that the training schedule also trains on, or that is no
    generated world's spec."""
    first, last = cfg.run.world_seed, cfg.run.world_seed + stints(cfg) - 1
    for spec in cfg.run.eval_worlds:
        seed = spec[len(RANDOM):].partition(":")[0] if spec.startswith(RANDOM) else ""
        if not seed.isdigit():
            raise ConfigError(f"run.eval_worlds: expected random:SEED:KIND, got {spec!r}")
        if first <= int(seed) <= last:
            raise ConfigError(f"run.eval_worlds: {spec} is a training world (run.world_seed {first} to {last} "
                              "train); give a seed outside that range")


class WorldsDraw:
    """Pairs over a sequence of worlds: draw k in world ``world_of(k // every)``, its reset naming it."""

    unit = "metres"

    def __init__(self, cfg: TrainConfig, world_of: Callable[[int], str], *, every: int, max_distance: float,
                 steps_per_metre: float) -> None:
        self.cfg, self.world_of, self.every = cfg, world_of, every
        self.bound = float(max_distance)
        self.step = cfg.anywhere.grow_distance
        self.steps_per_metre = steps_per_metre
        self.draws = 0
        """Draws so far (a resumed trial sets it to its episodes)."""
        self._kept: OrderedDict[str, WorldDraw] = OrderedDict()

    def span(self) -> float:
        """No bound spans every world: a curriculum grows the bound without end."""
        return math.inf

    def world_draw(self, spec: str) -> WorldDraw:
        """The pair draw of the world ``spec``, kept for the next draws."""
        if spec in self._kept:
            self._kept.move_to_end(spec)
        else:
            run = self.cfg.run
            self._kept[spec] = WorldDraw(load_training_world(self.cfg.bridge.maze, spec),
                                         step=self.step, steps_per_metre=self.steps_per_metre,
                                         max_steps=run.max_steps)
            if len(self._kept) > DRAWS_KEPT:
                self._kept.popitem(last=False)
        return self._kept[spec]

    def current(self) -> str:
        """The world of the next draw."""
        return self.world_of(self.draws // self.every)

    def draw(self, seed: int | None) -> dict[str, Any]:
        """The reset fields of the next episode: its world, start, goal (and steps)."""
        spec = self.current()
        self.draws += 1
        inner = self.world_draw(spec)
        inner.bound = self.bound
        return {**inner.draw(seed), "world": spec}


def training_draw(cfg: TrainConfig) -> WorldsDraw:
    """The training's draw over the schedule of ``run.worlds``."""
    check_held_out(cfg)
    return WorldsDraw(cfg, lambda k: stint_world(cfg, k), every=cfg.run.world_every,
                      max_distance=cfg.anywhere.max_distance, steps_per_metre=cfg.anywhere.steps_per_metre)


def evaluation_draw(cfg: TrainConfig) -> WorldsDraw | None:
    """The periodic evaluation's pairs over ``run.eval_worlds`` in turn, anywhere in each (None: none named)."""
    specs = cfg.run.eval_worlds
    if not specs:
        return None
    return WorldsDraw(cfg, lambda k: specs[k % len(specs)], every=1, max_distance=0.0, steps_per_metre=0.0)
