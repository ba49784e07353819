"""Goal after goal on one running server (``hddpg evaluate --bundle B --tour N``, ``hddpg bench
tour``): the sim is reset once, at the maze's start and without a goal of its own (the episode
ends only on a collision); the served bundle gets each goal on ``goal_pose`` and says what came
of it on ``policy/goal_status``. The next goal is sent once the server has given an outcome:

- ``reached``: the server says SUCCEEDED and the sim's true pose is within l_b of the goal;
- ``stopped_short``: SUCCEEDED by the server's pose, but not within l_b in truth;
- ``aborted``: the server gave up (no progress after its recoveries), with its reason;
- ``collision``: the sim saw the body touch a wall (or the lidar rule): the tour ends;
- ``no_outcome``: the server said nothing within the bench's limit for the goal, which scales
  with the goal's geodesic distance (``limit_s + per_metre_s`` per metre): the failure a
  deployment cannot accept.

Each goal also counts as an episode of the navigation metrics (:mod:`trainer.evaluation.nav_metrics`) from
where the robot stood when the goal was sent: reached a success, a collision a collision,
``no_outcome`` a time-out; its SPL measures the path driven to it against the inflated grid's
geodesic from there.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
from tqdm import tqdm

from hddpg.errors import ConfigError
from hddpg.messages import GOAL_ABORTED, GOAL_SUCCEEDED
from hddpg.task import TaskSpec, distance
from sim_bridge.maze import Maze, load_maze
from sim_bridge.render import draw_maze
from trainer.runtime.bridges import Bridges
from trainer.runtime.env import COLLISION, GOAL, TIMEOUT, MazeNavEnv
from trainer.worlds.episode_draw import MazeDraw
from trainer.evaluation.evaluate import bundle_config, served_overrides
from trainer.worlds.geodesic import MazeGeodesic
from trainer.evaluation.nav_metrics import STEP_SECONDS, navigation, shortest_path, world_name
from trainer.evaluation.plot import OUTCOME_COLOURS
from trainer.runtime.environments import make_envs
from trainer.evaluation.served_policy import ServedPolicy, bundle_server

REACHED, SHORT, ABORTED, COLLIDED, NO_OUTCOME, NOT_TRIED = (
    "reached", "stopped_short", "aborted", "collision", "no_outcome", "not_tried")
OUTCOMES = (REACHED, SHORT, ABORTED, COLLIDED, NO_OUTCOME, NOT_TRIED)
LIMIT_S, PER_METRE_S = 60.0, 4.0 / 0.22
"""The bench's time for a goal: a minute plus four times the geodesic distance at full speed."""
Point = tuple[float, float]
EVENTS = {REACHED: GOAL, COLLIDED: COLLISION, NO_OUTCOME: TIMEOUT}
"""The episode event each tour outcome counts as in the navigation metrics (any other: a failure)."""


def goal_limits(maze: Maze, start: tuple[float, float], goals: list[tuple[float, float]]) -> list[tuple[float, int]]:
    """Each goal's geodesic distance from the previous one (m) and the bench's steps for it."""
    geodesic = MazeGeodesic(maze)
    points = np.array([start, *goals[:-1]], dtype=np.float64)
    d = geodesic(points, np.array(goals, dtype=np.float64))
    return [(float(m), int(math.ceil((LIMIT_S + PER_METRE_S * float(m)) / STEP_SECONDS))) for m in d]


def path_length(points: list[Point]) -> float:
    """The length (m) of a polyline."""
    return sum(math.dist(a, b) for a, b in zip(points, points[1:]))


def navigation_records(goals: list[dict[str, Any]], world: str) -> list[dict[str, Any]]:
    """A tour's tried goals as episode records of ``world`` for :mod:`trainer.evaluation.nav_metrics`."""
    return [{"event": EVENTS.get(g["outcome"], g["outcome"]), "steps": g["steps"], "path": g["path"],
             "shortest": g["shortest"], "world": world} for g in goals if g["outcome"] != NOT_TRIED]


def _latest_number(policy: ServedPolicy) -> int:
    states = policy.goal_states[0]
    return max((int.from_bytes(g.goal_id[-6:], "big") for g in states), default=0)


def run_tour(policy: ServedPolicy, env: MazeNavEnv, maze: Maze, goals: list[tuple[float, float]], *, seed: int,
             task: TaskSpec, bar: tqdm, shortest: Callable[[Point, Point], float],
             max_steps: int | None = None) -> dict[str, Any]:
    """Drive the tour of ``goals`` (each given at most ``max_steps`` when set); each goal's outcome,
    the path driven to it from where the robot stood when it was sent and that way's ``shortest``
    path, the whole path and the counts."""
    limits = [(m, min(s, max_steps) if max_steps else s) for m, s in goal_limits(maze, maze.start[:2], goals)]
    env.goal = goals[0]
    frame = env.reset_frame(seed=seed, options={"goal": None, "max_steps": sum(s for _, s in limits) + 10})
    deadline = time.monotonic() + 10.0
    while not policy.goal_states[0] and time.monotonic() < deadline:  # the set-up goal's status
        time.sleep(0.01)
    number = _latest_number(policy) + 1
    before = dict(policy.statuses[0].get("recovery") or {})
    policy.start(0, frame)
    outcomes: list[dict[str, Any]] = []
    points, steps, ended, sent_at = [(frame.odom.x, frame.odom.y)], 0, False, 0
    while len(outcomes) < len(goals) and not ended:
        step = env.receive_step()
        steps += 1
        odom = step.frame.odom
        points.append((odom.x, odom.y))
        goal = goals[len(outcomes)]
        code = policy.outcome(0, number)
        if step.frame.event == COLLISION or step.truncated:
            outcome, ended = COLLIDED if step.frame.event == COLLISION else NO_OUTCOME, True
        elif code == GOAL_SUCCEEDED:
            outcome = REACHED if distance(odom.x, odom.y, *goal) < task.reach_radius else SHORT
        elif code == GOAL_ABORTED:
            outcome = ABORTED
        elif steps >= limits[len(outcomes)][1]:
            outcome = NO_OUTCOME
        else:
            continue
        geodesic, _ = limits[len(outcomes)]
        way = points[sent_at:]
        record = {"goal": list(goal), "outcome": outcome, "steps": steps, "seconds": round(steps * STEP_SECONDS, 1),
                  "geodesic": round(geodesic, 2), "path": round(path_length(way), 3),
                  "shortest": round(shortest(way[0], goal), 3)}
        if outcome == ABORTED:
            record["reason"] = _reason(policy, number)
        outcomes.append(record)
        bar.update(1)
        steps, sent_at = 0, len(points) - 1
        if len(outcomes) < len(goals) and not ended:
            env.goal = goals[len(outcomes)]
            number += 1
            policy.send_goal(0, env.goal)
    outcomes += [{"goal": list(g), "outcome": NOT_TRIED, "steps": 0} for g in goals[len(outcomes):]]
    counts = {k: sum(o["outcome"] == k for o in outcomes) for k in OUTCOMES}
    policy.end(0)  # the server holds, its status newer than the last goal's outcome
    after = policy.statuses[0].get("recovery") or {}
    kinds = {k: n - (before.get("by_kind") or {}).get(k, 0) for k, n in (after.get("by_kind") or {}).items()}
    return {"tour": len(goals), **counts, "goals": outcomes, "path_length": round(path_length(points), 3),
            "recoveries": after.get("total", 0) - before.get("total", 0),
            "recovery_seconds": round(after.get("seconds", 0.0) - before.get("seconds", 0.0), 1),
            "guided_seconds": round(after.get("guided_seconds", 0.0) - before.get("guided_seconds", 0.0), 1),
            "escapes": after.get("escapes", 0) - before.get("escapes", 0),
            "recoveries_by_kind": {k: n for k, n in kinds.items() if n}, "points": points}


def _reason(policy: ServedPolicy, number: int) -> str:
    """The server's reason for aborting goal ``number`` (from its JSON status, once it has come)."""
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        for g in policy.statuses[0].get("goals", []):
            if g["number"] == number and g["reason"]:
                return g["reason"]
        time.sleep(0.02)
    return ""


class TourRunner:
    """One sim and one served bundle, for as many tours as asked."""

    def __init__(self, bundle: Path, *, connect: list[str] | None = None, listen: list[str] | None = None,
                 sim_args: tuple[str, ...] = (), serve_set: list[str] | None = None) -> None:
        serve_args = served_overrides(serve_set, bundle)
        cfg = bundle_config(bundle)
        cfg.anywhere.enabled, cfg.realism.randomize = False, False
        self.bundle = bundle
        self.cfg = cfg
        self.world = world_name(cfg, "")
        self.task = cfg.task_spec()
        self.maze = load_maze(cfg.bridge.maze)
        self.bridges = Bridges(cfg, n_envs=1, connect=connect or [], listen=listen or [], sim_args=sim_args)
        try:
            self.envs = make_envs(cfg, self.bridges.open(), jitter=(cfg.eval.jitter_xy, cfg.eval.jitter_yaw),
                                  max_steps=None)
            endpoints = [self.bridges.proc.endpoint] if self.bridges.proc else (self.bridges.connect or self.bridges.listen)
            self.policy = ServedPolicy(bundle_server(bundle), self.bridges.session, self.envs, endpoints,  # type: ignore[arg-type]
                                       serve_set=serve_args)
        except BaseException:
            self.bridges.close()
            raise

    def tour(self, seed: int, n: int, *, quiet: bool = True, plot: Path | None = None,
             max_steps: int | None = None) -> dict[str, Any]:
        """A tour of ``n`` seeded goals (:meth:`trainer.worlds.episode_draw.MazeDraw.tour`) from the maze's
        start, each given at most ``max_steps`` when set (else its geodesic limit)."""
        goals = MazeDraw(self.maze).tour(seed, n, self.maze.start[:2])
        with tqdm(total=n, disable=quiet, unit="goal", desc=f"tour {seed}", dynamic_ncols=True, leave=False) as bar:
            result = run_tour(self.policy, self.envs[0], self.maze, goals, seed=seed, task=self.task, bar=bar,
                              shortest=lambda a, b: shortest_path(self.cfg, self.world, a, b), max_steps=max_steps)
        points = result.pop("points")
        metrics = navigation(navigation_records(result["goals"], self.world))
        result = {"seed": seed, "world": self.world, **result, "spl": metrics["spl"],
                  "time_to_goal_s": metrics["time_to_goal_s"]}
        if plot is not None:
            result["plot"] = str(_plot(self.maze, points, result, plot))
        return result

    def close(self) -> None:
        try:
            self.policy.close()
        finally:
            self.bridges.close()


def evaluate_tour(bundle: Path, tour: int, *, seed: int = 1, connect: list[str] | None = None,
                  listen: list[str] | None = None, plot: Path | None = None, quiet: bool = False,
                  sim_args: tuple[str, ...] = (), serve_set: list[str] | None = None,
                  max_steps: int | None = None) -> dict[str, Any]:
    """One tour of ``tour`` seeded goals for the served ``bundle``: each goal's outcome and the counts."""
    if tour < 1:
        raise ConfigError(f"--tour must be a positive number of goals, got {tour}")
    runner = TourRunner(bundle, connect=connect, listen=listen, sim_args=sim_args, serve_set=serve_set)
    try:
        result = runner.tour(seed, tour, quiet=quiet, plot=plot, max_steps=max_steps)
    finally:
        runner.close()
    return {"bundle": str(bundle), **result}


def _plot(maze: Maze, points: list[tuple[float, float]], result: dict[str, Any], out: Path) -> Path:
    """The tour's path on the maze, each goal a star in its outcome's colour (atomically)."""
    colours = {REACHED: OUTCOME_COLOURS["goal"], COLLIDED: OUTCOME_COLOURS["collision"],
               ABORTED: OUTCOME_COLOURS["timeout"], SHORT: "tab:olive", NO_OUTCOME: "black", NOT_TRIED: "0.6"}
    starts = [tuple(points[0])] + [tuple(g["goal"]) for g in result["goals"][:-1]]
    pairs = [(s, tuple(g["goal"]), colours[g["outcome"]]) for s, g in zip(starts, result["goals"])]
    title = (f"tour of {result['tour']}: {result[REACHED]} reached, {result[COLLIDED]} collisions, "
             f"{result[ABORTED]} aborted, {result[NO_OUTCOME]} without an outcome")
    tmp = out.with_name(f".{out.stem}.partial{out.suffix}")
    draw_maze(maze, tmp, paths=[(points, "tab:blue", "path")], pairs=pairs, title=title)
    os.replace(tmp, out)
    return out
