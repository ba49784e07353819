"""The reset request of ``<ns>/sim/reset``: a JSON object, validated field by field.

Fields (all optional; an empty request resets to the bridge's scenario at the world's start, or,
in a world without scenarios, toward a goal drawn from the free space reachable from the start):

- ``scenario``: scenario number of the world (sets goal and max_steps), or
- ``goal``: ``[x, y]`` inside the world, or ``null``: no goal, the episode ends only on a
  collision or a time-out (a tour: the goals come from elsewhere, one after another);
- ``start``: ``[x, y, yaw]`` (default: the world's start pose);
- ``seed``: integer in [0, 2**63) seeding start jitter and sensor noise;
- ``max_steps``: integer episode length before a time-out, in [1, 100000];
- ``jitter_xy``: start drawn uniformly within this radius (m), at most half a maze cell (0.5 m in
  other worlds);
  ``jitter_yaw``: yaw offset drawn uniformly in [-jitter_yaw, jitter_yaw] (rad), at most pi;
- ``realism``: this episode's values of realism keys, ``{"lidar.dropout_prob": 0.12, ...}``
  (:data:`sim_bridge.realism.EPISODE_KEYS`, each within its config bounds);
- ``world``: a generated world, ``random:SEED[:KIND]``, to run this episode and the next ones in
  (the bridge rebuilds its model when it differs from the one it runs; the other fields are
  checked against it); a training over many worlds names one in every reset.

A request longer than :data:`MAX_REQUEST_BYTES` is refused before it is parsed; integers of more
than 20 digits are never converted (Python refuses 4300 digits and more with a ValueError).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Callable

from hddpg.errors import ConfigError, HddpgError
from hddpg.world import World
from sim_bridge.config import SimConfig
from sim_bridge.realism import episode_config
from sim_bridge.simulator import DRAW_GOAL

FIELDS = ("scenario", "goal", "start", "seed", "max_steps", "jitter_xy", "jitter_yaw", "realism", "world")
MAX_REQUEST_BYTES = 16384
"""A reset request is a small flat object; anything longer is refused unparsed."""
MAX_SEED = 2**63
MAX_STEPS = 100_000
MAX_INT_DIGITS = 20
MAX_JITTER = 0.5
"""The largest ``jitter_xy`` (m) in a world that is not a maze."""


class HugeInt:
    """A JSON integer of more digits than any field accepts, kept unconverted."""

    def __init__(self, digits: int) -> None:
        self.digits = digits

    def __repr__(self) -> str:
        return f"an integer of {self.digits} digits"


def _parse_int(text: str) -> int | HugeInt:
    digits = len(text.lstrip("-"))
    return int(text) if digits <= MAX_INT_DIGITS else HugeInt(digits)


class ResetError(HddpgError):
    """A reset request that cannot be honoured; the message says which field and why."""


@dataclass(frozen=True)
class ResetRequest:
    """A validated reset request."""

    scenario: int | None
    goal: tuple[float, float] | str | None
    """The goal, None (none), or :data:`sim_bridge.simulator.DRAW_GOAL`."""
    start: tuple[float, float, float]
    seed: int | None
    max_steps: int
    jitter_xy: float
    jitter_yaw: float
    realism: dict[str, Any]
    world: World
    """The world the episode runs in (the bridge's own, or the one ``world`` named)."""


def _finite(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ResetError(f"'{name}' must be a finite number, got {value!r}")
    return float(value)


def _integer(value: Any, name: str, low: int, high: int, what: str) -> int:
    """``value`` as an integer in [low, high], or a ResetError naming the field and ``what`` it must be."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ResetError(f"'{name}' must be {what}, got {value!r}")
    return value


def _bounded(data: dict[str, Any], name: str, high: float, unit: str) -> float:
    """The optional number ``data[name]`` (default 0) in [0, high], or a ResetError naming it."""
    value = _finite(data.get(name, 0.0), name)
    if not 0.0 <= value <= high:
        raise ResetError(f"'{name}' must be in [0, {high:g}] {unit}, got {value!r}")
    return value


def _realism(value: Any) -> dict[str, Any]:
    """The ``realism`` field: an object of realism keys whose values are within their bounds."""
    if not isinstance(value, dict):
        raise ResetError(f"'realism' must be an object of realism keys and values, got {value!r}")
    if any(isinstance(v, HugeInt) for v in value.values()):
        raise ResetError("'realism' holds an integer of more than 20 digits")
    try:
        episode_config(SimConfig(), value)
    except ConfigError as err:
        raise ResetError(f"'realism': {err}") from None
    return dict(value)


def _load(payload: bytes) -> Any:
    """The JSON value of a request, refused (never crashing) when too long, too deep or not JSON."""
    if len(payload) > MAX_REQUEST_BYTES:
        raise ResetError(f"request is {len(payload)} bytes; at most {MAX_REQUEST_BYTES} are accepted")
    try:
        return json.loads(payload.decode() or "{}", parse_int=_parse_int) if payload else {}
    except RecursionError as err:
        raise ResetError("request nests too deeply (a reset request is a flat JSON object)") from err
    except (UnicodeDecodeError, ValueError) as err:
        raise ResetError(f"request is not JSON ({err})") from err


def _bounds_of(world: World) -> str:
    return f"the {'maze' if world.maze is not None else 'world'} bounds {list(world.bounds)}"


def parse_reset(payload: bytes, world: World, default_scenario: int | None,
                world_of: Callable[[str], World] | None = None) -> ResetRequest:
    """Validate a reset request's JSON bytes against ``world``, or against the world its ``world``
    field names (``world_of`` makes it, raising a :class:`ResetError` for a spec it refuses; None:
    the field is refused)."""
    data = _load(payload)
    if not isinstance(data, dict):
        raise ResetError(f"request must be a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - set(FIELDS))
    if unknown:
        raise ResetError(f"unknown field '{unknown[0]}'; expected any of {', '.join(FIELDS)}")
    if "world" in data:
        if world_of is None:
            raise ResetError("'world': this bridge does not switch worlds")
        if not isinstance(data["world"], str):
            raise ResetError(f"'world' must be a string random:SEED[:KIND], got {data['world']!r}")
        world = world_of(data["world"])
    if "scenario" in data and "goal" in data:
        raise ResetError("give 'scenario' or 'goal', not both")
    implied = None if "goal" in data or not world.scenarios else default_scenario
    scenario = data.get("scenario", implied)
    goal: tuple[float, float] | str | None
    if scenario is not None:
        if isinstance(scenario, bool) or not isinstance(scenario, int) or scenario not in world.scenarios:
            known = ", ".join(str(k) for k in sorted(world.scenarios)) or "none (this world has no scenarios)"
            raise ResetError(f"'scenario' must be one of {known}, got {scenario!r}")
        goal = world.scenario_goal(scenario)
        max_steps = world.scenarios[scenario].max_steps
    elif "goal" not in data:
        goal, max_steps = DRAW_GOAL, 500
    else:
        g = data["goal"]
        if g is None:
            goal = None
        elif not isinstance(g, list) or len(g) != 2:
            raise ResetError(f"'goal' must be [x, y] or null, got {g!r}")
        else:
            goal = (_finite(g[0], "goal x"), _finite(g[1], "goal y"))
            if not world.inside(*goal):
                raise ResetError(f"'goal' {list(goal)} lies outside {_bounds_of(world)}")
        max_steps = 500
    if "max_steps" in data:
        max_steps = _integer(data["max_steps"], "max_steps", 1, MAX_STEPS,
                             f"a positive integer up to {MAX_STEPS}")
    start = world.start
    if "start" in data:
        s = data["start"]
        if not isinstance(s, list) or len(s) not in (2, 3):
            raise ResetError(f"'start' must be [x, y, yaw], got {s!r}")
        start = (_finite(s[0], "start x"), _finite(s[1], "start y"),
                 _finite(s[2], "start yaw") if len(s) == 3 else 0.0)
        if not world.inside(start[0], start[1]):
            raise ResetError(f"'start' {s} lies outside {_bounds_of(world)}")
    seed = data.get("seed")
    if seed is not None:
        seed = _integer(seed, "seed", 0, MAX_SEED - 1, "a non-negative integer below 2**63")
    if world.maze is not None:
        jitter_xy = _bounded(data, "jitter_xy", world.maze.cell_size / 2, "m (half a cell)")
    else:
        jitter_xy = _bounded(data, "jitter_xy", MAX_JITTER, "m")
    jitter_yaw = _bounded(data, "jitter_yaw", math.pi, "rad")
    realism = _realism(data["realism"]) if "realism" in data else {}
    return ResetRequest(scenario, goal, start, seed, max_steps, jitter_xy, jitter_yaw, realism,  # type: ignore[arg-type]
                        world)
