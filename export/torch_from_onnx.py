"""Torch actors rebuilt from a bundle's ONNX weights (for comparisons such as ``hddpg bench
serve``): the exported initializers keep the torch parameter names. A D4PG bundle's low model
is its whole deterministic policy (:class:`trainer.d4pg.ChosenAction`)."""

from __future__ import annotations

from pathlib import Path

import onnx
import torch
from onnx import numpy_helper

from hddpg.manifest import Manifest
from trainer.d4pg import ChosenAction
from trainer.networks import Actor, Critic, HighActor


def _state_dict(path: Path) -> dict[str, torch.Tensor]:
    model = onnx.load(str(path))
    return {init.name: torch.from_numpy(numpy_helper.to_array(init).copy()) for init in model.graph.initializer}


def actors_from_bundle(bundle: Path) -> dict[str, torch.nn.Module]:
    """The bundle's actors as torch modules with the same weights."""
    manifest = Manifest.read(bundle)
    cfg = manifest.training.config
    obs_dim, task = manifest.observation.low_dim, manifest.task

    def actor() -> Actor:
        return Actor(obs_dim, 2, task.v_max, task.w_max, layer_norm=cfg["learn"].get("layer_norm", False))

    low: torch.nn.Module = actor()
    if manifest.algo == "d4pg":  # both actors and the critics choosing between them
        low = ChosenAction([actor(), actor()], [Critic(obs_dim, 2, 2), Critic(obs_dim, 2, 2)])
    low.load_state_dict(_state_dict(bundle / manifest.models["low"].file), strict=False)
    actors: dict[str, torch.nn.Module] = {"low": low.eval()}
    if manifest.hierarchical:
        high = HighActor(4, task.subgoal_radius, manifest.workspace.as_list(),
                         layer_norm=cfg["learn"].get("layer_norm", False),
                         min_distance=cfg["hierarchy"].get("min_subgoal_distance", 0.0),
                         goal_frame=cfg["hierarchy"].get("subgoal_frame", "world") == "goal")
        high.load_state_dict(_state_dict(bundle / manifest.models["high"].file), strict=False)
        actors["high"] = high.eval()
    return actors
