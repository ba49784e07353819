"""The metrics navigation people report, per world: success, SPL, collisions, time-outs and the
time to the goal.

SPL, success weighted by path length (Anderson et al. 2018, "On Evaluation of Embodied Navigation
Agents"): an episode scores ``S * L / max(P, L)``, S 1 at the goal and 0 otherwise, L the shortest
path from the episode's start to its goal, P the path driven; a set of episodes the mean. Here L is
the geodesic on the inflated grid of the episode's world (:mod:`trainer.worlds.grid_geodesic`: through the
cells a robot fits near, 0.05 m off the walls' surface) and P the sum of the odometry's displacements
step by step. An episode whose goal no way reaches has no L: it is left out of the mean and counted.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hddpg.jsonout import emit
from hddpg.overwrite import atomic_output
from trainer.config import TrainConfig
from trainer.runtime.env import COLLISION, GOAL, TIMEOUT
from trainer.worlds.grid_geodesic import FAR
from trainer.worlds.world_source import grid_geodesic_of, named_world

STEP_SECONDS = 0.2
"""Robot time of one environment step (the sim's control period, SPEC section 2)."""


def spl(success: bool, shortest: float, driven: float) -> float:
    """One episode's SPL: ``shortest / max(driven, shortest)`` at the goal, else 0."""
    if not (math.isfinite(shortest) and shortest > 0.0):
        raise ValueError(f"SPL needs a positive, finite shortest path, got {shortest}")
    return shortest / max(driven, shortest) if success else 0.0


def world_name(cfg: TrainConfig, spec: str) -> str:
    """The world an episode ran in: its reset's ``spec``, else the bridge's own (``bridge.world``
    over ``bridge.maze``)."""
    return spec or cfg.bridge.world or cfg.bridge.maze


def shortest_path(cfg: TrainConfig, world: str, start: tuple[float, float], goal: tuple[float, float]) -> float:
    """The geodesic (m) on ``world``'s inflated grid from ``start`` to ``goal`` (inf: none leads)."""
    geodesic = grid_geodesic_of(named_world(world_name(cfg, world)))
    d = float(geodesic(np.array([start], dtype=np.float64), np.array([goal], dtype=np.float64))[0])
    return d if d < FAR else math.inf


def add_shortest_paths(records: list[dict[str, Any]], cfg: TrainConfig) -> None:
    """Name each episode record's world (``world``) and give it its shortest path (``shortest``,
    from its first point to its goal)."""
    for r in records:
        r["world"] = world_name(cfg, r["world"])
        r["shortest"] = shortest_path(cfg, r["world"], tuple(r["points"][0]), tuple(r["goal"]))


def navigation(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Success, SPL, collisions, time-outs and the mean time to the goal (s) of episode records
    (each with ``event``, ``steps``, ``path`` and ``shortest``)."""
    n = len(records)
    reached = [r for r in records if r["event"] == GOAL]
    measured = [r for r in records if math.isfinite(r.get("shortest", math.inf)) and r["shortest"] > 0.0]
    out: dict[str, Any] = {
        "episodes": n,
        "success": len(reached) / n if n else None,
        "spl": float(np.mean([spl(r["event"] == GOAL, r["shortest"], r["path"]) for r in measured]))
        if measured else None,
        "collisions": sum(r["event"] == COLLISION for r in records),
        "timeouts": sum(r["event"] == TIMEOUT for r in records),
        "time_to_goal_s": round(float(np.mean([r["steps"] for r in reached])) * STEP_SECONDS, 1) if reached else None,
    }
    if len(measured) < n:
        out["without_shortest"] = n - len(measured)
    return out


def per_world(records: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """:func:`navigation` of each world's records, worlds in the order they first came."""
    worlds = list(dict.fromkeys(r["world"] for r in records))
    return {w: navigation([r for r in records if r["world"] == w]) for w in worlds}


COLUMNS = (("world", "world", "{}"), ("policy", "policy", "{}"), ("episodes", "pairs", "{}"),
           ("success", "success", "{:.2f}"), ("spl", "SPL", "{:.2f}"), ("collisions", "collisions", "{}"),
           ("timeouts", "time-outs", "{}"), ("time_to_goal_s", "time to goal (s)", "{:.1f}"))
"""The table's columns: key, heading, format."""


def table(rows: list[dict[str, Any]]) -> str:
    """Rows of :func:`navigation` metrics (with ``world`` and, where given, ``policy``) as an aligned
    text table; a column no row has is left out, a value a row lacks shows as '-'."""
    columns = [c for c in COLUMNS if any(c[0] in r for r in rows)]
    cells = [[c[1] for c in columns]] + [["-" if r.get(k) is None else fmt.format(r[k]) for k, _, fmt in columns]
                                         for r in rows]
    widths = [max(len(line[i]) for line in cells) for i in range(len(columns))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(line, widths)).rstrip() for line in cells)


def world_rows(worlds: dict[str, dict[str, Any]], policy: str | None = None) -> list[dict[str, Any]]:
    """A result's per-world metrics as :func:`table` rows (named ``policy`` when given)."""
    return [{"world": w, **({"policy": policy} if policy else {}), **m} for w, m in worlds.items()]


def emit_with_table(result: dict[str, Any], as_json: bool, rows: list[dict[str, Any]]) -> None:
    """Print ``result`` as one JSON object, or its figures as lines (but the per-world ones,
    ``worlds`` and ``rows``) and then ``rows`` as a :func:`table`."""
    if as_json:
        emit(result, True)
        return
    emit({k: v for k, v in result.items() if k not in ("worlds", "rows")}, False)
    print(table(rows), flush=True)


def episode_line(record: dict[str, Any]) -> dict[str, Any]:
    """One evaluation episode as plain data: its world, start, goal, outcome, steps, the path
    driven, the shortest path and its SPL term (None without a shortest path)."""
    shortest = record.get("shortest", math.nan)
    known = math.isfinite(shortest) and shortest > 0.0
    return {"world": record["world"], "seed": record["seed"], "start": [round(float(v), 3) for v in record["points"][0]],
            "goal": [round(float(v), 3) for v in record["goal"]], "event": record["event"], "steps": record["steps"],
            "path_m": round(float(record["path"]), 3), "shortest_m": round(float(shortest), 3) if known else None,
            "spl": round(spl(record["event"] == GOAL, shortest, record["path"]), 4) if known else None}


def write_episode_lines(records: list[dict[str, Any]], path: Path) -> None:
    """Every episode's :func:`episode_line` as JSON lines in ``path``, written atomically."""
    with atomic_output(path) as tmp:
        tmp.write_text("".join(json.dumps(episode_line(r)) + "\n" for r in records))
