"""What HDDPG measures and imagines on in one world: the training measure, the subgoal test, the
free points imagined from and, under ``hierarchy.map_view``, the map's layers and each goal's field
for the map-aware high state (:mod:`hddpg.map_view`). A run over many worlds (``run.worlds``) keeps
a few of them, the world an episode runs in named by its frame."""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Callable, TypeVar

import numpy as np

from hddpg.map_view import MapLayers, MapViewSpec, high_state
from hddpg.observation import HIGH_DIM, HIGH_GOAL, HIGH_POSITION
from hddpg.sight import Sight
from hddpg.task import Measure
from hddpg.world import World
from trainer.config import TrainConfig
from trainer.worlds.geodesic import goal_distance
from trainer.hierarchy.imagined import FreePoints
from trainer.hierarchy.line_of_sight import world_sight
from trainer.worlds.world_source import load_training_world

T = TypeVar("T")

MAP_FIELDS = 64
"""Goal fields of the map view kept per world (least recently used dropped first)."""
MAP_STATES = 16
"""Map-aware states kept per world: a frame's is asked for when acting and again when storing."""
MAP_CLEARANCE = 0.2
"""The traversable cells of the map view's goal field: this far from the walls (the policy
server's ``map.clearance``, which its goal fields run over)."""
WORLDS_KEPT = 4
"""Worlds whose tools an agent keeps at once."""


@dataclass
class WorldTools:
    """One world's measure, subgoal test, free points and map layers."""

    world: World
    goal_distance: Measure
    sight: Sight | None
    free_points: FreePoints | None
    layers: MapLayers | None
    fields: OrderedDict[tuple[float, float], np.ndarray] = field(default_factory=OrderedDict)
    states: OrderedDict[tuple[float, ...], np.ndarray] = field(default_factory=OrderedDict)

    def map_field(self, goal: tuple[float, float]) -> np.ndarray:
        """The map view's geodesic field toward ``goal`` (solved once, cached)."""
        assert self.layers is not None
        layers = self.layers
        key = (round(float(goal[0]), 6), round(float(goal[1]), 6))
        return _kept(self.fields, key, MAP_FIELDS, lambda: layers.goal_field(key))

    def high_state(self, position: tuple[float, float], goal: tuple[float, float],
                   spec: MapViewSpec | None) -> np.ndarray:
        """The high state of a robot at ``position`` toward ``goal``: the paper's four values, or
        with a map view ``spec`` the map-aware state."""
        if spec is None:
            out = np.empty(HIGH_DIM, dtype=np.float32)
            out[HIGH_POSITION], out[HIGH_GOAL] = position, goal
            return out
        assert self.layers is not None
        layers = self.layers
        return _kept(self.states, (*position, *goal, spec.size, spec.cell), MAP_STATES,
                     lambda: high_state(layers.surface, self.map_field(goal), layers.resolution, layers.origin,
                                        position, goal, spec)).copy()


def _kept(cache: OrderedDict[Any, T], key: Any, limit: int, make: Callable[[], T]) -> T:
    """``cache[key]``, made first if it is not there; the least recently used beyond ``limit`` go."""
    if key in cache:
        cache.move_to_end(key)
    else:
        cache[key] = make()
        if len(cache) > limit:
            cache.popitem(last=False)
    return cache[key]


def world_tools(cfg: TrainConfig, spec: str, seed: int) -> WorldTools:
    """The tools of the world ``spec`` names ('' : the config's own, ``bridge.world`` or ``bridge.maze``)."""
    lc, hc = cfg.learn, cfg.hierarchy
    world = load_training_world(cfg.bridge.maze, spec or cfg.bridge.world)
    sight = world_sight(world, hc.subgoal_clearance) if hc.subgoal_test == "line_of_sight" else None
    pool = hc.imagined_goal_pool if world.maze is None and lc.goal_distance == "geodesic" else 0
    free_points = None if sight is None else FreePoints(world, sight, goal_pool=pool, seed=seed)
    layers = None
    if hc.map_view or cfg.obs.map_view:
        layers = MapLayers.from_cells(world.cells, world.resolution, world.origin[:2], clearance=MAP_CLEARANCE,
                                      unknown_is_wall=world.unknown_is_wall)
    return WorldTools(world, goal_distance(lc.goal_distance, world), sight, free_points, layers)


class WorldToolbox:
    """The tools of the last few worlds an agent ran in, by their spec."""

    def __init__(self, cfg: TrainConfig, seed: int) -> None:
        self.cfg, self.seed = cfg, seed
        self._kept: OrderedDict[str, WorldTools] = OrderedDict()

    def get(self, spec: str) -> WorldTools:
        """The tools of the world ``spec`` names; '' is the config's own as the config says now (an
        evaluation in another world sets ``bridge.*`` after the agent was made)."""
        key = spec or f"own:{self.cfg.bridge.world}:{self.cfg.bridge.maze}"
        return _kept(self._kept, key, WORLDS_KEPT, lambda: world_tools(self.cfg, spec, self.seed))
