"""Torch policies rebuilt from a bundle's ONNX weights (for comparisons such as ``hddpg bench
serve``): the exported initializers keep the torch parameter names of the agent's
``policies()``, so any registered algorithm rebuilds (a D4PG bundle's low model is its whole
deterministic policy, :class:`trainer.algos.d4pg.ChosenAction`)."""

from __future__ import annotations

from pathlib import Path

import onnx
import torch
from onnx import numpy_helper

from hddpg.config import from_dict
from hddpg.manifest import Manifest
from trainer.algos.agent import make_agent
from trainer.config import TrainConfig


def onnx_weights(path: Path) -> dict[str, torch.Tensor]:
    """An exported model's weights under their torch parameter names."""
    model = onnx.load(str(path))
    return {init.name: torch.from_numpy(numpy_helper.to_array(init).copy()) for init in model.graph.initializer}


def actors_from_bundle(bundle: Path) -> dict[str, torch.nn.Module]:
    """The bundle's policies as torch modules with the same weights: the networks its algorithm's
    agent builds under the training config the manifest records, loaded from the ONNX files."""
    manifest = Manifest.read(bundle)
    cfg = from_dict(TrainConfig, manifest.training.config)
    cfg.run.device, cfg.learn.update_path = "cpu", "plain"
    policies = make_agent(cfg, 1, 0, manifest.workspace.as_list()).policies()
    for name, module in policies.items():
        module.load_state_dict(onnx_weights(bundle / manifest.models[name].file), strict=False)
        module.eval()
    return policies
