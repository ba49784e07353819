"""The manifest of a policy bundle, ``policy.yaml``, as one typed record: the exporter
(:mod:`export.bundle_writer`) writes it, the policy server (:mod:`policy_server.bundle`) reads
and checks it, so both sides agree on every field.

Format 1 holds: ``kind`` (flat or hierarchical), ``algo``, ``created``, ``models`` (file, input
and output shapes, sha256 of each ONNX model), ``observation`` (the :class:`ObservationSpec` and
the columns of both levels' states; a map-aware high level's ``observation.high.map_view``, the
crop's size, resolution and scales of :class:`hddpg.map_view.MapViewSpec`), ``action``, ``subgoal`` and ``thresholds`` (the
:class:`TaskSpec` the server acts under), ``workspace``, ``goal``, ``maze``, ``training`` (the
run and its config), ``metrics`` and ``versions``. Manifests written before a field existed
still load: an absent field takes its default, and ``observation.low.fov_deg: [min, max]``
reads as ``fov_min_deg`` and ``fov_max_deg``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from hddpg.errors import HddpgError
from hddpg.map_view import MapViewSpec
from hddpg.observation import HIGH_COLUMNS, HIGH_DIM, ObservationSpec
from hddpg.task import TaskSpec, Workspace

MANIFEST = "policy.yaml"
FORMAT = 1
KINDS = ("flat", "hierarchical")
SUBGOAL_RULE = "a new subgoal when the current one is reached or after `steps` low-level steps"


class ManifestError(HddpgError):
    """A manifest that is not YAML or lacks what a bundle needs; the message names the field."""


def _field(data: Any, path: str, kind: type = float) -> Any:
    """The value at a dotted ``path`` of ``data`` as ``kind`` (a dict, list or str must already be one)."""
    value = data
    for key in path.split("."):
        if not isinstance(value, dict) or key not in value:
            raise ManifestError(f"no '{path}'")
        value = value[key]
    if kind in (dict, list, str):
        if not isinstance(value, kind):
            raise ManifestError(f"'{path}': expected {kind.__name__}, got {value!r}")
        return value
    try:
        return kind(value)
    except (TypeError, ValueError):
        raise ManifestError(f"'{path}': expected {kind.__name__}, got {value!r}") from None


def _floats(data: Any, path: str, n: int) -> tuple[float, ...]:
    """The list at ``path`` as ``n`` floats."""
    values = _field(data, path, list)
    try:
        floats = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        floats = ()
    if len(floats) != n:
        raise ManifestError(f"'{path}': expected {n} numbers, got {values!r}")
    return floats


@dataclass(frozen=True)
class ModelFile:
    """One ONNX model of a bundle; a shape's ``None`` is the batch axis."""

    file: str
    inputs: dict[str, list[int | None]]
    outputs: dict[str, list[int | None]]
    sha256: str

    @classmethod
    def from_dict(cls, data: Any, name: str) -> ModelFile:
        """The ``models.<name>`` entry of a manifest's plain values ``data``."""
        at = f"models.{name}"
        file = _field(data, f"{at}.file", str)
        if file in ("", ".", "..") or Path(file).name != file:
            raise ManifestError(f"'{at}.file': expected the name of a file inside the bundle, got {file!r}")
        return cls(file=file, inputs=_field(data, f"{at}.inputs", dict),
                   outputs=_field(data, f"{at}.outputs", dict), sha256=_field(data, f"{at}.sha256", str))

    def widths(self, side: str) -> dict[str, Any]:
        """Name -> last axis of each of the model's ``inputs`` or ``outputs`` (``side``)."""
        return {key: shape[-1] if isinstance(shape, list) and shape else shape
                for key, shape in getattr(self, side).items()}


@dataclass(frozen=True)
class TrainingRecord:
    """The run a bundle was exported from."""

    checkpoint: str
    episodes: int
    steps: int
    train_sr: float
    """Success rate of the training episodes (with exploration noise)."""
    average_score: float
    """AS of the training episodes (``as`` in the YAML)."""
    wall_s: float
    config: dict[str, Any]
    """The run's training config as plain values (:class:`trainer.config.TrainConfig`)."""

    def to_dict(self) -> dict[str, Any]:
        return {"checkpoint": self.checkpoint, "episodes": self.episodes, "steps": self.steps,
                "train_sr": self.train_sr, "as": self.average_score, "wall_s": self.wall_s, "config": self.config}

    @classmethod
    def from_dict(cls, data: Any) -> TrainingRecord:
        """The ``training`` section of a manifest's plain values ``data``."""
        return cls(checkpoint=_field(data, "training.checkpoint", str),
                   episodes=_field(data, "training.episodes", int), steps=_field(data, "training.steps", int),
                   train_sr=_field(data, "training.train_sr"), average_score=_field(data, "training.as"),
                   wall_s=_field(data, "training.wall_s"), config=_field(data, "training.config", dict))


def _observation_block(spec: ObservationSpec, view: MapViewSpec | None) -> dict[str, Any]:
    high: dict[str, Any] = {"layout": list(HIGH_COLUMNS if view is None else view.columns)}
    if view is not None:
        high["map_view"] = view.to_dict()
    return {"low": {"layout": list(spec.low_columns), **spec.as_dict()}, "high": high}


def _map_view(data: Any) -> MapViewSpec | None:
    """The map-aware high state ``observation.high.map_view`` describes (None: the paper's four
    columns), its layout checked against the builder's."""
    high = data["observation"].get("high") or {}
    view = None
    if "map_view" in high:
        values = _field(data, "observation.high.map_view", dict)
        try:
            view = MapViewSpec(**values)
        except (TypeError, ValueError) as err:
            raise ManifestError(f"'observation.high.map_view': {err}") from None
    _check_layout(high.get("layout"), HIGH_COLUMNS if view is None else view.columns, "observation.high.layout")
    return view


def _observation(data: Any) -> ObservationSpec:
    low = _field(data, "observation.low", dict)
    for key in ("n_beams", "range_max"):  # the rest may be absent and take their defaults
        _field(data, f"observation.low.{key}")
    values = {key: low[key] for key in ObservationSpec().as_dict() if key in low}
    if "fov_deg" in low:
        values["fov_min_deg"], values["fov_max_deg"] = _floats(data, "observation.low.fov_deg", 2)
    try:
        spec = ObservationSpec(**values)
    except (TypeError, ValueError) as err:
        raise ManifestError(f"'observation.low': {err}") from None
    _check_layout(low.get("layout"), spec.low_columns, "observation.low.layout")
    return spec


OLD_COLUMN_NAMES = {"heading_to_subgoal": "subgoal_heading", "distance_to_subgoal": "subgoal_distance"}
"""Column names of manifests written before the layout's names were the observation's own."""


def _check_layout(layout: Any, columns: tuple[str, ...], path: str) -> None:
    """A manifest's column layout, if it lists one, is the observation builder's (older names and
    the old ``beams / range_max`` rows accepted); else the policy was trained on other inputs."""
    if layout is None:
        return
    if not isinstance(layout, list) or len(layout) != len(columns):
        shown = list(columns) if len(columns) <= 32 else f"{list(columns[:8])} ... ({len(columns)} in all)"
        raise ManifestError(f"'{path}': expected the {len(columns)} columns {shown}, got "
                            f"{layout!r:.300}")
    for k, (name, want) in enumerate(zip(layout, columns)):
        name = OLD_COLUMN_NAMES.get(name, name)
        if name != want and not (name == "beams / range_max" and want.startswith("beam_")):
            raise ManifestError(f"'{path}': column {k} is {name!r}, but this version builds {want!r} there")


def _check_model_layout(name: str, model: ModelFile, inputs: dict[str, int], output: int) -> None:
    """``models.<name>`` lists the inputs the server feeds (``inputs``: name -> columns) and one
    output ``output`` columns wide."""
    at = f"models.{name}"
    if sorted(model.inputs) != sorted(inputs):
        raise ManifestError(f"'{at}.inputs': expected {sorted(inputs)}, got {sorted(model.inputs)}")
    if len(model.outputs) != 1:
        raise ManifestError(f"'{at}.outputs': expected one output, got {sorted(model.outputs)}")
    (out,) = model.outputs
    have = model.widths("inputs") | model.widths("outputs")
    for key, width in (inputs | {out: output}).items():
        if have[key] != width:
            side, verb = ("inputs", "takes") if key in inputs else ("outputs", "gives")
            raise ManifestError(f"'{at}.{side}.{key}': {have[key]} wide, but the server's {name} model "
                                f"{verb} {width} columns there")


def _task_block(task: TaskSpec) -> dict[str, Any]:
    return {"action": {"v": [0.0, task.v_max], "w": [-task.w_max, task.w_max]},
            "subgoal": {"radius": task.subgoal_radius, "steps": task.subgoal_steps, "rule": SUBGOAL_RULE},
            "thresholds": {"reach_radius": task.reach_radius, "collision_range": task.collision_range}}


def _task(data: Any) -> TaskSpec:
    return TaskSpec(v_max=_floats(data, "action.v", 2)[1], w_max=_floats(data, "action.w", 2)[1],
                    subgoal_radius=_field(data, "subgoal.radius"), subgoal_steps=_field(data, "subgoal.steps", int),
                    reach_radius=_field(data, "thresholds.reach_radius"),
                    collision_range=_field(data, "thresholds.collision_range"))


@dataclass(frozen=True)
class Manifest:
    """What a bundle says about its policy. ``task`` carries the limits and thresholds the
    manifest records (action limits, subgoal radius and steps, reach and collision range); its
    reward constants are not part of a bundle."""

    kind: str
    algo: str
    created: str
    models: dict[str, ModelFile]
    observation: ObservationSpec
    task: TaskSpec
    workspace: Workspace
    goal: tuple[float, float]
    training: TrainingRecord
    maze: str | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, Any] = field(default_factory=dict)
    map_view: MapViewSpec | None = None
    """The map-aware high state's crop and scales (None: the paper's (x, y, goal x, goal y))."""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ManifestError(f"'kind': expected one of {KINDS}, got {self.kind!r}")
        if "low" not in self.models:
            raise ManifestError("no 'low' model listed")
        if set(self.models) - {"low", "high"}:
            raise ManifestError(f"'models': expected low (and high), got {sorted(self.models)}")
        if ("high" in self.models) != (self.kind == "hierarchical"):
            raise ManifestError(f"a {self.kind} policy with the models {sorted(self.models)}")
        width = self.models["low"].widths("inputs").get("state")
        if width != self.observation.low_dim:
            raise ManifestError(f"'models.low.inputs.state': {width} columns, but the observation has "
                                f"{self.observation.low_dim} ({self.observation.n_beams} beams)")
        for name, model in self.models.items():
            _check_model_layout(name, model, *self.layout(name))

    def layout(self, name: str) -> tuple[dict[str, int], int]:
        """The inputs the server feeds model ``name`` (name -> columns) and the width of its one
        output: the low model takes the state and the (sub)goal and gives (v, w), the high one
        takes its state and gives an (x, y) subgoal."""
        if name == "low":
            return {"state": self.observation.low_dim, "goal": 2}, 2
        return {"state": HIGH_DIM if self.map_view is None else self.map_view.dim}, 2

    @property
    def hierarchical(self) -> bool:
        """True for HDDPG's two models, False for a flat policy."""
        return self.kind == "hierarchical"

    def to_dict(self) -> dict[str, Any]:
        """The manifest as the plain values ``policy.yaml`` holds."""
        return {"format": FORMAT, "kind": self.kind, "algo": self.algo, "created": self.created,
                "models": {name: asdict(m) for name, m in self.models.items()},
                "observation": _observation_block(self.observation, self.map_view), **_task_block(self.task),
                "workspace": self.workspace.as_list(), "goal": list(self.goal), "maze": self.maze,
                "training": self.training.to_dict(), "metrics": self.metrics, "versions": self.versions}

    @classmethod
    def from_dict(cls, data: Any) -> Manifest:
        """Read the plain values of a ``policy.yaml``; raises ManifestError naming the field."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ManifestError(f"expected a manifest of format {FORMAT}")
        return cls(kind=_field(data, "kind", str), algo=_field(data, "algo", str),
                   created=_field(data, "created", str),
                   models={name: ModelFile.from_dict(data, name) for name in _field(data, "models", dict)},
                   observation=_observation(data), task=_task(data),
                   workspace=Workspace(*_floats(data, "workspace", 4)), goal=_floats(data, "goal", 2),
                   training=TrainingRecord.from_dict(data), maze=data.get("maze"),
                   metrics=data.get("metrics") or {}, versions=data.get("versions") or {},
                   map_view=_map_view(data))

    def write(self, folder: Path) -> Path:
        """Write ``folder/policy.yaml``."""
        path = folder / MANIFEST
        path.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))
        return path

    @classmethod
    def read(cls, folder: Path) -> Manifest:
        """Read ``folder/policy.yaml``; raises ManifestError naming the file and the field."""
        path = folder / MANIFEST
        try:
            return cls.from_dict(yaml.safe_load(path.read_text()))
        except yaml.YAMLError as err:
            raise ManifestError(f"{path}: not valid YAML ({err})") from err
        except ManifestError as err:
            raise ManifestError(f"{path}: {err}") from None
