"""An animated GIF of one episode on the maze, drawn with the maze renderer of
:mod:`sim_bridge.render`: the robot (position and heading) moving along its path, the path so
far, the subgoal the high level holds at each step and the ones it chose before.

Written with matplotlib's animation module and its Pillow writer (Pillow ships with matplotlib).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from hddpg.overwrite import atomic_output
from hddpg.world import World
from sim_bridge.maze import Maze
from sim_bridge.render import draw_maze_on, maze_figure

MAX_FRAMES = 100
"""Longer episodes are shown every k-th step, so a GIF stays small and quick to write."""
GIF_DPI = 72
"""A 504 x 504 pixel GIF."""


def animate_episode(maze: Maze | World, points: Sequence[tuple[float, float]], yaws: Sequence[float], out: Path, *,
                    subgoals: Sequence[tuple[float, float] | None] = (), title: str = "", fps: int = 8) -> Path:
    """Write the episode whose robot was at ``points[k]`` with heading ``yaws[k]`` after step k
    (``subgoals[k]``: the subgoal of step k, None without one) as a GIF at ``out``, atomically."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    if len(points) != len(yaws) or not len(points):
        raise ValueError(f"an episode needs as many yaws as points (at least one), got {len(points)} "
                         f"points and {len(yaws)} yaws")
    p, yaw = np.asarray(points, dtype=float), np.asarray(yaws, dtype=float)
    fig, ax = maze_figure(GIF_DPI)
    draw_maze_on(ax, maze, title=title)
    path_line, = ax.plot([], [], "-", color="tab:green", lw=1.8, zorder=4, label="path")
    chosen, = ax.plot([], [], "x", color="tab:purple", ms=7, mew=1.5, alpha=0.5, zorder=5, label="subgoals chosen")
    current, = ax.plot([], [], "o", color="tab:purple", ms=11, mfc="none", mew=2.5, zorder=6, label="subgoal")
    robot, = ax.plot([], [], "o", color="black", ms=8, zorder=7, label="robot")
    heading = ax.quiver([p[0, 0]], [p[0, 1]], [0.0], [0.0], color="black", scale=1, scale_units="xy",
                        angles="xy", width=0.006, zorder=7)
    step_text = ax.text(0.98, 0.02, "", transform=ax.transAxes, ha="right", va="bottom", fontsize=10)
    ax.legend(loc="lower left", fontsize=8, framealpha=0.9)
    stride = max(1, math.ceil(len(p) / MAX_FRAMES))
    frames = list(range(0, len(p), stride))
    if frames[-1] != len(p) - 1:
        frames.append(len(p) - 1)

    def draw(k: int) -> list[Any]:
        path_line.set_data(p[: k + 1, 0], p[: k + 1, 1])
        robot.set_data([p[k, 0]], [p[k, 1]])
        heading.set_offsets([p[k]])
        heading.set_UVC([0.35 * math.cos(yaw[k])], [0.35 * math.sin(yaw[k])])
        held = subgoals[min(k, len(subgoals) - 1)] if len(subgoals) else None
        seen = distinct(subgoals[: k + 1])
        chosen.set_data([g[0] for g in seen], [g[1] for g in seen])
        current.set_data(([held[0]], [held[1]]) if held else ([], []))
        step_text.set_text(f"step {k}")
        return [path_line, robot, heading, chosen, current, step_text]

    fig.tight_layout()
    with atomic_output(Path(out)) as tmp:
        FuncAnimation(fig, draw, frames=frames, blit=False).save(str(tmp), writer=PillowWriter(fps=fps))
    import matplotlib.pyplot as plt

    plt.close(fig)
    return Path(out)


def distinct(subgoals: Sequence[tuple[float, float] | None]) -> list[tuple[float, float]]:
    """The subgoals in the order they were chosen: consecutive repeats and None dropped."""
    out: list[tuple[float, float]] = []
    for g in subgoals:
        if g is not None and (not out or tuple(g) != out[-1]):
            out.append((float(g[0]), float(g[1])))
    return out
