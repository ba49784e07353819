"""A checkpoint holds plain data only (tensors, arrays, numbers, strings, dicts and lists), never
an object pickled by its module path, so that checkpoints written before the trainer's modules
moved still load and resume (``torch.load(weights_only=False)`` would look classes up by path)."""

from __future__ import annotations

import pickletools
import zipfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from hddpg.config import load
from hddpg.messages import Odom
from hddpg.observation import Beams
from trainer.algos.agent import make_agent
from trainer.config import ALGOS, TrainConfig, config_file
from trainer.runtime.env import Frame
from trainer.training.runner import Progress, Trial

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


def _frame(x: float, event: str | None = None) -> Frame:
    return Frame(beams=Beams(np.full(10, 1.5), 0, 0), odom=Odom(0, x, 0.0, 0.0, 0.0, 0.0), prev_action=(0.0, 0.0),
                 goal=(2.0, 0.0), spec=TrainConfig().obs.spec(), event=event)


@pytest.mark.parametrize("algo", ALGOS)
def test_a_checkpoint_refers_to_no_project_module(algo: str, tmp_path: Path):
    cfg = load(TrainConfig, [config_file(algo, 1)], ["learn.batch_size=8", "learn.update_path=plain"])
    agent = make_agent(cfg, 1, 0, WORKSPACE)
    agent.start_episode(0, _frame(0.0))
    for k in range(12):
        frame, nxt = _frame(0.05 * k), _frame(0.05 * (k + 1), event="collision" if k == 11 else None)
        agent.observe(0, frame, agent.act(0, frame), -8.0, nxt, k == 11)
        agent.learn(1)
    agent.end_episode(0)
    path = tmp_path / "checkpoint.pt"
    Trial(cfg, agent, SimpleNamespace(maze=MAZE), Progress(episodes=1, steps=12), path, 0, 0).save(path)
    project = {g for g in pickled_globals(path) if g.split(".")[0] in PACKAGES}
    assert not project, f"a {algo} checkpoint pickles objects by module path: {sorted(project)}"
    assert torch.load(path, weights_only=False)["progress"]["steps"] == 12


def test_the_scan_finds_a_pickled_class(tmp_path: Path):
    path = tmp_path / "object.pt"
    torch.save({"progress": Progress()}, path)
    assert "trainer.training.runner.Progress" in pickled_globals(path)
