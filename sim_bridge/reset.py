"""The reset request of ``<ns>/sim/reset``: a JSON object, validated field by field.

Fields (all optional; an empty request resets to the bridge's scenario at the maze's start):

- ``scenario``: scenario number of the maze (sets goal and max_steps), or
- ``goal``: ``[x, y]`` inside the maze;
- ``start``: ``[x, y, yaw]`` (default: the maze's start pose);
- ``seed``: integer seeding start jitter and sensor noise;
- ``max_steps``: integer episode length before a time-out;
- ``jitter_xy``: start drawn uniformly within this radius (m); ``jitter_yaw``: yaw offset drawn
  uniformly in [-jitter_yaw, jitter_yaw] (rad).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from hddpg.errors import HddpgError
from sim_bridge.maze import Maze

FIELDS = ("scenario", "goal", "start", "seed", "max_steps", "jitter_xy", "jitter_yaw")


class ResetError(HddpgError):
    """A reset request that cannot be honoured; the message says which field and why."""


@dataclass(frozen=True)
class ResetRequest:
    """A validated reset request."""

    scenario: int | None
    goal: tuple[float, float]
    start: tuple[float, float, float]
    seed: int | None
    max_steps: int
    jitter_xy: float
    jitter_yaw: float


def _finite(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ResetError(f"'{name}' must be a finite number, got {value!r}")
    return float(value)


def parse_reset(payload: bytes, maze: Maze, default_scenario: int) -> ResetRequest:
    """Validate a reset request's JSON bytes against ``maze``."""
    try:
        data = json.loads(payload.decode() or "{}") if payload else {}
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ResetError(f"request is not JSON ({err})") from err
    if not isinstance(data, dict):
        raise ResetError(f"request must be a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - set(FIELDS))
    if unknown:
        raise ResetError(f"unknown field '{unknown[0]}'; expected any of {', '.join(FIELDS)}")
    if "scenario" in data and "goal" in data:
        raise ResetError("give 'scenario' or 'goal', not both")
    scenario = data.get("scenario", None if "goal" in data else default_scenario)
    if scenario is not None:
        if isinstance(scenario, bool) or not isinstance(scenario, int) or scenario not in maze.scenarios:
            known = ", ".join(str(k) for k in sorted(maze.scenarios))
            raise ResetError(f"'scenario' must be one of {known}, got {scenario!r}")
        goal = maze.scenario_goal(scenario)
        max_steps = maze.scenarios[scenario].max_steps
    else:
        g = data["goal"]
        if not isinstance(g, list) or len(g) != 2:
            raise ResetError(f"'goal' must be [x, y], got {g!r}")
        goal = (_finite(g[0], "goal x"), _finite(g[1], "goal y"))
        if not maze.inside(*goal):
            raise ResetError(f"'goal' {list(goal)} lies outside the maze bounds {list(maze.bounds)}")
        max_steps = 500
    if "max_steps" in data:
        m = data["max_steps"]
        if isinstance(m, bool) or not isinstance(m, int) or m < 1:
            raise ResetError(f"'max_steps' must be a positive integer, got {m!r}")
        max_steps = m
    start = maze.start
    if "start" in data:
        s = data["start"]
        if not isinstance(s, list) or len(s) not in (2, 3):
            raise ResetError(f"'start' must be [x, y, yaw], got {s!r}")
        start = (_finite(s[0], "start x"), _finite(s[1], "start y"),
                 _finite(s[2], "start yaw") if len(s) == 3 else 0.0)
        if not maze.inside(start[0], start[1]):
            raise ResetError(f"'start' {s} lies outside the maze bounds {list(maze.bounds)}")
    seed = data.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ResetError(f"'seed' must be a non-negative integer, got {seed!r}")
    jitter_xy = _finite(data.get("jitter_xy", 0.0), "jitter_xy")
    jitter_yaw = _finite(data.get("jitter_yaw", 0.0), "jitter_yaw")
    if jitter_xy < 0 or jitter_yaw < 0:
        raise ResetError("'jitter_xy' and 'jitter_yaw' must be >= 0")
    return ResetRequest(scenario, goal, start, seed, max_steps, jitter_xy, jitter_yaw)
