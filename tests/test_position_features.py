"""``hierarchy.position_features``: the high networks' Fourier features of their coordinates, in
training, in the checkpoint and in the exported ONNX models."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from hddpg.config import load, to_dict
from trainer.algos.agent import make_agent
from trainer.runtime.checkpoint import save_atomic
from trainer.config import TrainConfig, config_file
from trainer.learning.networks import HighActor, HighCritic, PositionFeatures
from trainer.learning.noise import perturbable
from trainer.training.runner import Progress

WS = [-5.0, 5.0, -4.0, 6.0]


def test_no_frequencies_is_the_raw_input():
    features = PositionFeatures(4, WS, 0)
    x = torch.randn(7, 4)
    assert features.out_dim == 4 and torch.equal(features(x), x)
    assert HighActor(4, 1.0, WS).net[0].in_features == 4  # the paper's network, unchanged


def test_each_coordinate_is_scaled_then_seen_through_sines_and_cosines():
    features = PositionFeatures(6, WS, 3)
    assert features.out_dim == 6 * 7
    corner = torch.tensor([[5.0, 6.0, -5.0, -4.0, 0.0, 1.0]])  # x then y: the workspace's corners, its centre
    out = features(corner)[0]
    assert torch.allclose(out[:6], torch.tensor([1.0, 1.0, -1.0, -1.0, 0.0, 0.0]))
    sines, cosines = out[6:24].view(6, 3), out[24:].view(6, 3)
    k = torch.arange(1, 4, dtype=torch.float32)
    assert torch.allclose(sines[0], torch.sin(math.pi * k), atol=1e-6)
    assert torch.allclose(cosines[2], torch.cos(-math.pi * k), atol=1e-6)
    assert torch.allclose(cosines[4], torch.ones(3))
    # the highest frequency repeats every span / frequencies metres: 10 / 3 in x
    a, b = torch.tensor([[1.0, 0.0] * 3]), torch.tensor([[1.0 + 10 / 3, 0.0] * 3])
    assert torch.allclose(features(a)[0, 6:].view(2, 6, 3)[:, 0, 2], features(b)[0, 6:].view(2, 6, 3)[:, 0, 2],
                          atol=1e-5)


def test_the_features_carry_no_parameters_to_perturb_or_save():
    actor = HighActor(4, 1.0, WS, position_features=8)
    critic = HighCritic(4, workspace=WS, position_features=8)
    assert actor.net[0].in_features == 4 * 17 and critic.net[0].in_features == 6 * 17
    assert not [n for n in actor.state_dict() if n.startswith("features")]
    assert all(not n.startswith("features") for n, _ in actor.named_parameters())
    assert sum(p.numel() for p in perturbable(actor)) == sum(p.numel() for p in actor.parameters())


def test_the_option_reaches_the_agent_and_the_exported_high_model(tmp_path: Path):
    import onnxruntime as ort

    from export.bundle_writer import export_bundle
    from export.torch_from_onnx import actors_from_bundle

    torch.set_num_threads(1)
    torch.manual_seed(1)
    cfg = load(TrainConfig, [config_file("hddpg", 2)], ["hierarchy.position_features=8",
                                                         "hierarchy.subgoal_frame=goal"])
    agent = make_agent(cfg, 1, 0, WS)
    high = agent.policies()["high"]
    assert high.features.frequencies == 8 and agent.high.critic.features.frequencies == 8
    with torch.no_grad():
        for p in high.parameters():
            p.copy_(torch.randn_like(p) * 0.3)
    save_atomic({"agent": agent.state_dict(), "progress": Progress().__dict__, "config": to_dict(cfg),
                 "workspace": WS, "goal": [-2.5, 4.5], "maze": "paper"}, tmp_path / "checkpoint.pt")
    report = export_bundle(tmp_path / "checkpoint.pt", tmp_path / "bundle", samples=2000)
    assert report["max_abs_diff"]["high"] <= 1e-5

    states = np.random.default_rng(3).uniform(-5, 5, (200, 4)).astype(np.float32)
    session = ort.InferenceSession(str(tmp_path / "bundle" / "high.onnx"), providers=["CPUExecutionProvider"])
    onnx_subgoals = session.run(None, {"state": states})[0]
    with torch.no_grad():
        torch_subgoals = high(torch.from_numpy(states)).numpy()
        rebuilt = actors_from_bundle(tmp_path / "bundle")["high"](torch.from_numpy(states)).numpy()
    assert np.abs(onnx_subgoals - torch_subgoals).max() < 1e-5
    assert np.abs(rebuilt - torch_subgoals).max() < 1e-5


def test_a_negative_frequency_count_is_refused():
    with pytest.raises(Exception, match="position_features"):
        load(TrainConfig, [config_file("hddpg", 2)], ["hierarchy.position_features=-1"])


def test_the_value_fit_bench_compares_both_inputs_on_every_target():
    import json
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "hddpg", "bench", "value-fit", "--frequencies", "4", "--steps", "30",
                        "--starts", "2", "--json"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    result = json.loads(r.stdout.splitlines()[-1])
    assert set(result["fits"]) == {"S1", "S2", "S3", "pairs"}
    for name, row in result["fits"].items():
        assert {"raw", "fourier", "mae_ratio_raw_over_fourier"} <= set(row) and row["exact_routed"] == 1.0
        assert row["raw"]["mae_m"] > 0 and row["fourier"]["p95_m"] >= row["fourier"]["mae_m"]
        assert "pairs_routed" in row["fourier"] if name == "pairs" else isinstance(row["raw"]["from_start"], bool)
