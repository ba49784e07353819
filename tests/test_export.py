"""Export: ONNX bundles from a real (short) training run, checked against torch."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("train") / "run"
    r = subprocess.run([sys.executable, "-m", "hddpg", "train", "--episodes", "2", "--max-steps", "60",
                        "--set", "learn.batch_size=32", "--set", "hierarchy.subgoal_frame=goal",
                        "--out", str(out), "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return out / "trial_0" / "checkpoint.pt"


@pytest.fixture(scope="module")
def bundle(checkpoint: Path, tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("bundle") / "b"
    r = subprocess.run([sys.executable, "-m", "hddpg", "export", "--checkpoint", str(checkpoint), "--out",
                        str(out), "--card", "hddpg train --episodes 2", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return out, json.loads(r.stdout)


def test_onnx_matches_torch_on_10000_observations(bundle):
    _, report = bundle
    assert report["samples"] == 10_000 and report["kind"] == "hierarchical"
    assert set(report["max_abs_diff"]) == {"low", "high"}
    from export.bundle_writer import ROUNDING_MARGIN

    rounding = report["float32_rounding"]      # torch's own against float64, on this CPU
    assert all(d <= max(1e-5, ROUNDING_MARGIN * rounding[m]) for m, d in report["max_abs_diff"].items())


def test_models_pass_the_checker_and_take_any_batch(bundle):
    import onnx
    import onnxruntime as ort

    path, _ = bundle
    for name, inputs in (("low", {"state": (16,), "goal": (2,)}), ("high", {"state": (4,)})):
        onnx.checker.check_model(onnx.load(str(path / f"{name}.onnx")), full_check=True)
        session = ort.InferenceSession(str(path / f"{name}.onnx"), providers=["CPUExecutionProvider"])
        for batch in (1, 7, 300):
            feeds = {k: np.random.rand(batch, *shape).astype(np.float32) for k, shape in inputs.items()}
            assert session.run(None, feeds)[0].shape == (batch, 2)


def test_manifest_describes_the_policy(bundle):
    from policy_server.bundle import sha256_of

    path, report = bundle
    m = yaml.safe_load((path / "policy.yaml").read_text())
    assert m["format"] == 1 and m["algo"] == "hddpg"
    assert m["observation"]["low"]["n_beams"] == 10 and m["observation"]["low"]["range_max"] == 3.5
    assert m["action"] == {"v": [0.0, 0.22], "w": [-1.0, 1.0]}
    assert m["subgoal"]["radius"] == 1.0 and m["subgoal"]["steps"] == 100
    assert m["thresholds"] == {"reach_radius": 0.2, "collision_range": 0.13}
    assert m["workspace"] == [-4.7, 4.7, -4.7, 4.7] and m["goal"] == [-2.5, 2.5]
    assert m["training"]["config"]["hierarchy"]["subgoal_frame"] == "goal"
    assert m["training"]["episodes"] == 2 and 0.0 <= m["training"]["train_sr"] <= 1.0
    assert isinstance(m["training"]["as"], float) and m["training"]["wall_s"] > 0
    for key in ("torch", "onnx", "onnxruntime", "opset"):
        assert key in m["versions"]
    for name, model in m["models"].items():
        assert model["sha256"] == sha256_of(path / model["file"]) == report["models"][name]
    card = (path / "MODEL_CARD.md").read_text()
    assert "hddpg train --episodes 2" in card and m["models"]["low"]["sha256"] in card


def test_torch_actors_rebuilt_from_onnx_weights_agree(bundle):
    import torch

    from export.torch_from_onnx import actors_from_bundle
    from policy_server.bundle import Bundle

    path, _ = bundle
    actors, b = actors_from_bundle(path), Bundle.load(path)
    s, g = np.random.rand(50, 16).astype(np.float32), np.random.rand(50, 2).astype(np.float32)
    with torch.no_grad():
        assert np.abs(actors["low"](torch.from_numpy(s), torch.from_numpy(g)).numpy() - b.low(s, g)).max() < 1e-5
        h = (np.random.rand(50, 4).astype(np.float32) - 0.5) * 8
        assert np.abs(actors["high"](torch.from_numpy(h)).numpy() - b.high(h)).max() < 1e-5


def test_a_missing_checkpoint_is_named(tmp_path: Path):
    r = subprocess.run([sys.executable, "-m", "hddpg", "export", "--checkpoint", str(tmp_path / "none.pt"),
                        "--out", str(tmp_path / "b")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "none.pt: no such checkpoint" in r.stderr


def _export_with(monkeypatch, checkpoint: Path, out: Path, change) -> dict:
    """Export ``checkpoint`` in-process, with ``change`` applied to each model just before it is
    written to ONNX (torch keeps the unchanged one)."""
    import copy

    from export import bundle_writer

    written = bundle_writer._export

    def export_changed(model, inputs, names, output, path):
        changed = copy.deepcopy(model)
        change(changed)
        written(changed, inputs, names, output, path)

    monkeypatch.setattr(bundle_writer, "_export", export_changed)
    return bundle_writer.export_bundle(checkpoint, out)


def test_an_onnx_model_that_differs_from_torch_is_refused(checkpoint, tmp_path, monkeypatch):
    import torch

    from export.bundle_writer import ExportError

    def nudge(model):                       # a bias off by 1e-3: a wrong export, not rounding
        with torch.no_grad():
            [p for n, p in model.named_parameters() if n.endswith("bias")][-1].add_(1e-3)

    with pytest.raises(ExportError, match=r"low.onnx differs from torch by .* times torch's own float32"):
        _export_with(monkeypatch, checkpoint, tmp_path / "b", nudge)


def test_rounding_beyond_the_fixed_tolerance_is_judged_against_torchs_own(tmp_path):
    """Wide layers with large activations round by more than 1e-5 in any float32 implementation
    (a trained S2 low actor: 5.6e-5 from torch, where torch is 3.1e-5 from float64); the export is
    held to a few times torch's own rounding there, not refused."""
    import torch

    from export.bundle_writer import ROUNDING_MARGIN, _compare, _export

    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(16, 250), torch.nn.ReLU(), torch.nn.Linear(250, 250),
                              torch.nn.ReLU(), torch.nn.Linear(250, 2))
    feeds = {"state": np.random.default_rng(0).uniform(-1000, 1000, (2000, 16)).astype(np.float32)}
    _export(net, (torch.from_numpy(feeds["state"][:1]),), ["state"], "action", tmp_path / "net.onnx")
    diff, rounding = _compare(tmp_path / "net.onnx", net, feeds)
    assert diff > 1e-5                                   # the fixed tolerance alone would refuse it
    assert diff <= ROUNDING_MARGIN * rounding            # within torch's own rounding


def test_a_warm_start_bundle_starts_a_fine_tuning_run_and_a_plain_one_is_refused(checkpoint, bundle, tmp_path):
    import torch

    from hddpg.config import load
    from trainer.algos.agent import make_agent
    from trainer.run_files import WARM_START
    from trainer.runtime.checkpoint import CheckpointError, load_checkpoint
    from trainer.training.warm_start import warm_start
    from trainer.config import TrainConfig, config_file
    from policy_server.bundle import Bundle

    out = tmp_path / "warm"
    r = subprocess.run([sys.executable, "-m", "hddpg", "export", "--checkpoint", str(checkpoint), "--out", str(out),
                        "--warm-start", "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["warm_start"] and (out / WARM_START).is_file()
    Bundle.load(out)                                       # sealed with it, and still served as it is
    saved = load_checkpoint(out / WARM_START)
    assert set(saved["agent"]) == {"low", "high"}          # networks only: no buffers, noise or counters ...
    assert set(saved["agent"]["high"]) == {"actor", "critic", "actor_target", "critic_target"}   # ... nor optimisers
    cfg = load(TrainConfig, [config_file("hddpg", 1)], ["hierarchy.subgoal_frame=goal"])
    agent = make_agent(cfg, 1, 3, [-4.7, 4.7, -4.7, 4.7])
    warm_start(agent, out)
    for name in ("low", "high"):
        for key in ("actor", "critic"):
            for mine, theirs in zip(getattr(agent, name).state_dict()[key].values(),
                                    load_checkpoint(checkpoint)["agent"][name][key].values()):
                assert torch.equal(mine, theirs)
    with pytest.raises(CheckpointError, match=f"without {WARM_START}.*--warm-start"):
        warm_start(agent, bundle[0])
    run = subprocess.run([sys.executable, "-m", "hddpg", "train", "--episodes", "1", "--max-steps", "20",
                          "--set", "learn.batch_size=16", "--set", "hierarchy.subgoal_frame=goal",
                          "--init-from", str(out), "--map", "random:5:hall", "--print-config"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    printed = yaml.safe_load(run.stdout)
    assert printed["run"]["init_from"] == str(out) and printed["bridge"]["world"] == "random:5:hall"
