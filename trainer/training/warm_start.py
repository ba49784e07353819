"""Starting a run's networks from earlier work instead of from scratch: a checkpoint's networks, or
those a bundle exported with ``--warm-start`` carries (``run.init_from``, optionally the low level
only, ``run.init_levels``), or a bundle's low actor (``run.init_low_bundle``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from export.torch_from_onnx import onnx_weights
from hddpg.errors import HddpgError
from hddpg.manifest import Manifest
from trainer.learning.state import StateError, load_state
from trainer.run_files import WARM_START
from trainer.runtime.checkpoint import CheckpointError, load_checkpoint


def warm_start(agent: Any, path: Path, levels: str = "all") -> None:
    """Start ``agent``'s networks, their targets and optimisers from the checkpoint at ``path``
    (``run.init_from``): same algorithm, same network shapes; buffers, noise and counters stay new.
    ``levels="low"`` (``run.init_levels``) takes a hierarchy's low level only. ``path`` may be a
    bundle folder exported with ``--warm-start``."""
    if path.is_dir():
        if not (path / WARM_START).is_file():
            raise CheckpointError(f"run.init_from {path}: a folder without {WARM_START} (a bundle carries its "
                                  f"networks only when exported with 'hddpg export --warm-start')")
        path = path / WARM_START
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
