"""The world a training runs in (``bridge.world``, else the maze ``bridge.maze``), read once per
process: the draws, the geodesic, the subgoal test and the pictures read the very world the
embedded sim is started in (:class:`sim_bridge.process.BridgeProcess` takes the same spec)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from hddpg.world import World
from sim_bridge.free_space import FreeSpace
from sim_bridge.worlds import RANDOM, sim_world
from trainer.config import TrainConfig
from trainer.worlds.grid_geodesic import GridGeodesic


@lru_cache(maxsize=8)
def load_training_world(maze: str, world: str) -> World:
    """The world ``world`` names (a map, a world file or ``random:SEED[:KIND]``), else the maze
    ``maze``; a world without a start gets the one the sim draws for it (seed 0)."""
    return sim_world(maze=maze, world=world or None)


def bridge_spec(name: str) -> tuple[str, str]:
    """The (``bridge.maze``, ``bridge.world``) a world's name means: a generated world
    (``random:SEED[:KIND]``) or a file (a map, a world or a maze file) is a world, anything else the
    name of a maze (``paper``)."""
    if name.startswith(RANDOM) or Path(name).is_file():
        return "paper", name
    return name, ""


def named_world(name: str) -> World:
    """The world ``name`` names (:func:`bridge_spec`)."""
    return load_training_world(*bridge_spec(name))


def training_world(cfg: TrainConfig) -> World:
    """The world of ``cfg``'s bridge (``bridge.world`` over ``bridge.maze``)."""
    return load_training_world(cfg.bridge.maze, cfg.bridge.world)


@lru_cache(maxsize=8)
def free_space_of(world: World) -> FreeSpace:
    """Where the robot fits in ``world`` (one distance transform per world and process)."""
    return FreeSpace(world)


@lru_cache(maxsize=8)
def grid_geodesic_of(world: World) -> GridGeodesic:
    """The grid geodesic of ``world``, one field cache shared by the draws and the rewards."""
    return GridGeodesic(world, space=free_space_of(world))
