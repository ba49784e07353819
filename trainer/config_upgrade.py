"""Training configs of earlier versions, read as the current one.

Runs, checkpoints and bundle manifests keep the config they were trained with. Keys retired
since (options measured not to help, docs/training.md's log) are read at their old default
with a one-line notice and refused at any other value, naming the key; keys moved into a
section (the flat ``run.anywhere_*`` into ``anywhere:``) are mapped, with a notice. A sealed
bundle's recorded config is read without the notice (:func:`without_notices`): nothing its
reader could change.
"""

from __future__ import annotations

import copy
import logging
from contextlib import contextmanager
from typing import Any, Iterator

from hddpg.errors import ConfigError

log = logging.getLogger("trainer.config")

RETIRED: dict[str, Any] = {
    "learn.warmup": 0,
    "learn.layer_norm": False,
    "learn.her_high_ratio": 0.0,
    "noise.high_param_target": 0.0,
    "noise.adapt_against": "probe",
    "hierarchy.goal_shaping": 0.0,
    "hierarchy.random_subgoal_steps": 0,
    "hierarchy.random_subgoal_prob": 0.0,
    "hierarchy.hindsight_window": 0,
    "hierarchy.hindsight_stride": 5,
    "run.anywhere_frontier": 0.0,
    "obs.beam_mode": "nearest",
}
"""Retired key -> the default it had (the only value still read)."""

MOVED: dict[str, str] = {  # the notice calls them the run.anywhere* keys
    "run.anywhere": "anywhere.enabled",
    **{f"run.anywhere_{name}": f"anywhere.{name}"
       for name in ("to_target", "max_cells", "grow", "window", "targets", "steps_per_move", "max_distance",
                    "grow_distance", "steps_per_metre")},
}
"""Old key -> where it lives now."""

_told: set[str] = set()


def upgrade(tree: dict[str, Any]) -> dict[str, Any]:
    """``tree`` (a nested config mapping) with retired keys at their default dropped and moved keys
    mapped, told in one line; a retired key at another value, or a moved key that disagrees with
    its new place, is a ConfigError naming it. ``tree`` itself is left as it was."""
    out = copy.deepcopy(tree)
    dropped, mapped = [], []
    for key, default in RETIRED.items():
        found, value = _pop(out, key)
        if not found:
            continue
        if value != default:
            raise ConfigError(f"config key '{key}' was retired (docs/training.md's log says why): "
                              f"{value!r} cannot be trained any more; remove the key (only its old default "
                              f"{default!r} is still read)")
        dropped.append(key)
    for old, new in MOVED.items():
        found, value = _pop(out, old)
        if not found:
            continue
        section, leaf = new.split(".")
        node = out.setdefault(section, {})
        if isinstance(node, dict) and leaf in node and node[leaf] != value:
            raise ConfigError(f"config key '{old}' ({value!r}) is now '{new}', which is also given ({node[leaf]!r}); "
                              f"keep only '{new}'")
        if isinstance(node, dict):
            node[leaf] = value
        mapped.append(old)
    if dropped or mapped:
        _notice("a config of an earlier version, read as this one: " + "; ".join(
            part for part in (f"retired keys at their old defaults ignored ({', '.join(dropped)})" if dropped else "",
                              f"{len(mapped)} run.anywhere* keys read from their new section anywhere:" if mapped
                              else "") if part))
    return out


def _pop(tree: dict[str, Any], dotted: str) -> tuple[bool, Any]:
    section, leaf = dotted.split(".")
    node = tree.get(section)
    if not isinstance(node, dict) or leaf not in node:
        return False, None
    return True, node.pop(leaf)


_silenced = 0


@contextmanager
def without_notices() -> Iterator[None]:
    """Upgrade configs read inside the block without the one-line notices (errors still raise)."""
    global _silenced
    _silenced += 1
    try:
        yield
    finally:
        _silenced -= 1


def _notice(text: str) -> None:
    if _silenced:
        return
    if text not in _told:
        _told.add(text)
        log.warning(text)
