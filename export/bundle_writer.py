"""Write a policy bundle from a training checkpoint, and prove it matches torch.

A bundle is a folder::

    policy.yaml    the manifest (:class:`hddpg.manifest.Manifest`): observation spec and
                   columns, action limits, subgoal radius and rule, thresholds, workspace, goal,
                   the training config, versions, and the sha256 of each model
    low.onnx       (state[B,16], goal[B,2]) -> action[B,2]      (v, w) in the policy limits
    high.onnx      state[B,4] -> subgoal[B,2]                   HDDPG only; absolute (x, y)
                   (map-aware: state[B,457], the columns of hddpg.map_view, 15 x 15 crop)
    MODEL_CARD.md  how it was trained, its figures, the command that reproduces it (optional)
    warm_start.pt  the networks with their critics and targets, for ``hddpg train --init-from``
                   (``--warm-start``; torch, never read by the server)
    SHA256SUMS     sha256 of every file above; SHA256SUMS.sig its ed25519 signature (optional)

Export runs ``onnx.checker`` on each model and compares onnxruntime with torch on at least
10 000 observations, half drawn at random over the observation ranges and half from the run's
replay buffers.
"""

from __future__ import annotations

import copy
import datetime as dt
import platform
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

import hddpg
from hddpg.errors import HddpgError
from hddpg.manifest import Manifest, ModelFile, TrainingRecord
from hddpg.observation import ObservationSpec
from hddpg.task import TaskSpec, Workspace
from policy_server import signing
from policy_server.bundle import seal, sha256_of, sign
from trainer.config_upgrade import upgrade
from trainer.evaluation.evaluate import load_agent
from trainer.run_files import BEST, WARM_START
from trainer.runtime.checkpoint import load_checkpoint, networks_only, save_atomic

OPSET = 17
SAMPLE_SCALE = 5.0
"""Inputs drawn for the ONNX-against-torch comparison lie within +-this (m) where a column is unbounded."""


TIE = 1e-5
"""Relative gap below which two proposals' values tie to float rounding (see :func:`_compare`)."""

ROUNDING_MARGIN = 4.0
"""An export may differ from torch by this many times torch's own largest float32 rounding
against the network in float64 (each of two float32 sums within it of the exact one), where that
exceeds the fixed tolerance: wide layers fed inputs far from the run's make both round by 1e-5
and more, while a wrong export differs by orders of magnitude more."""


class ExportError(HddpgError):
    """The export failed a check; the message says which model and why."""


def _export(model: torch.nn.Module, inputs: tuple[torch.Tensor, ...], names: list[str], output: str,
            path: Path) -> None:
    model.eval()
    torch.onnx.export(model, inputs, str(path), input_names=names, output_names=[output],
                      dynamic_axes={n: {0: "batch"} for n in [*names, output]}, opset_version=OPSET,
                      dynamo=False)


def _low_inputs(n: int, rng: np.random.Generator, spec: ObservationSpec, task: TaskSpec,
                buffer: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``n`` low-level inputs: half drawn uniformly within each column's bounds (unbounded ones
    within the workspace's scale, +-5 m), half stored states of the run."""
    low, high = spec.low_bounds(task.v_max, task.w_max)
    half = n // 2
    state = rng.uniform(np.maximum(low, -SAMPLE_SCALE), np.minimum(high, SAMPLE_SCALE), (half, spec.low_dim))
    goal = rng.uniform(-SAMPLE_SCALE, SAMPLE_SCALE, (half, 2))
    stored = len(buffer["obs"])
    idx = rng.integers(0, stored, n - half) if stored else rng.integers(0, half, n - half)
    run_state = buffer["obs"][idx] if stored else state[idx]
    run_goal = buffer["goal"][idx] if stored else goal[idx]
    return (np.concatenate([state, run_state]).astype(np.float32),
            np.concatenate([goal, run_goal]).astype(np.float32))


def _high_inputs(n: int, rng: np.random.Generator, buffer: dict[str, np.ndarray]) -> np.ndarray:
    """``n`` high-level inputs as wide as the run's stored states: half drawn uniformly within
    +-5, half stored states."""
    half = n // 2
    state = rng.uniform(-SAMPLE_SCALE, SAMPLE_SCALE, (half, buffer["state"].shape[1]))
    stored = len(buffer["state"])
    idx = rng.integers(0, stored, n - half) if stored else rng.integers(0, half, n - half)
    return np.concatenate([state, buffer["state"][idx] if stored else state[idx]]).astype(np.float32)


def _compare(path: Path, model: torch.nn.Module, feeds: dict[str, np.ndarray]) -> tuple[float, float]:
    """The largest difference between the ONNX model's and torch's outputs over ``feeds``, and
    the largest float32 rounding of torch's own against the same network in float64.

    Two float32 implementations of one network sum in different orders; how far apart that puts
    them grows with the magnitudes inside the network, so an export is judged against torch's own
    rounding as well as against a fixed tolerance (:func:`export_bundle`). A policy that chooses
    between proposals (D4PG's, :class:`trainer.algos.d4pg.ChosenAction`) may choose the other one where
    their values tie to float rounding (within ``TIE`` of their size); there either proposal is
    the policy's action, and the nearer one is compared.
    """
    import onnxruntime as ort

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    (onnx_out,) = session.run(None, feeds)
    inputs = [torch.from_numpy(v) for v in feeds.values()]
    with torch.no_grad():
        ours = model(*inputs).numpy()
        diff = np.abs(onnx_out - ours).max(-1)
        exact = copy.deepcopy(model).double()(*(v.double() for v in inputs)).numpy()
        rounding = np.abs(ours - exact).max(-1)
        if hasattr(model, "proposals"):
            actions, values = (t.numpy() for t in model.proposals(*inputs))
            tie = np.abs(values[0] - values[1]) <= TIE * np.maximum(1.0, np.abs(values).max(0))
            nearer = np.abs(onnx_out[None] - actions).max(-1).min(0)
            diff = np.where(tie, nearer, diff)
            rounding = np.where(tie, 0.0, rounding)
    return float(diff.max()), float(rounding.max())


def write_bundle(checkpoint: Path, out: Path, *, card: str | None = None, sign_key: Path | None = None,
                 force: bool = False, **export: Any) -> dict[str, Any]:
    """Export ``checkpoint`` (see :func:`export_bundle` for ``export``), write the model card
    when ``card`` is given, seal, sign with ``sign_key``, all in a staging folder beside ``out``
    that then takes its place. An existing, non-empty ``out`` is only replaced with ``force``."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not force:
        raise ExportError(f"{out}: already exists; pass --force to replace it")
    if sign_key is not None:
        signing.load_private_key(sign_key)  # a bad key fails before the export, not after
    staging = out.with_name(f".{out.name}.partial")
    shutil.rmtree(staging, ignore_errors=True)
    try:
        report = export_bundle(checkpoint, staging, **export)
        if card is not None:
            report["model_card"] = str(out / model_card(staging, card, shown=out).name)
        seal(staging)
        if sign_key is not None:
            report["signed_by"] = sign(staging, sign_key)["key"]
        _replace_folder(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    report["bundle"] = str(out)
    return report


def _replace_folder(new: Path, dest: Path) -> None:
    """Put folder ``new`` at ``dest`` by renames (the old ``dest`` is removed last)."""
    old = dest.with_name(f".{dest.name}.old")
    shutil.rmtree(old, ignore_errors=True)
    if dest.exists():
        dest.rename(old)
    new.rename(dest)
    shutil.rmtree(old, ignore_errors=True)


def export_bundle(checkpoint: Path, out: Path, *, samples: int = 10_000, seed: int = 0,
                  tolerance: float = 1e-5, metrics: dict[str, Any] | None = None,
                  warm_start: bool = False) -> dict[str, Any]:
    """Write the bundle of ``checkpoint`` into ``out``; returns the export report. With
    ``warm_start`` the bundle also carries its networks for ``hddpg train --init-from``."""
    import onnx
    import onnxruntime

    state = load_checkpoint(checkpoint)
    agent, cfg = load_agent(checkpoint, 1)
    if cfg.obs.map_view and cfg.run.algo != "hddpg":
        raise ExportError(f"{checkpoint}: a flat {cfg.run.algo} agent that reads the map (obs.map_view) has no "
                          "bundle: the policy server builds the map-aware state for a hierarchical bundle's high "
                          "level only; evaluate the checkpoint with hddpg evaluate --checkpoint")
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    policies = agent.policies()
    low_buffer = state["agent"].get("low_buffer") or state["agent"]["buffer"]
    low_state, low_goal = _low_inputs(samples, rng, cfg.obs.spec(), cfg.task_spec(), low_buffer["data"])
    exports = {"low": ("action", {"state": low_state, "goal": low_goal})}
    if "high" in policies:
        exports["high"] = ("subgoal", {"state": _high_inputs(samples, rng, state["agent"]["high_buffer"]["data"])})
    models: dict[str, ModelFile] = {}
    diffs: dict[str, float] = {}
    roundings: dict[str, float] = {}
    for name, (output, feeds) in exports.items():
        path = out / f"{name}.onnx"
        _export(policies[name], tuple(torch.from_numpy(v[:1]) for v in feeds.values()), list(feeds), output, path)
        diffs[name], roundings[name] = _compare(path, policies[name], feeds)
        onnx.checker.check_model(onnx.load(str(path)), full_check=True)
        allowed = max(tolerance, ROUNDING_MARGIN * roundings[name])
        if diffs[name] > allowed:
            raise ExportError(f"{name}.onnx differs from torch by {diffs[name]:.2e} > {allowed:.1e} (the larger of "
                              f"{tolerance:.0e} and {ROUNDING_MARGIN:g} times torch's own float32 rounding, "
                              f"{roundings[name]:.1e})")
        models[name] = ModelFile(file=path.name, inputs={k: [None, v.shape[1]] for k, v in feeds.items()},
                                 outputs={output: [None, 2]}, sha256=sha256_of(path))
    manifest = Manifest(
        kind="hierarchical" if "high" in models else "flat", algo=cfg.run.algo,
        created=dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"), models=models,
        observation=cfg.obs.spec(), task=cfg.task_spec(), workspace=Workspace(*state["workspace"]),
        goal=tuple(state["goal"]), maze=state.get("maze"),
        training=_training_record(checkpoint, state["progress"], state["config"]), metrics=metrics or {},
        map_view=getattr(agent, "map_spec", None),
        versions={"hddpg": hddpg.__version__, "torch": str(torch.__version__), "onnx": onnx.__version__,
                  "onnxruntime": onnxruntime.__version__, "opset": OPSET, "python": platform.python_version()})
    manifest.write(out)
    if warm_start:
        save_atomic(networks_only(state, agent.NETWORKS), out / WARM_START)
    return {"bundle": str(out), "kind": manifest.kind, "samples": samples, "warm_start": warm_start,
            "max_abs_diff": diffs, "float32_rounding": roundings, "models": {k: m.sha256 for k, m in models.items()}}


def _training_record(checkpoint: Path, progress: dict[str, Any], raw_cfg: dict[str, Any]) -> TrainingRecord:
    """What the manifest says about the run: size, training-time SR and AS, wall time, config."""
    episodes = max(progress["episodes"], 1)
    return TrainingRecord(checkpoint=str(checkpoint), episodes=progress["episodes"], steps=progress["steps"],
                          train_sr=round(progress["successes"] / episodes, 4),
                          average_score=round(progress["score_sum"] / episodes, 2),
                          wall_s=round(progress["wall"], 1), config=raw_cfg)


def model_card(bundle: Path, command: str = "", shown: Path | None = None) -> Path:
    """Write ``MODEL_CARD.md`` beside a bundle's manifest: how it was trained, its figures,
    the command that reproduces it; ``shown`` is the bundle's path as the card names it."""
    shown = shown or bundle
    m = Manifest.read(bundle)
    metrics, t = m.metrics, m.training
    cfg = t.config
    lines = [f"# {shown.name}", "",
             f"{m.algo.upper()} policy for maze `{m.maze}`, goal {list(m.goal)}, exported {m.created}.", "",
             "## Training", "",
             f"- scenario {cfg['run']['scenario']}, {t.episodes} episodes, {t.steps} steps, seed {cfg['run']['seed']}",
             f"- with exploration noise: train_sr {t.train_sr}, AS {t.average_score}, {t.wall_s} s of wall time",
             f"- checkpoint `{t.checkpoint}`: " + (
                 "the best of the run's periodic deterministic evaluations (`best.json`, `evaluations.jsonl` "
                 "beside it)" if Path(t.checkpoint).name == BEST else "the run's last"),
             "- config: the `training.config` section of `policy.yaml`"]
    aw = upgrade(cfg).get("anywhere", {})
    if aw.get("enabled"):
        lines.insert(-1, "- episodes from random free cells to " + (
            "the scenario's target (a reverse curriculum, `anywhere.to_target`)" if aw.get("to_target")
            else "random free cells (`anywhere.enabled`)") + (
            f", first at most {aw['max_cells']} cell moves apart, growing"
            if aw.get("grow") else ""))
    if command:
        lines += ["", "Reproduce:", "", "```sh", command, "```"]
    lines += ["", "## Evaluation", ""]
    if "eval_sr" in metrics:
        where = (f"{metrics['pairs']} random start/goal pairs" if "pairs" in metrics
                 else f"{metrics.get('episodes')} deterministic episodes of scenario {metrics.get('scenario')} "
                      f"(start jittered by 0.1 m, yaw in [-pi/4, pi/4], seed {metrics.get('seed')})")
        how = (", this bundle served by `hddpg serve` against `hddpg sim`, each its own process" if "bundle" in metrics
               else f", on checkpoint `{metrics['checkpoint']}`" if "checkpoint" in metrics else "")
        lines += [f"- eval_sr {metrics['eval_sr']} over {where}{how}",
                  f"- AS {round(metrics['as'], 2) if 'as' in metrics else 'n/a'}, mean episode length "
                  f"{metrics.get('mean_episode_length')}, collisions {metrics.get('collisions')}, "
                  f"time-outs {metrics.get('timeouts')}"]
    else:
        lines.append("- not evaluated")
    lines += ["", "## Files", ""] + [f"- `{v.file}` sha256 `{v.sha256}`" for v in m.models.values()]
    lines += ["", "Serve it: `hddpg serve --bundle " + str(shown) + f" --goal {m.goal[0]},{m.goal[1]}`", ""]
    out = bundle / "MODEL_CARD.md"
    out.write_text("\n".join(lines))
    return out
