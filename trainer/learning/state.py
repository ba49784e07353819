"""Saving and restoring an agent's state by attribute name, so that no agent writes its
``state_dict`` by hand: modules, optimisers, buffers, noise processes and schedules (anything
with ``state_dict``/``load_state_dict``), numpy and torch generators, lists of those, and plain
values (counters), which are set back."""

from __future__ import annotations

from typing import Any, Iterable

import numpy as np
import torch

from hddpg.errors import HddpgError


class StateError(HddpgError):
    """An agent's saved state does not fit the agent (another version or configuration)."""


def save_state(owner: object, names: Iterable[str]) -> dict[str, Any]:
    """The state of ``owner``'s attributes ``names``."""
    return {name: _save(getattr(owner, name)) for name in names}


def load_state(owner: object, names: Iterable[str], state: dict[str, Any]) -> None:
    """Restore ``owner``'s attributes ``names`` from :func:`save_state`'s output."""
    for name in names:
        if name not in state:
            raise StateError(f"its agent state has no {name!r}; it holds {', '.join(sorted(state))} "
                             "(written by another version of the trainer?)")
        restored = _load(getattr(owner, name), state[name])
        if restored is not None:
            setattr(owner, name, restored)


def _save(value: Any) -> Any:
    if hasattr(value, "state_dict"):
        return value.state_dict()
    if isinstance(value, np.random.Generator):
        return value.bit_generator.state
    if isinstance(value, torch.Generator):
        return value.get_state()
    if isinstance(value, (list, tuple)):
        return [_save(v) for v in value]
    return value


def _load(current: Any, saved: Any) -> Any:
    """Restore ``current`` in place from ``saved``; a plain value is returned to be set instead."""
    if hasattr(current, "load_state_dict"):
        current.load_state_dict(saved)
    elif isinstance(current, np.random.Generator):
        current.bit_generator.state = saved
    elif isinstance(current, torch.Generator):
        current.set_state(saved)
    elif isinstance(current, (list, tuple)) and current and _stateful(current[0]):
        if len(current) != len(saved):
            raise StateError(f"it holds {len(saved)} states for {len(current)} of them "
                             "(another number of environments?)")
        for c, s in zip(current, saved):
            _load(c, s)
    else:
        return saved
    return None


def _stateful(value: Any) -> bool:
    return hasattr(value, "load_state_dict") or isinstance(value, (np.random.Generator, torch.Generator))
