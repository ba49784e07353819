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
from hddpg.manifest import Manifest
from trainer.learning.state import StateError, load_state

CHECKPOINT = "checkpoint.pt"
EPISODES = "episodes.jsonl"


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


def warm_start(agent: Any, path: Path, levels: str = "all") -> None:
    """Start ``agent``'s networks, their targets and optimisers from the checkpoint at ``path``
    (``run.init_from``): same algorithm, same network shapes; buffers, noise and counters stay new.
    ``levels="low"`` (``run.init_levels``) takes a hierarchy's low level only."""
    state = load_checkpoint(path)
    algo = state.get("config", {}).get("run", {}).get("algo")
    if algo != agent.name:
        raise CheckpointError(f"run.init_from {path}: a {algo} checkpoint cannot start a {agent.name} run")
    networks = agent.NETWORKS
    if levels == "low":
        if "low" not in networks:
            raise CheckpointError(f"run.init_levels: low takes a hierarchy's low level; a {agent.name} run has none")
        networks = ("low",)
    try:
        load_state(agent, networks, state["agent"])
    except (StateError, RuntimeError) as err:  # torch names the mismatched tensors
        raise CheckpointError(f"run.init_from {path}: its networks do not fit this run's config ({err})") from None


def low_from_bundle(agent: Any, bundle: Path) -> None:
    """Start a hierarchy's low actor and its target from a bundle's low model
    (``run.init_low_bundle``): same observation and action layout, the critic new."""
    from export.torch_from_onnx import onnx_weights

    where = f"run.init_low_bundle {bundle}"
    try:
        manifest = Manifest.read(bundle)
        weights = onnx_weights(bundle / manifest.models["low"].file)
    except (OSError, KeyError, ValueError, HddpgError) as err:
        raise CheckpointError(f"{where}: not a hierarchical bundle with a low model ({err})") from None
    if "low" not in getattr(agent, "NETWORKS", ()):
        raise CheckpointError(f"{where}: a {agent.name} run has no low level to start")
    try:
        agent.low.actor.load_state_dict(weights)
        agent.low.actor_target.load_state_dict(weights)
    except RuntimeError as err:
        raise CheckpointError(f"{where}: its low model does not fit this run's low actor ({err})") from None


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
