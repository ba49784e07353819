"""Checkpoints and run logs that survive a kill at any moment.

A checkpoint is written to a temporary file in the same folder, flushed to disk, then renamed
over the previous one (``os.replace`` is atomic), so a reader sees either the old or the new
checkpoint, never half of one. The episode log is JSON lines, appended and flushed per episode;
on resume it is cut back to the episodes the checkpoint contains.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch

from hddpg.errors import HddpgError
from trainer.learning.state import StateError

"""A bundle's networks for fine-tuning (``hddpg export --warm-start``; the server never reads it)."""


class CheckpointError(HddpgError):
    """A checkpoint is missing or unreadable; the message names the file."""


def save_atomic(state: dict[str, Any], path: Path) -> None:
    """Write ``state`` to ``path`` atomically."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        torch.save(state, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Read a checkpoint, or raise CheckpointError naming it."""
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint")
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # torch raises pickle, zip and runtime errors
        raise CheckpointError(f"{path}: not a readable checkpoint ({err})") from err


def networks_only(state: dict[str, Any], networks: tuple[str, ...]) -> dict[str, Any]:
    """A checkpoint cut to what a fine-tuning run starts from: the config and the agent's networks
    with their targets; optimisers, buffers, noise and counters start new."""
    kept = ("actor", "critic", "actor_target", "critic_target")
    return {"config": state["config"],
            "agent": {name: {k: state["agent"][name][k] for k in kept} for name in networks}}


def restore(agent: Any, state: dict[str, Any], path: Path) -> None:
    """Load a checkpoint's agent state into ``agent``, or raise CheckpointError naming the file."""
    try:
        agent.load_state_dict(state)
    except StateError as err:
        raise CheckpointError(f"{path}: {err}") from None


class EpisodeLog:
    """Append-only JSON-lines log of episodes, cut back to ``keep`` lines when resuming."""

    def __init__(self, path: Path, keep: int | None = None) -> None:
        self.path = path
        if keep is not None and path.exists():
            lines = path.read_text().splitlines()[:keep]
            tmp = path.with_name(f".{path.name}.tmp")
            tmp.write_text("".join(line + "\n" for line in lines))
            os.replace(tmp, path)
        elif keep is None and path.exists():
            path.unlink()
        self._file = open(path, "a")

    def write(self, record: dict[str, Any]) -> None:
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_episodes(path: Path) -> list[dict[str, Any]]:
    """Every complete line of an episode log (a torn last line after a kill is skipped)."""
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out
