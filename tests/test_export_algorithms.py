"""Export of every algorithm: the bundle's low model is the policy the evaluation runs, compared
with torch on random inputs; for D4PG both actors and the critics choosing between them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from hddpg.config import load, to_dict
from trainer.runtime.checkpoint import save_atomic
from trainer.config import TrainConfig, config_file
from trainer.algos.agent import make_agent
from trainer.training.runner import Progress

WORKSPACE = [-4.7, 4.7, -4.7, 4.7]


def random_checkpoint(algo: str, path: Path, overrides: list[str] | None = None) -> object:
    """A checkpoint of an untrained agent whose weights and biases are all random."""
    torch.manual_seed(1)
    cfg = load(TrainConfig, [config_file(algo, 1)], overrides or [])
    agent = make_agent(cfg, 1, 0, WORKSPACE)
    with torch.no_grad():
        for module in agent.policies().values():
            for p in module.parameters():
                p.copy_(torch.randn_like(p) * 0.3)
    save_atomic({"agent": agent.state_dict(), "progress": Progress().__dict__, "config": to_dict(cfg),
                 "workspace": WORKSPACE, "goal": [-2.5, 2.5], "maze": "paper"}, path)
    return agent


def random_inputs(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    state = np.concatenate([rng.uniform(0, 1, (n, 10)), rng.uniform(0, 0.22, (n, 1)), rng.uniform(-1, 1, (n, 1)),
                            rng.uniform(-np.pi, np.pi, (n, 1)), rng.uniform(0, 3, (n, 1)),
                            rng.uniform(-5, 5, (n, 2))], axis=1).astype(np.float32)
    return state, rng.uniform(-5, 5, (n, 2)).astype(np.float32)


@pytest.mark.parametrize("algo", ["ddpg", "d4pg", "td3", "hddpg"])
def test_the_exported_low_model_is_the_evaluated_policy(algo: str, tmp_path: Path):
    import onnxruntime as ort
    import yaml

    from export.bundle_writer import ROUNDING_MARGIN, export_bundle

    torch.set_num_threads(1)
    agent = random_checkpoint(algo, tmp_path / "checkpoint.pt")
    report = export_bundle(tmp_path / "checkpoint.pt", tmp_path / "bundle", samples=2000)
    assert set(report["max_abs_diff"]) == ({"low", "high"} if algo == "hddpg" else {"low"})
    rounding = report["float32_rounding"]      # torch's own against float64, on this CPU
    assert all(d <= max(1e-5, ROUNDING_MARGIN * rounding[m]) for m, d in report["max_abs_diff"].items())
    manifest = yaml.safe_load((tmp_path / "bundle" / "policy.yaml").read_text())
    assert set(manifest["models"]) == set(report["max_abs_diff"]) and manifest["algo"] == algo

    state, goal = random_inputs(300, np.random.default_rng(2))
    low = ort.InferenceSession(str(tmp_path / "bundle" / "low.onnx"), providers=["CPUExecutionProvider"])
    onnx_actions = low.run(None, {"state": state, "goal": goal})[0]
    with torch.no_grad():
        torch_actions = agent.policies()["low"](torch.from_numpy(state), torch.from_numpy(goal)).numpy()
    assert np.max(np.abs(onnx_actions - torch_actions)) <= 1e-5
    if algo != "hddpg":  # the flat agents act on the final goal: what evaluation runs, one input at a time
        chosen = np.array([agent.choose(s, tuple(g)) for s, g in zip(state, goal)])
        assert np.max(np.abs(onnx_actions - chosen)) <= 1e-5
    if algo == "d4pg":
        with torch.no_grad():
            first, second = (p.actor(torch.from_numpy(state), torch.from_numpy(goal)).numpy() for p in agent.pairs)
        from_first = np.all(np.abs(onnx_actions - first) <= 1e-5, axis=1)
        from_second = np.all(np.abs(onnx_actions - second) <= 1e-5, axis=1)
        assert np.all(from_first | from_second)
        assert from_first.any() and from_second.any(), "both actors are chosen on some inputs"


def test_torch_rebuilt_from_a_d4pg_bundle_is_the_whole_policy(tmp_path: Path):
    from export.bundle_writer import export_bundle
    from export.torch_from_onnx import actors_from_bundle

    agent = random_checkpoint("d4pg", tmp_path / "checkpoint.pt")
    export_bundle(tmp_path / "checkpoint.pt", tmp_path / "bundle", samples=1000)
    rebuilt = actors_from_bundle(tmp_path / "bundle")["low"]
    state, goal = (torch.from_numpy(a) for a in random_inputs(200, np.random.default_rng(3)))
    with torch.no_grad():
        assert torch.allclose(rebuilt(state, goal), agent.policies()["low"](state, goal), atol=1e-6)


class _Valued(torch.nn.Module):
    """A critic that values every action at ``value``."""

    def __init__(self, value: float) -> None:
        super().__init__()
        self.value = torch.nn.Parameter(torch.tensor(value))

    def forward(self, state: torch.Tensor, goal: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return state[:, 0] * 0.0 + self.value


@pytest.mark.parametrize("torch_second, accepted", [(100.0 - 1e-4, True), (99.0, False)])
def test_the_export_check_lets_a_near_tie_choose_either_actor_and_nothing_else(
        torch_second: float, accepted: bool, tmp_path: Path):
    from export.bundle_writer import _compare, _export
    from trainer.algos.d4pg import ChosenAction
    from trainer.learning.networks import low_actor

    torch.manual_seed(4)
    cfg = TrainConfig()
    actors = [low_actor(16, cfg.task), low_actor(16, cfg.task)]
    state, goal = random_inputs(50, np.random.default_rng(5))
    onnx_policy = ChosenAction(actors, [_Valued(100.0), _Valued(100.0 + 1e-4)])     # chooses the second
    _export(onnx_policy, (torch.from_numpy(state[:1]), torch.from_numpy(goal[:1])), ["state", "goal"], "action",
            tmp_path / "low.onnx")
    torch_policy = ChosenAction(actors, [_Valued(100.0), _Valued(torch_second)])       # chooses the first
    diff, _ = _compare(tmp_path / "low.onnx", torch_policy, {"state": state, "goal": goal})
    assert (diff <= 1e-5) == accepted


def test_a_high_level_of_another_size_exports_and_matches_torch(tmp_path: Path):
    """hierarchy.high_hidden and high_depth: the bundle's high model is the sized actor."""
    import onnxruntime as ort

    from export.bundle_writer import ROUNDING_MARGIN, export_bundle

    torch.set_num_threads(1)
    agent = random_checkpoint("hddpg", tmp_path / "checkpoint.pt", ["hierarchy.high_hidden=64", "hierarchy.high_depth=3"])
    report = export_bundle(tmp_path / "checkpoint.pt", tmp_path / "bundle", samples=2000)
    rounding = report["float32_rounding"]["high"]
    assert report["max_abs_diff"]["high"] <= max(1e-5, ROUNDING_MARGIN * rounding)
    high = ort.InferenceSession(str(tmp_path / "bundle" / "high.onnx"), providers=["CPUExecutionProvider"])
    state = np.random.default_rng(3).uniform(-4, 4, (50, 4)).astype(np.float32)
    (name,) = [i.name for i in high.get_inputs()]
    with torch.no_grad():
        expected = agent.policies()["high"](torch.from_numpy(state)).numpy()
    assert np.max(np.abs(high.run(None, {name: state})[0] - expected)) <= 1e-4
    assert sum(isinstance(m, torch.nn.Linear) for m in agent.high.actor.net) == 4
