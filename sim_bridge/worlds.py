"""Which world ``hddpg sim`` runs: a maze, a ``map_server`` map, a world file or a generated one.

``--maze NAME|FILE`` (the default, ``paper``), ``--map FILE`` (a map_server YAML), ``--world FILE``
(a world file, a map or a maze file) or ``--world random:SEED[:KIND]`` (:mod:`sim_bridge.world_gen`);
``--start X,Y,YAW`` sets the start, else a world without one gets a start drawn from its free space
with the robot's clearance (seeded by ``--seed``, default 0).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from hddpg.world import World, WorldError, is_map_file, load_map, load_world
from sim_bridge.free_space import FreeSpace
from sim_bridge.maze import load_maze, maze_world
from sim_bridge.world_gen import generate

RANDOM = "random:"


def parse_pose(text: str) -> tuple[float, float, float]:
    """``X,Y,YAW`` (or ``X,Y``, yaw 0) as a pose, or a ValueError saying what was expected."""
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) not in (2, 3) or not all(np.isfinite(values)):
        raise ValueError(f"expected X,Y,YAW in metres and radians, got {text!r}")
    return values[0], values[1], values[2] if len(values) == 3 else 0.0


def _file_world(path: str, thickness: float, unknown_is_wall: bool | None) -> World:
    """A world file, a map_server map or a maze file, told apart by their keys."""
    if is_map_file(path):
        return load_map(path, unknown_is_wall=True if unknown_is_wall is None else unknown_is_wall)
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError):
        data = None
    if isinstance(data, dict) and "layout" in data:
        return maze_world(load_maze(path), thickness)
    return load_world(path, unknown_is_wall=unknown_is_wall)


def _generated(spec: str) -> World:
    seed, _, kind = spec[len(RANDOM):].partition(":")
    if not seed.isdigit():
        raise WorldError(f"{spec}: expected random:SEED or random:SEED:KIND, SEED a non-negative integer")
    try:
        return generate(int(seed), kind)
    except ValueError as err:
        raise WorldError(f"{spec}: {err}") from err


def sim_world(*, maze: str = "paper", map_file: str | None = None, world: str | None = None,
              start: tuple[float, float, float] | None = None, seed: int | None = None,
              thickness: float = 0.1, unknown_is_wall: bool | None = None) -> World:
    """The world the flags name (``world`` over ``map_file`` over ``maze``), with its start."""
    if world is not None and world.startswith(RANDOM):
        chosen = _generated(world)
    elif world is not None:
        chosen = _file_world(world, thickness, unknown_is_wall)
    elif map_file is not None:
        chosen = load_map(map_file, unknown_is_wall=True if unknown_is_wall is None else unknown_is_wall)
    else:
        chosen = maze_world(load_maze(maze), thickness)
    if start is not None:
        if not chosen.inside(start[0], start[1]):
            raise WorldError(f"--start {start[0]},{start[1]} lies off world '{chosen.name}' {chosen.bounds}")
        return chosen.with_start(start)
    if chosen.start is None:
        return chosen.with_start(FreeSpace(chosen).draw_start(np.random.default_rng(seed or 0)))
    return chosen
