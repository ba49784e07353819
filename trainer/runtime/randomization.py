"""Domain randomisation: each training episode draws the sim's realism values (issue 16).

With ``realism.randomize`` the trainer sends every reset a ``realism`` object: the fixed values
of ``realism.fixed`` and, for each key of ``realism.ranges``, a value drawn uniformly in its
``[low, high]`` (an integer for integer keys) from a generator seeded by the episode's seed, so
that a resumed or repeated run draws the same values. The sim validates them like any reset
field; the episode log records what was drawn.
"""

from __future__ import annotations

import math
import typing
from typing import Any

import numpy as np

from hddpg.errors import ConfigError
from sim_bridge.config import SimConfig
from sim_bridge.realism import EPISODE_KEYS

STREAM = 16
"""Mixed into the episode seed, so that the draws are independent of the sim's own noise."""


def _kind(key: str) -> type:
    """The Python type of a sim config key (``lidar.dropout_prob`` -> float)."""
    section, name = key.split(".")
    hints = typing.get_type_hints(SimConfig)
    return typing.get_type_hints(hints[section])[name]


class RealismDraw:
    """Per-episode realism values from ranges around the measured ones."""

    def __init__(self, ranges: dict[str, Any], fixed: dict[str, Any]) -> None:
        """Check ``ranges`` (numeric realism keys -> [low, high]) and ``fixed`` (realism keys)."""
        for key in [*ranges, *fixed]:
            if key not in EPISODE_KEYS:
                raise ConfigError(f"config key 'realism': '{key}' is not a realism key; expected any of "
                                  f"{', '.join(EPISODE_KEYS)}")
        self.ranges: dict[str, tuple[float, float, type]] = {}
        for key, bounds in sorted(ranges.items()):
            kind = _kind(key)
            if kind not in (int, float):
                raise ConfigError(f"config key 'realism.ranges.{key}': only numeric keys are drawn; "
                                  f"put a {kind.__name__} value in realism.fixed")
            if (not isinstance(bounds, (list, tuple)) or len(bounds) != 2
                    or not all(isinstance(b, (int, float)) and math.isfinite(b) for b in bounds)
                    or bounds[0] > bounds[1]):
                raise ConfigError(f"config key 'realism.ranges.{key}': {bounds!r} is not allowed: expected "
                                  "[low, high] with low <= high")
            self.ranges[key] = (float(bounds[0]), float(bounds[1]), kind)
        self.fixed = dict(fixed)

    def draw(self, seed: int | None) -> dict[str, Any]:
        """The realism values of the episode seeded ``seed`` (fresh entropy when None)."""
        rng = np.random.default_rng(None if seed is None else [seed, STREAM])
        out = dict(self.fixed)
        for key, (low, high, kind) in self.ranges.items():
            out[key] = (int(rng.integers(int(low), int(high) + 1)) if kind is int
                        else round(float(rng.uniform(low, high)), 6))
        return out


def from_config(realism: Any) -> RealismDraw | None:
    """The draw of a trainer config's ``realism`` section, None unless ``randomize``."""
    if not realism.randomize:
        return None
    return RealismDraw(realism.ranges, realism.fixed)
