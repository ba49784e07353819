"""A checkpoint holds plain data only (tensors, arrays, numbers, strings, dicts and lists), never
an object pickled by its module path, so that checkpoints written before the trainer's modules
moved still load and resume (``torch.load(weights_only=False)`` would look classes up by path)."""

from __future__ import annotations

import pickletools
import zipfile
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch

from hddpg.config import load
from trainer.algos.agent import make_agent
from trainer.config import ALGOS, TrainConfig, config_file
from trainer.training.runner import Progress, Trial

from agent_episode import collision_episode
from import_graph import PACKAGES

WORKSPACE = [-4.7, 4.7, -4.7, 4.7]
MAZE = {"workspace": WORKSPACE, "name": "paper", "scenarios": {"1": {"goal": [2.0, 0.0]}}}


def pickled_globals(path: Path) -> set[str]:
    """The ``module.name`` of every class or function a torch checkpoint's pickle refers to."""
    with zipfile.ZipFile(path) as z:
        data = z.read(next(n for n in z.namelist() if n.endswith("data.pkl")))
    found, strings = set(), []
    for op, arg, _ in pickletools.genops(data):
        if op.name in ("SHORT_BINUNICODE", "BINUNICODE", "UNICODE"):
            strings.append(arg)
        elif op.name == "STACK_GLOBAL":
            found.add(".".join(strings[-2:]))
        elif op.name == "GLOBAL":
            found.add(arg.replace(" ", "."))
    return found


@pytest.mark.parametrize("algo", ALGOS)
def test_a_checkpoint_refers_to_no_project_module(algo: str, tmp_path: Path):
    cfg = load(TrainConfig, [config_file(algo, 1)], ["learn.batch_size=8", "learn.update_path=plain"])
    agent = make_agent(cfg, 1, 0, WORKSPACE)
    collision_episode(agent)
    path = tmp_path / "checkpoint.pt"
    Trial(cfg, agent, SimpleNamespace(maze=MAZE), Progress(episodes=1, steps=12), path, 0, 0).save(path)
    project = {g for g in pickled_globals(path) if g.split(".")[0] in PACKAGES}
    assert not project, f"a {algo} checkpoint pickles objects by module path: {sorted(project)}"
    assert torch.load(path, weights_only=False)["progress"]["steps"] == 12


def test_the_scan_finds_a_pickled_class(tmp_path: Path):
    path = tmp_path / "object.pt"
    torch.save({"progress": Progress()}, path)
    assert "trainer.training.runner.Progress" in pickled_globals(path)
