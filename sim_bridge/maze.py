"""Maze files: a YAML header and an ASCII-art layout with walls on cell boundaries.

A maze file looks like this (see ``sim_bridge/mazes/paper.yaml``)::

    name: paper
    cell_size: 1.0             # metres per cell
    origin: [-5.0, -5.0]       # world (x, y) of the bottom-left corner
    start: {x: 0.5, y: 0.5, yaw: 0.0}
    targets: {S1: [-2.5, 2.5]}
    scenarios: {1: {target: S1, max_steps: 500}}
    layout: |
      +--+--+
      |     |
      +--+  +
      |     |
      +--+--+

In ``layout``, ``+`` marks cell corners, ``--`` a wall on a horizontal boundary and ``|`` a
wall on a vertical one; two spaces (or one) mean no wall. The first line is the top edge
(largest y). The outer boundary must be closed. Errors name the file, the line and what was
expected.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hddpg.errors import HddpgError
from hddpg.task import Workspace
from hddpg.world import Scenario, World

MAZE_DIR = Path(__file__).parent / "mazes"
DEFAULT_MAZE = "paper"


class MazeError(HddpgError):
    """A maze file is malformed; the message names the file, the line and what was expected."""


@dataclass(frozen=True)
class Maze:
    """A rectangular grid maze with walls on cell boundaries.

    ``h_walls[j, i]`` is the wall on the horizontal boundary ``y = origin_y + j * cell`` under
    cell column ``i``; ``v_walls[j, i]`` the wall on the vertical boundary
    ``x = origin_x + i * cell`` beside cell row ``j``. Row 0 is the bottom row.
    """

    name: str
    cell_size: float
    origin: tuple[float, float]
    h_walls: np.ndarray
    v_walls: np.ndarray
    start: tuple[float, float, float]
    targets: dict[str, tuple[float, float]]
    scenarios: dict[int, Scenario]
    subgoal_margin: float = 0.3
    source: str = "<string>"
    layout: str = field(default="", repr=False)

    @property
    def rows(self) -> int:
        return self.v_walls.shape[0]

    @property
    def cols(self) -> int:
        return self.h_walls.shape[1]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the outer boundary."""
        x0, y0 = self.origin
        return (x0, x0 + self.cols * self.cell_size, y0, y0 + self.rows * self.cell_size)

    @property
    def workspace(self) -> Workspace:
        """Where subgoals may lie: the inside of the outer boundary, less ``subgoal_margin``."""
        x_min, x_max, y_min, y_max = self.bounds
        m = self.subgoal_margin
        return Workspace(x_min + m, x_max - m, y_min + m, y_max - m)

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The (column, row) of the cell holding world point (x, y)."""
        i = int(math.floor((x - self.origin[0]) / self.cell_size))
        j = int(math.floor((y - self.origin[1]) / self.cell_size))
        return i, j

    def cell_center(self, i: int, j: int) -> tuple[float, float]:
        """World (x, y) of the centre of cell (i, j)."""
        return (self.origin[0] + (i + 0.5) * self.cell_size, self.origin[1] + (j + 0.5) * self.cell_size)

    def inside(self, x: float, y: float) -> bool:
        """True when (x, y) lies strictly inside the outer boundary."""
        x_min, x_max, y_min, y_max = self.bounds
        return x_min < x < x_max and y_min < y < y_max

    def open_neighbours(self, i: int, j: int) -> list[tuple[int, int]]:
        """Cells reachable from (i, j) in one move (no wall in between)."""
        out = []
        if i > 0 and not self.v_walls[j, i]:
            out.append((i - 1, j))
        if i < self.cols - 1 and not self.v_walls[j, i + 1]:
            out.append((i + 1, j))
        if j > 0 and not self.h_walls[j, i]:
            out.append((i, j - 1))
        if j < self.rows - 1 and not self.h_walls[j + 1, i]:
            out.append((i, j + 1))
        return out

    def bfs(self, start: tuple[int, int]) -> np.ndarray:
        """Cell-path lengths from ``start`` to every cell (-1 where unreachable), shape (cols, rows)."""
        dist = np.full((self.cols, self.rows), -1, dtype=int)
        dist[start] = 0
        queue = deque([start])
        while queue:
            cell = queue.popleft()
            for nb in self.open_neighbours(*cell):
                if dist[nb] < 0:
                    dist[nb] = dist[cell] + 1
                    queue.append(nb)
        return dist

    def path_length(self, target: str) -> int:
        """Shortest cell path (BFS moves) from the start cell to a named target's cell."""
        dist = self.bfs(self.cell_of(*self.start[:2]))
        return int(dist[self.cell_of(*self.targets[target])])

    def wall_segments(self) -> list[tuple[float, float, float, float]]:
        """Walls as ``(x0, y0, x1, y1)`` segments, with collinear neighbours merged."""
        x0, y0 = self.origin
        c = self.cell_size
        segments = []
        for j in range(self.rows + 1):
            for start, stop in _runs(self.h_walls[j]):
                segments.append((x0 + start * c, y0 + j * c, x0 + stop * c, y0 + j * c))
        for i in range(self.cols + 1):
            for start, stop in _runs(self.v_walls[:, i]):
                segments.append((x0 + i * c, y0 + start * c, x0 + i * c, y0 + stop * c))
        return segments

    def crosses_wall(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """True when the straight line from ``a`` to ``b`` meets the centre line of a wall."""
        return any(_segments_meet(a, b, (x0, y0), (x1, y1)) for x0, y0, x1, y1 in self.wall_segments())

    def scenario_goal(self, scenario: int) -> tuple[float, float]:
        """The target position of a scenario number, or a MazeError listing the known ones."""
        if scenario not in self.scenarios:
            known = ", ".join(str(k) for k in sorted(self.scenarios))
            raise MazeError(f"maze '{self.name}' has no scenario {scenario}; it has {known}")
        return self.targets[self.scenarios[scenario].target]

    def to_json(self) -> dict[str, Any]:
        """The maze as JSON-able values (what ``<ns>/sim/maze`` replies)."""
        return {
            "name": self.name,
            "cell_size": self.cell_size,
            "origin": list(self.origin),
            "rows": self.rows,
            "cols": self.cols,
            "bounds": list(self.bounds),
            "workspace": self.workspace.as_list(),
            "start": list(self.start),
            "targets": {k: list(v) for k, v in self.targets.items()},
            "scenarios": {str(k): {"target": s.target, "max_steps": s.max_steps,
                                   "goal": list(self.targets[s.target])}
                          for k, s in self.scenarios.items()},
            "walls": [list(s) for s in self.wall_segments()],
            "layout": self.layout,
        }


def _segments_meet(p: tuple[float, float], q: tuple[float, float], r: tuple[float, float],
                   s: tuple[float, float]) -> bool:
    """True when segments pq and rs share a point (touching counts)."""
    def side(a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]) -> float:
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    return side(r, s, p) * side(r, s, q) <= 0 and side(p, q, r) * side(p, q, s) <= 0


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    runs, start = [], None
    for k, flag in enumerate(list(flags) + [False]):
        if flag and start is None:
            start = k
        elif not flag and start is not None:
            runs.append((start, k))
            start = None
    return runs


def _parse_layout(text: str, source: str, first_line: int) -> tuple[np.ndarray, np.ndarray]:
    lines = text.rstrip("\n").split("\n")
    if len(lines) < 3 or len(lines) % 2 == 0:
        raise MazeError(f"{source}:{first_line}: layout has {len(lines)} lines; expected an odd "
                        "number >= 3 (a boundary line, then a cell line and a boundary line per row)")
    width = len(lines[0].rstrip())
    if width < 4 or (width - 1) % 3:
        raise MazeError(f"{source}:{first_line}: top line is {width} characters; expected "
                        "3 * columns + 1, like '+--+--+'")
    cols, rows = (width - 1) // 3, (len(lines) - 1) // 2
    h = np.zeros((rows + 1, cols), dtype=bool)
    v = np.zeros((rows, cols + 1), dtype=bool)
    for k, raw in enumerate(lines):
        lineno = first_line + k
        line = raw.rstrip().ljust(width)
        if len(line) != width:
            raise MazeError(f"{source}:{lineno}: line is {len(raw.rstrip())} characters; "
                            f"expected {width} like the first line")
        if k % 2 == 0:
            j = rows - k // 2
            for i in range(cols + 1):
                if line[3 * i] != "+":
                    raise MazeError(f"{source}:{lineno}: expected '+' at column {3 * i + 1}, "
                                    f"found {line[3 * i]!r}")
            for i in range(cols):
                seg = line[3 * i + 1: 3 * i + 3]
                if seg not in ("--", "  "):
                    raise MazeError(f"{source}:{lineno}: expected '--' or '  ' at columns "
                                    f"{3 * i + 2}-{3 * i + 3}, found {seg!r}")
                h[j, i] = seg == "--"
        else:
            j = rows - 1 - k // 2
            for i in range(cols + 1):
                ch = line[3 * i]
                if ch not in "| ":
                    raise MazeError(f"{source}:{lineno}: expected '|' or ' ' at column "
                                    f"{3 * i + 1}, found {ch!r}")
                v[j, i] = ch == "|"
            for i in range(cols):
                seg = line[3 * i + 1: 3 * i + 3]
                if seg.strip():
                    raise MazeError(f"{source}:{lineno}: expected spaces inside cells at columns "
                                    f"{3 * i + 2}-{3 * i + 3}, found {seg!r}")
    if not (h[0].all() and h[-1].all() and v[:, 0].all() and v[:, -1].all()):
        raise MazeError(f"{source}:{first_line}: the outer boundary must be closed "
                        "(walls all around the layout)")
    return h, v


def _number(value: Any, what: str, source: str, line: int) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MazeError(f"{source}:{line}: {what} must be a finite number, got {value!r}")
    return float(value)


def _point(value: Any, what: str, source: str, line: int) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise MazeError(f"{source}:{line}: {what} must be [x, y], got {value!r}")
    return (_number(value[0], f"{what} x", source, line), _number(value[1], f"{what} y", source, line))


def parse_maze(text: str, source: str = "<string>") -> Maze:
    """Parse a maze file's text; every error names ``source``, the line and the expectation."""
    try:
        root = yaml.compose(text)
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise MazeError(f"{source}: not valid YAML ({err})") from err
    if not isinstance(data, dict) or root is None:
        raise MazeError(f"{source}:1: expected a YAML mapping with name, start, targets, layout")
    lines = {key.value: (key.start_mark.line + 1, node) for key, node in root.value}

    def line_of(key: str) -> int:
        return lines.get(key, (1, None))[0]

    for key in ("name", "start", "targets", "layout"):
        if key not in data:
            raise MazeError(f"{source}:1: missing key '{key}'")
    known = {"name", "cell_size", "origin", "start", "targets", "scenarios", "layout",
             "subgoal_margin", "description"}
    for key in data:
        if key not in known:
            raise MazeError(f"{source}:{line_of(key)}: unknown key '{key}'; expected one of "
                            f"{', '.join(sorted(known))}")
    layout = data["layout"]
    if not isinstance(layout, str):
        raise MazeError(f"{source}:{line_of('layout')}: layout must be a block of text (use 'layout: |')")
    node = lines["layout"][1]
    first = node.start_mark.line + 2 if getattr(node, "style", None) in ("|", ">") else node.start_mark.line + 1
    h, v = _parse_layout(layout, source, first)
    cell = _number(data.get("cell_size", 1.0), "cell_size", source, line_of("cell_size"))
    if cell <= 0:
        raise MazeError(f"{source}:{line_of('cell_size')}: cell_size must be > 0, got {cell}")
    origin = _point(data.get("origin", [-h.shape[1] * cell / 2, -v.shape[0] * cell / 2]),
                    "origin", source, line_of("origin"))
    start = data["start"]
    if not isinstance(start, dict) or not {"x", "y"} <= set(start):
        raise MazeError(f"{source}:{line_of('start')}: start must be {{x: .., y: .., yaw: ..}}")
    start_pose = (_number(start["x"], "start x", source, line_of("start")),
                  _number(start["y"], "start y", source, line_of("start")),
                  _number(start.get("yaw", 0.0), "start yaw", source, line_of("start")))
    targets_raw = data["targets"]
    if not isinstance(targets_raw, dict) or not targets_raw:
        raise MazeError(f"{source}:{line_of('targets')}: targets must map names to [x, y]")
    targets = {str(k): _point(p, f"target {k}", source, line_of("targets")) for k, p in targets_raw.items()}
    scenarios: dict[int, Scenario] = {}
    for k, s in (data.get("scenarios") or {}).items():
        where = f"{source}:{line_of('scenarios')}"
        if not isinstance(k, int) or not isinstance(s, dict) or "target" not in s:
            raise MazeError(f"{where}: scenarios must map numbers to {{target: NAME, max_steps: N}}")
        if s["target"] not in targets:
            raise MazeError(f"{where}: scenario {k} names target {s['target']!r}; known targets: "
                            f"{', '.join(targets)}")
        steps = s.get("max_steps", 500)
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise MazeError(f"{where}: scenario {k} max_steps must be a positive integer, got {steps!r}")
        scenarios[k] = Scenario(target=str(s["target"]), max_steps=steps)
    margin = _number(data.get("subgoal_margin", 0.3), "subgoal_margin", source, line_of("subgoal_margin"))
    maze = Maze(name=str(data["name"]), cell_size=cell, origin=origin, h_walls=h, v_walls=v,
                start=start_pose, targets=targets, scenarios=scenarios, subgoal_margin=margin,
                source=source, layout=layout)
    for what, (x, y) in [("start", start_pose[:2]), *((f"target {k}", p) for k, p in targets.items())]:
        if not maze.inside(x, y):
            raise MazeError(f"{source}:{line_of('start' if what == 'start' else 'targets')}: "
                            f"{what} ({x}, {y}) lies outside the maze bounds {maze.bounds}")
    return maze


def load_maze(name_or_path: str | Path = DEFAULT_MAZE) -> Maze:
    """Load a maze by file path, or by the name of a maze shipped in ``sim_bridge/mazes``."""
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        path = MAZE_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        shipped = ", ".join(sorted(p.stem for p in MAZE_DIR.glob("*.yaml")))
        raise MazeError(f"{name_or_path}: no such maze file (shipped mazes: {shipped})")
    return parse_maze(path.read_text(), str(path))


MAP_RESOLUTION = 0.05
"""Metres per cell of a maze's world (5 cm: a 0.1 m wall is two cells thick)."""
MAP_MARGIN = 0.1
"""A maze's grid reaches this far beyond its outer boundary, so outer walls are whole."""


def maze_world(maze: Maze, thickness: float, resolution: float = MAP_RESOLUTION,
               margin: float = MAP_MARGIN) -> World:
    """The world of ``maze``: its walls rasterised (a cell is occupied when its centre lies within
    a wall box ``thickness`` wide), its start, targets and scenarios; the world carries the maze."""
    if resolution <= 0:
        raise ValueError(f"map resolution must be > 0 m, got {resolution}")
    x_min, x_max, y_min, y_max = maze.bounds
    ox, oy = x_min - margin, y_min - margin
    cols = int(math.ceil((x_max - x_min + 2 * margin) / resolution - 1e-9))
    rows = int(math.ceil((y_max - y_min + 2 * margin) / resolution - 1e-9))
    gx, gy = np.meshgrid(ox + (np.arange(cols) + 0.5) * resolution, oy + (np.arange(rows) + 0.5) * resolution)
    walls = np.zeros((rows, cols), dtype=bool)
    half = thickness / 2
    for x0, y0, x1, y1 in maze.wall_segments():
        walls |= ((gx >= min(x0, x1) - half) & (gx <= max(x0, x1) + half)
                  & (gy >= min(y0, y1) - half) & (gy <= max(y0, y1) + half))
    cells = np.where(walls, 100, 0).astype(np.int8)
    return World(maze.name, cells, resolution, (ox, oy, 0.0), start=maze.start, targets=dict(maze.targets),
                 scenarios=dict(maze.scenarios), source=maze.source, maze=maze)
