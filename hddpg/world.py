"""Worlds: an occupancy grid with a resolution and an origin, a start pose and named targets.

One :class:`World` is what the simulator builds its walls from, what it publishes on ``map``, what
the checks and the pictures read. Its sources:

- a ROS ``map_server`` map (:func:`load_map`): a YAML file naming a PGM (P5 or P2) or PNG image,
  read exactly as nav2's map_server reads it (``resolution``, ``origin`` [x, y, yaw], ``negate``,
  ``occupied_thresh``, ``free_thresh``, ``mode`` trinary, scale or raw);
- a world file (:func:`load_world`): a YAML file naming such a map, with its start and targets;
- a cell maze, rasterised (``sim_bridge.maze.maze_world``; the world carries the maze);
- the seeded generator (``sim_bridge.world_gen``).

Cells hold map_server's values: 0 free, 100 occupied, -1 unknown (a scale map has values between);
row 0 is the lowest row of the grid frame, whose pose in the world is ``origin``. A cell is a wall
when it is occupied (100, nav2's lethal value), or unknown and ``unknown_is_wall`` (the default: a
robot must not drive into what its map never saw). Outside the grid counts as a wall.

numpy and yaml only (the policy server reads maps too); PNG images need Pillow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hddpg.config import read_yaml
from hddpg.errors import ConfigError, HddpgError
from hddpg.task import Workspace

OCCUPIED, FREE, UNKNOWN = 100, 0, -1
MODES = ("trinary", "scale", "raw")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
DEFAULT_MAX_STEPS = 500

Pose2 = tuple[float, float, float]
Point = tuple[float, float]


class WorldError(HddpgError):
    """A map or world file is malformed; the message names the file and the key."""


@dataclass(frozen=True)
class Scenario:
    """A task in a world: drive from the start to a named target within ``max_steps`` steps."""

    target: str
    max_steps: int


@dataclass(frozen=True, eq=False)
class World:
    """An occupancy grid (``cells[row, col]``, int8) of ``resolution`` m per cell whose corner
    of cell (0, 0) lies at ``origin`` (x, y, yaw) in the world, with a start and named targets."""

    name: str
    cells: np.ndarray
    resolution: float
    origin: Pose2
    start: Pose2 | None = None
    targets: dict[str, Point] = field(default_factory=dict)
    scenarios: dict[int, Scenario] = field(default_factory=dict)
    unknown_is_wall: bool = True
    source: str = "<memory>"
    maze: Any = None
    """The cell maze (``sim_bridge.maze.Maze``) this world was rasterised from, or None."""

    def __post_init__(self) -> None:
        if self.cells.ndim != 2 or self.cells.dtype != np.int8 or 0 in self.cells.shape:
            raise WorldError(f"{self.source}: cells must be a non-empty 2-D int8 array, got "
                             f"{self.cells.dtype} of shape {self.cells.shape}")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise WorldError(f"{self.source}: resolution must be > 0, got {self.resolution}")

    # ------------------------------------------------------------------ the grid
    @property
    def rows(self) -> int:
        return int(self.cells.shape[0])

    @property
    def cols(self) -> int:
        return int(self.cells.shape[1])

    @cached_property
    def walls(self) -> np.ndarray:
        """Bool cells: occupied, or unknown when ``unknown_is_wall``."""
        walls = self.cells >= OCCUPIED
        return walls | (self.cells == UNKNOWN) if self.unknown_is_wall else walls

    def to_grid(self, points: np.ndarray) -> np.ndarray:
        """World points (n, 2) in the grid frame (metres from the corner of cell (0, 0))."""
        x0, y0, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        d = np.asarray(points, dtype=np.float64).reshape(-1, 2) - (x0, y0)
        return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)

    def to_world(self, points: np.ndarray) -> np.ndarray:
        """Grid-frame points (n, 2) in the world."""
        x0, y0, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        g = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        return np.stack([x0 + c * g[:, 0] - s * g[:, 1], y0 + s * g[:, 0] + c * g[:, 1]], axis=1)

    def cells_of(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of the cells holding world points (n, 2); they may lie off the grid."""
        g = np.floor(self.to_grid(points) / self.resolution).astype(np.int64)
        return g[:, 1], g[:, 0]

    def cell_center(self, row: int, col: int) -> Point:
        """World (x, y) of the centre of cell (row, col)."""
        p = self.to_world(np.array([[(col + 0.5) * self.resolution, (row + 0.5) * self.resolution]]))[0]
        return float(p[0]), float(p[1])

    def blocked_at(self, points: np.ndarray) -> np.ndarray:
        """Whether each world point (n, 2) lies in a wall cell or off the grid."""
        r, c = self.cells_of(points)
        on = (r >= 0) & (c >= 0) & (r < self.rows) & (c < self.cols)
        out = np.ones(len(r), dtype=bool)
        out[on] = self.walls[r[on], c[on]]
        return out

    def crosses_wall(self, a: Point, b: Point) -> bool:
        """True when the straight line from ``a`` to ``b`` meets a wall (a maze's wall centre lines;
        else a wall cell, sampled every half cell)."""
        if self.maze is not None:
            return bool(self.maze.crosses_wall(a, b))
        n = max(2, int(math.ceil(math.dist(a, b) / (self.resolution / 2))) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        return bool(self.blocked_at(np.asarray(a) + t * (np.asarray(b) - np.asarray(a))).any())

    # ------------------------------------------------------------------ extent
    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)``: a maze's outer boundary, else the grid's corners'
        axis-aligned box in the world."""
        if self.maze is not None:
            return tuple(self.maze.bounds)  # type: ignore[return-value]
        w, h = self.cols * self.resolution, self.rows * self.resolution
        corners = self.to_world(np.array([[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]]))
        return (float(corners[:, 0].min()), float(corners[:, 0].max()),
                float(corners[:, 1].min()), float(corners[:, 1].max()))

    def inside(self, x: float, y: float) -> bool:
        """True when (x, y) lies inside the maze's outer boundary, or on the grid."""
        if self.maze is not None:
            return bool(self.maze.inside(x, y))
        r, c = self.cells_of(np.array([[x, y]]))
        return bool(0 <= r[0] < self.rows and 0 <= c[0] < self.cols)

    @cached_property
    def workspace(self) -> Workspace:
        """Where goals and subgoals may lie: a maze's inside less its subgoal margin, else the
        axis-aligned box of the free cells' centres."""
        if self.maze is not None:
            return self.maze.workspace
        rows, cols = np.nonzero(~self.walls)
        if rows.size == 0:
            raise WorldError(f"{self.source}: the world has no free cell")
        centres = self.to_world(np.stack([(cols + 0.5), (rows + 0.5)], axis=1) * self.resolution)
        return Workspace(float(centres[:, 0].min()), float(centres[:, 0].max()),
                         float(centres[:, 1].min()), float(centres[:, 1].max()))

    # ------------------------------------------------------------------ tasks
    def scenario_goal(self, scenario: int) -> Point:
        """The target position of a scenario number, or a WorldError listing the known ones."""
        if scenario not in self.scenarios:
            known = ", ".join(str(k) for k in sorted(self.scenarios)) or "none"
            raise WorldError(f"world '{self.name}' has no scenario {scenario}; it has {known}")
        return self.targets[self.scenarios[scenario].target]

    def with_start(self, start: Pose2) -> "World":
        """The same world with another start pose."""
        return replace(self, start=(float(start[0]), float(start[1]), float(start[2])))

    def to_json(self) -> dict[str, Any]:
        """The world as JSON-able values (what ``<ns>/sim/maze`` replies): a maze's own fields,
        or the name, grid size, resolution, origin, bounds, workspace, start, targets, scenarios."""
        grid = {"resolution": self.resolution, "origin": list(self.origin), "width": self.cols,
                "height": self.rows, "unknown_is_wall": self.unknown_is_wall, "source": self.source}
        if self.maze is not None:
            return {**self.maze.to_json(), "start": None if self.start is None else list(self.start), "grid": grid}
        return {
            "name": self.name,
            "bounds": list(self.bounds),
            "workspace": self.workspace.as_list(),
            "start": None if self.start is None else list(self.start),
            "targets": {k: list(v) for k, v in self.targets.items()},
            "scenarios": {str(k): {"target": s.target, "max_steps": s.max_steps,
                                   "goal": list(self.targets[s.target])} for k, s in self.scenarios.items()},
            "grid": grid,
        }


# ---------------------------------------------------------------------- map_server maps
def map_cells(colour: np.ndarray, alpha: np.ndarray | None, *, mode: str, negate: bool,
              occupied_thresh: float, free_thresh: float) -> np.ndarray:
    """map_server's values of an image (row 0 at the top, as stored): ``colour`` the mean of the
    colour channels and ``alpha`` the opacity, both in [0, 1]. Returns int8 cells, row 0 at the
    bottom. Trinary averages the opacity in with the three colour channels, as map_server does."""
    shade = colour if alpha is None or mode != "trinary" else (3.0 * colour + alpha) / 4.0
    occ = shade if negate else 1.0 - shade
    if mode == "raw":
        value = np.floor(colour * 255.0 + 0.5)
        cells = np.where(value <= OCCUPIED, value, UNKNOWN)
    else:
        between = (np.full(occ.shape, UNKNOWN, dtype=np.float64) if mode == "trinary" else
                   np.rint((occ - free_thresh) / (occupied_thresh - free_thresh) * 100.0))
        cells = np.where(occ > occupied_thresh, OCCUPIED, np.where(occ < free_thresh, FREE, between))
        if mode == "scale" and alpha is not None:
            cells = np.where(alpha < 1.0, UNKNOWN, cells)
    return np.ascontiguousarray(cells[::-1], dtype=np.int8)


def read_image(path: Path, where: str) -> tuple[np.ndarray, np.ndarray | None]:
    """The mean colour and the opacity (None when opaque by format) of a PGM or PNG image, in
    [0, 1], row 0 at the top; ``where`` (file and key) starts every error message."""
    try:
        data = path.read_bytes()
    except OSError as err:
        raise WorldError(f"{where}: cannot read the image {path} ({err.strerror or err})") from err
    if data[:2] in (b"P5", b"P2"):
        return _read_pgm(data, f"{where}: {path}"), None
    if data[:8] == PNG_MAGIC:
        return _read_png(path, f"{where}: {path}")
    raise WorldError(f"{where}: {path} is neither a PGM (P5, P2) nor a PNG image")


def _read_pgm(data: bytes, where: str) -> np.ndarray:
    """A PGM's samples over its maxval; header comments (``#`` to the end of the line) allowed."""
    fields: list[bytes] = []
    pos = 2
    while len(fields) < 3:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            end = data.find(b"\n", pos)
            pos = len(data) if end < 0 else end + 1
            continue
        start = pos
        while pos < len(data) and not data[pos:pos + 1].isspace() and data[pos:pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise WorldError(f"{where}: truncated PGM header (expected width, height and maxval)")
        fields.append(data[start:pos])
    try:
        width, height, maxval = (int(f) for f in fields)
    except ValueError as err:
        raise WorldError(f"{where}: PGM header is not width height maxval: {b' '.join(fields)!r}") from err
    if width < 1 or height < 1 or not 1 <= maxval <= 65535:
        raise WorldError(f"{where}: PGM size {width} x {height} and maxval {maxval} out of range")
    count = width * height
    if data[:2] == b"P5":
        body = data[pos + 1:]
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        if len(body) < count * dtype.itemsize:
            raise WorldError(f"{where}: truncated PGM: {len(body)} bytes of pixels for {width} x {height}")
        samples = np.frombuffer(body, dtype=dtype, count=count)
    else:
        try:
            samples = np.array(data[pos:].split(), dtype=np.int64)
        except ValueError as err:
            raise WorldError(f"{where}: a P2 pixel is not an integer") from err
        if samples.size < count:
            raise WorldError(f"{where}: truncated PGM: {samples.size} pixels for {width} x {height}")
        samples = samples[:count]
    if int(samples.max()) > maxval:
        raise WorldError(f"{where}: a pixel exceeds the PGM's maxval {maxval}")
    return samples.reshape(height, width).astype(np.float64) / maxval


def _read_png(path: Path, where: str) -> tuple[np.ndarray, np.ndarray | None]:
    try:
        from PIL import Image
    except ImportError as err:
        raise WorldError(f"{where}: PNG maps need Pillow (pip install pillow)") from err
    try:
        with Image.open(path) as img:
            img.load()
            if img.mode == "P":
                img = img.convert("RGBA" if "transparency" in img.info else "RGB")
            depth = 65535.0 if img.mode.startswith("I;16") else 255.0
            if img.mode not in ("L", "LA", "RGB", "RGBA") and depth == 255.0:
                img = img.convert("RGBA" if "A" in img.getbands() else "RGB")
            pixels = np.asarray(img, dtype=np.float64) / depth
    except OSError as err:
        raise WorldError(f"{where}: not a readable PNG ({err})") from err
    if pixels.ndim == 2:
        return pixels, None
    bands = pixels.shape[2]
    colour = pixels[..., 0] if bands <= 2 else pixels[..., :3].mean(axis=2)
    return colour, (pixels[..., -1] if bands in (2, 4) else None)


def _yaml_mapping(path: Path) -> dict[str, Any]:
    """The YAML mapping of a map or world file (a WorldError naming the file otherwise)."""
    try:
        return read_yaml(path)
    except ConfigError as err:
        raise WorldError(str(err)) from err


def _number(data: dict[str, Any], key: str, where: Path, low: float | None = None,
            high: float | None = None) -> float:
    if key not in data:
        raise WorldError(f"{where}: missing key '{key}'")
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise WorldError(f"{where}: key '{key}' must be a finite number, got {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        raise WorldError(f"{where}: key '{key}' must be in [{low}, {high}], got {value!r}")
    return float(value)


def _numbers(value: Any, n: int, key: str, where: Path) -> tuple[float, ...]:
    ok = isinstance(value, (list, tuple)) and len(value) == n and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    if not ok:
        raise WorldError(f"{where}: key '{key}' must be a list of {n} finite numbers, got {value!r}")
    return tuple(float(v) for v in value)


def load_map(path: str | Path, *, unknown_is_wall: bool = True, name: str | None = None) -> World:
    """A ``map_server`` map (YAML + PGM/PNG) as a World without start or targets. The keys
    nav2 requires (image, resolution, origin, negate, occupied_thresh, free_thresh) must be
    there; ``mode`` defaults to trinary; the image path is relative to the YAML file."""
    path = Path(path)
    data = _yaml_mapping(path)
    image = data.get("image")
    if not isinstance(image, str) or not image:
        raise WorldError(f"{path}: key 'image' must name the map's image file, got {image!r}")
    resolution = _number(data, "resolution", path)
    if resolution <= 0:
        raise WorldError(f"{path}: key 'resolution' must be > 0, got {resolution}")
    if "origin" not in data:
        raise WorldError(f"{path}: missing key 'origin'")
    origin = _numbers(data["origin"], 3, "origin", path)
    occupied = _number(data, "occupied_thresh", path, 0.0, 1.0)
    free = _number(data, "free_thresh", path, 0.0, 1.0)
    if free >= occupied:
        raise WorldError(f"{path}: key 'free_thresh' ({free}) must be below occupied_thresh ({occupied})")
    negate = data.get("negate")
    if isinstance(negate, bool) or isinstance(negate, int):
        negate = bool(negate)
    else:
        raise WorldError(f"{path}: key 'negate' must be 0 or 1 (or a boolean), got {negate!r}")
    mode = data.get("mode", "trinary")
    if not isinstance(mode, str) or mode.lower() not in MODES:
        raise WorldError(f"{path}: key 'mode' must be one of {', '.join(MODES)}, got {mode!r}")
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    colour, alpha = read_image(image_path, f"{path}: key 'image'")
    cells = map_cells(colour, alpha, mode=mode.lower(), negate=negate, occupied_thresh=occupied, free_thresh=free)
    return World(name or path.stem, cells, resolution, (origin[0], origin[1], origin[2]),
                 unknown_is_wall=unknown_is_wall, source=str(path))


# ---------------------------------------------------------------------- world files
WORLD_KEYS = ("name", "map", "unknown", "start", "targets", "scenarios", "description")


def load_world(path: str | Path, *, unknown_is_wall: bool | None = None) -> World:
    """A world file: ``map`` (a map_server YAML, relative to this file), optional ``name``,
    ``unknown`` (wall or free; ``unknown_is_wall`` overrides it), ``start`` [x, y, yaw],
    ``targets`` {name: [x, y]} and ``scenarios`` {number: {target, max_steps}}."""
    path = Path(path)
    data = _yaml_mapping(path)
    for key in data:
        if key not in WORLD_KEYS:
            raise WorldError(f"{path}: unknown key '{key}'; expected one of {', '.join(WORLD_KEYS)}")
    map_name = data.get("map")
    if not isinstance(map_name, str) or not map_name:
        raise WorldError(f"{path}: key 'map' must name a map_server YAML file, got {map_name!r}")
    unknown = data.get("unknown", "wall")
    if unknown not in ("wall", "free"):
        raise WorldError(f"{path}: key 'unknown' must be 'wall' or 'free', got {unknown!r}")
    wall = unknown == "wall" if unknown_is_wall is None else unknown_is_wall
    map_path = Path(map_name) if Path(map_name).is_absolute() else path.parent / map_name
    if not map_path.is_file():
        raise WorldError(f"{path}: key 'map': no such file {map_path}")
    world = load_map(map_path, unknown_is_wall=wall, name=str(data.get("name", path.stem)))
    start = _numbers(data["start"], 3, "start", path) if "start" in data else None
    targets_raw = data.get("targets") or {}
    if not isinstance(targets_raw, dict):
        raise WorldError(f"{path}: key 'targets' must map names to [x, y]")
    targets = {str(k): _numbers(v, 2, f"targets.{k}", path) for k, v in targets_raw.items()}
    scenarios = _scenarios(data.get("scenarios") or {}, targets, path)
    for what, point in [*([("start", start[:2])] if start else []), *((f"targets.{k}", p) for k, p in targets.items())]:
        if not world.inside(*point):
            raise WorldError(f"{path}: key '{what}': ({point[0]}, {point[1]}) lies off the map {world.bounds}")
    return replace(world, start=start, targets=targets, scenarios=scenarios, source=str(path))  # type: ignore[arg-type]


def _scenarios(raw: Any, targets: dict[str, Point], where: Path) -> dict[int, Scenario]:
    if not isinstance(raw, dict):
        raise WorldError(f"{where}: key 'scenarios' must map numbers to {{target: NAME, max_steps: N}}")
    out: dict[int, Scenario] = {}
    for k, s in raw.items():
        if isinstance(k, bool) or not isinstance(k, int) or not isinstance(s, dict) or "target" not in s:
            raise WorldError(f"{where}: key 'scenarios' must map numbers to {{target: NAME, max_steps: N}}")
        if s["target"] not in targets:
            raise WorldError(f"{where}: key 'scenarios.{k}' names target {s['target']!r}; known targets: "
                             f"{', '.join(targets) or 'none'}")
        steps = s.get("max_steps", DEFAULT_MAX_STEPS)
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise WorldError(f"{where}: key 'scenarios.{k}.max_steps' must be a positive integer, got {steps!r}")
        out[k] = Scenario(str(s["target"]), steps)
    return out


def is_map_file(path: str | Path) -> bool:
    """True when ``path`` is a YAML mapping with an ``image`` key (a map_server map)."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError):
        return False
    return isinstance(data, dict) and "image" in data
