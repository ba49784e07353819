"""Goal after goal on one running server (``hddpg evaluate --bundle B --tour N``): the sim is reset
once, at the maze's start and without a goal of its own (the episode ends only on a collision or
the tour's time-out); the served bundle gets the first goal on ``goal_pose``, and each time the
robot comes within the reach radius l_b of the current goal (the sim's pose), the next one, from
where it stands. A goal not reached within ``steps_per_goal`` steps is a time-out and the next
goal is sent; a collision ends the tour.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hddpg.errors import ConfigError
from hddpg.task import TaskSpec, distance
from sim_bridge.maze import Maze, load_maze
from sim_bridge.render import draw_maze
from trainer.bridges import Bridges
from trainer.env import COLLISION, MazeNavEnv
from trainer.episode_draw import MazeDraw
from trainer.evaluate import bundle_config, served_overrides
from trainer.plot import OUTCOME_COLOURS
from trainer.runner import make_envs
from trainer.served_policy import ServedPolicy

REACHED, TIMED_OUT, COLLIDED, NOT_TRIED = "reached", "timeout", "collision", "not_tried"


def run_tour(policy: ServedPolicy, env: MazeNavEnv, goals: list[tuple[float, float]], *, seed: int,
             steps_per_goal: int, task: TaskSpec, bar: tqdm) -> dict[str, Any]:
    """Drive the tour of ``goals``; its outcome per goal, the path and the counts."""
    env.goal = goals[0]
    frame = env.reset_frame(seed=seed, options={"goal": None, "max_steps": steps_per_goal * len(goals)})
    policy.start(0, frame)
    outcomes: list[dict[str, Any]] = []
    points, steps, ended = [(frame.odom.x, frame.odom.y)], 0, False
    while len(outcomes) < len(goals) and not ended:
        step = env.receive_step()
        steps += 1
        odom = step.frame.odom
        points.append((odom.x, odom.y))
        goal = goals[len(outcomes)]
        if step.frame.event == COLLISION:
            outcome, ended = COLLIDED, True
        elif distance(odom.x, odom.y, *goal) < task.reach_radius:
            outcome = REACHED
        elif steps >= steps_per_goal or step.truncated:
            outcome, ended = TIMED_OUT, step.truncated
        else:
            continue
        outcomes.append({"goal": list(goal), "outcome": outcome, "steps": steps})
        bar.update(1)
        steps = 0
        if len(outcomes) < len(goals) and not ended:
            env.goal = goals[len(outcomes)]
            policy.send_goal(0, env.goal)
    outcomes += [{"goal": list(g), "outcome": NOT_TRIED, "steps": 0} for g in goals[len(outcomes):]]
    counts = {k: sum(o["outcome"] == k for o in outcomes) for k in (REACHED, COLLIDED, TIMED_OUT, NOT_TRIED)}
    path = sum(math.dist(a, b) for a, b in zip(points, points[1:]))
    return {"tour": len(goals), **counts, "goals": outcomes, "path_length": round(path, 3), "points": points}


def evaluate_tour(bundle: Path, tour: int, *, seed: int = 1, steps_per_goal: int = 1000,
                  connect: list[str] | None = None, listen: list[str] | None = None, plot: Path | None = None,
                  quiet: bool = False, sim_args: tuple[str, ...] = (),
                  serve_set: list[str] | None = None) -> dict[str, Any]:
    """A tour of ``tour`` seeded goals (:meth:`trainer.episode_draw.MazeDraw.tour`) from the maze's
    start for the served ``bundle``; reached, collisions, time-outs and each goal's outcome."""
    if tour < 1:
        raise ConfigError(f"--tour must be a positive number of goals, got {tour}")
    serve_args = served_overrides(serve_set, bundle)
    cfg = bundle_config(bundle)
    cfg.run.anywhere, cfg.realism.randomize = False, False
    maze = load_maze(cfg.bridge.maze)
    goals = MazeDraw(maze).tour(seed, tour, maze.start[:2])
    bridges = Bridges(cfg, n_envs=1, connect=connect or [], listen=listen or [], sim_args=sim_args)
    try:
        envs = make_envs(cfg, bridges.open(), jitter=(cfg.eval.jitter_xy, cfg.eval.jitter_yaw), max_steps=None)
        endpoints = [bridges.proc.endpoint] if bridges.proc else (bridges.connect or bridges.listen)
        policy = ServedPolicy(bundle, bridges.session, envs, endpoints,  # type: ignore[arg-type]
                              serve_set=serve_args)
        try:
            with tqdm(total=tour, disable=quiet, unit="goal", desc="tour", dynamic_ncols=True) as bar:
                result = run_tour(policy, envs[0], goals, seed=seed, steps_per_goal=steps_per_goal,  # type: ignore[arg-type]
                                  task=cfg.task_spec(), bar=bar)
        finally:
            policy.close()
    finally:
        bridges.close()
    points = result.pop("points")
    result = {"bundle": str(bundle), "seed": seed, "steps_per_goal": steps_per_goal, **result}
    if plot is not None:
        result["plot"] = str(_plot(maze, points, result, plot))
    return result


def _plot(maze: Maze, points: list[tuple[float, float]], result: dict[str, Any], out: Path) -> Path:
    """The tour's path on the maze, each goal a star in its outcome's colour (atomically)."""
    colours = {REACHED: OUTCOME_COLOURS["goal"], COLLIDED: OUTCOME_COLOURS["collision"],
               TIMED_OUT: OUTCOME_COLOURS["timeout"], NOT_TRIED: "0.6"}
    starts = [tuple(points[0])] + [tuple(g["goal"]) for g in result["goals"][:-1]]
    pairs = [(s, tuple(g["goal"]), colours[g["outcome"]]) for s, g in zip(starts, result["goals"])]
    title = (f"tour of {result['tour']}: {result[REACHED]} reached, {result[COLLIDED]} collisions, "
             f"{result[TIMED_OUT]} time-outs")
    tmp = out.with_name(f".{out.stem}.partial{out.suffix}")
    draw_maze(maze, tmp, paths=[(points, "tab:blue", "path")], pairs=pairs, title=title)
    os.replace(tmp, out)
    return out
