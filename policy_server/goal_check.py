"""A goal checked against the map: in free space, with the robot's clearance, reachable.

Refused goals say why; with ``map.goal_policy: nearest`` a goal the map rules out is moved to the
nearest free point of the region the robot stands in.
"""

from __future__ import annotations

import numpy as np

from hddpg.messages import Odom
from policy_server.config import MapConfig
from policy_server.map_digest import MapDigest

Point = tuple[float, float]


def check_goal(m: MapDigest, here: Odom | None, x: float, y: float, config: MapConfig) -> str | tuple[Point, str]:
    """The goal and a note (empty, or how it was moved) if the map allows it, else the reason it
    does not."""
    clearance = config.clearance
    region = m.region_near(here.x, here.y, 2 * clearance + 0.1) if here is not None else 0
    d = float(m.distance_at(np.array([[x, y]]))[0])
    cell = m.cell(x, y)
    problem = ""
    if cell is None:
        problem = f"goal ({x:.2f}, {y:.2f}) is off the map"
    elif m.walls[cell]:
        problem = f"goal ({x:.2f}, {y:.2f}) lies in an occupied or unknown cell of the map"
    elif d < clearance:
        problem = f"goal ({x:.2f}, {y:.2f}) lies {max(d, 0.0):.2f} m from a wall, nearer than map.clearance={clearance} m"
    elif region and m.regions[cell] != region:
        assert here is not None
        problem = f"goal ({x:.2f}, {y:.2f}) is not reachable from the robot at ({here.x:.2f}, {here.y:.2f}) on the map"
    if not problem:
        return (x, y), ""
    if config.goal_policy == "nearest" and region:
        nearest = m.nearest_in(region, x, y)
        if nearest is not None:
            return nearest, f" (moved from ({x:.2f}, {y:.2f}): {problem.split(') ', 1)[1]})"
    return problem
