"""Policy bundles on the serving side: load ``policy.yaml``, verify every model's sha256, and
run the actors with onnxruntime (one thread each, CPU).

A bundle whose files do not match their manifest is refused with :class:`BundleError`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hddpg.errors import HddpgError
from hddpg.observation import ObservationSpec
from hddpg.task import TaskSpec, Workspace

MANIFEST = "policy.yaml"
MANIFEST_VERSION = 1


class BundleError(HddpgError):
    """A bundle is missing, malformed or tampered with; the message names the file."""


def sha256_of(path: Path) -> str:
    """Hex sha256 of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass
class Bundle:
    """A verified bundle with onnxruntime sessions for its actors."""

    path: Path
    manifest: dict[str, Any]
    sessions: dict[str, Any]

    @classmethod
    def load(cls, path: str | Path) -> "Bundle":
        """Read and verify a bundle folder; raises BundleError naming what is wrong."""
        import onnxruntime as ort

        root = Path(path)
        manifest_path = root / MANIFEST
        if not manifest_path.is_file():
            raise BundleError(f"{root}: not a policy bundle (no {MANIFEST})")
        try:
            manifest = yaml.safe_load(manifest_path.read_text())
        except yaml.YAMLError as err:
            raise BundleError(f"{manifest_path}: not valid YAML ({err})") from err
        if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_VERSION:
            raise BundleError(f"{manifest_path}: expected a manifest of format {MANIFEST_VERSION}")
        models = manifest.get("models") or {}
        if "low" not in models:
            raise BundleError(f"{manifest_path}: no 'low' model listed")
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        sessions = {}
        for name, model in models.items():
            file = root / model["file"]
            if not file.is_file():
                raise BundleError(f"{file}: listed in {MANIFEST} but missing")
            digest = sha256_of(file)
            if digest != model.get("sha256"):
                raise BundleError(f"{file}: sha256 {digest[:12]}... does not match the manifest's "
                                  f"{str(model.get('sha256'))[:12]}...; refusing a tampered or stale bundle")
            sessions[name] = ort.InferenceSession(str(file), options, providers=["CPUExecutionProvider"])
        return cls(root, manifest, sessions)

    @property
    def hierarchical(self) -> bool:
        return "high" in self.sessions

    @property
    def obs_spec(self) -> ObservationSpec:
        low = self.manifest["observation"]["low"]
        return ObservationSpec(n_beams=int(low["n_beams"]), range_max=float(low["range_max"]),
                               beam_mode=str(low.get("beam_mode", "nearest")))

    @property
    def task(self) -> TaskSpec:
        a, s, t = self.manifest["action"], self.manifest["subgoal"], self.manifest["thresholds"]
        return TaskSpec(v_max=float(a["v"][1]), w_max=float(a["w"][1]), subgoal_radius=float(s["radius"]),
                        subgoal_steps=int(s["steps"]), reach_radius=float(t["reach_radius"]),
                        collision_range=float(t["collision_range"]))

    @property
    def workspace(self) -> Workspace:
        return Workspace(*self.manifest["workspace"])

    def low(self, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """(v, w) for a batch of low-level states and (sub)goals (float32 in, float32 out)."""
        return self.sessions["low"].run(None, {"state": state, "goal": goal})[0]

    def high(self, state: np.ndarray) -> np.ndarray:
        """Absolute subgoals for a batch of high-level states."""
        return self.sessions["high"].run(None, {"state": state})[0]
