"""Top-down pictures of a maze or any world: walls, start, targets, and the lidar beams of a pose."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from hddpg.world import OCCUPIED, UNKNOWN, World
from sim_bridge.maze import Maze


def draw_maze(maze: Maze | World, path: str | Path, *, pose: tuple[float, float, float] | None = None,
              ranges: np.ndarray | None = None, lidar_offset: float = -0.064, range_max: float = 3.5,
              trajectory: Sequence[tuple[float, float]] | None = None,
              subgoals: Sequence[tuple[float, float]] | None = None,
              paths: Sequence[tuple[Sequence[tuple[float, float]], str, str]] = (),
              pairs: Sequence[tuple[tuple[float, float], tuple[float, float], str]] = (),
              title: str | None = None) -> Path:
    """Draw ``maze`` (or any world) to a PNG at ``path``; optionally a robot pose with its lidar beams
    (counter-clockwise from the robot's front), a trajectory, subgoals, ``paths`` given as
    (points, colour, label) with one legend entry per label (e.g. evaluation episodes), and
    ``pairs`` of (start, goal, colour): each episode's own start (a dot) and goal (a star)."""
    x_min, x_max, y_min, y_max = maze.bounds if isinstance(maze, Maze) or maze.maze is not None else _known_bounds(maze)
    fig, ax = maze_figure(aspect=min(max((y_max - y_min) / max(x_max - x_min, 1e-9), 0.4), 1.6))
    draw_maze_on(ax, maze, pose=pose, ranges=ranges, lidar_offset=lidar_offset, range_max=range_max,
                 trajectory=trajectory, subgoals=subgoals, paths=paths, pairs=pairs, title=title)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return out


def maze_figure(dpi: int = 110, aspect: float = 1.0) -> tuple[Any, Any]:
    """A matplotlib figure and axes of the size maze pictures have, ``aspect`` times as high as
    wide (Agg backend, no screen)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(7, 7 * aspect if aspect >= 1 else 1.0 + 6 * aspect), dpi=dpi)


def draw_maze_on(ax: Any, maze: Maze | World, *, pose: tuple[float, float, float] | None = None,
                 ranges: np.ndarray | None = None, lidar_offset: float = -0.064, range_max: float = 3.5,
                 trajectory: Sequence[tuple[float, float]] | None = None,
                 subgoals: Sequence[tuple[float, float]] | None = None,
                 paths: Sequence[tuple[Sequence[tuple[float, float]], str, str]] = (),
                 pairs: Sequence[tuple[tuple[float, float], tuple[float, float], str]] = (),
                 title: str | None = None) -> None:
    """What :func:`draw_maze` draws, on the matplotlib axes ``ax``."""
    x_min, x_max, y_min, y_max = maze.bounds
    if isinstance(maze, World) and maze.maze is not None:
        maze = maze.maze
    if isinstance(maze, Maze):
        _draw_maze_walls(ax, maze)
    else:
        _draw_grid(ax, maze)
        x_min, x_max, y_min, y_max = _known_bounds(maze)
    if maze.start is not None:
        sx, sy, syaw = maze.start
        ax.plot(sx, sy, "o", color="tab:blue", ms=9, zorder=5, label="start")
        ax.arrow(sx, sy, 0.4 * math.cos(syaw), 0.4 * math.sin(syaw), width=0.03, color="tab:blue", zorder=5)
    for name, (tx, ty) in maze.targets.items():
        ax.plot(tx, ty, "*", color="tab:red", ms=16, zorder=5)
        ax.annotate(name, (tx, ty), xytext=(8, 6), textcoords="offset points", color="tab:red",
                    fontsize=11, weight="bold")
    if trajectory is not None and len(trajectory):
        t = np.asarray(trajectory)
        ax.plot(t[:, 0], t[:, 1], "-", color="tab:green", lw=1.8, zorder=4, label="trajectory")
    labelled: set[str] = set()
    for points, colour, label in paths:
        p = np.asarray(points)
        ax.plot(p[:, 0], p[:, 1], "-", color=colour, lw=1.0, alpha=0.6, zorder=4,
                label=None if label in labelled else label)
        labelled.add(label)
    for (sx, sy), (gx, gy), colour in pairs:
        ax.plot(sx, sy, "o", color=colour, ms=4, zorder=5)
        ax.plot(gx, gy, "*", color=colour, mec="0.2", mew=0.5, ms=10, zorder=5)
    if subgoals is not None and len(subgoals):
        g = np.asarray(subgoals)
        ax.plot(g[:, 0], g[:, 1], "x", color="tab:purple", ms=8, mew=2, zorder=6, label="subgoals")
    if pose is not None:
        x, y, yaw = pose
        ox, oy = x + lidar_offset * math.cos(yaw), y + lidar_offset * math.sin(yaw)
        if ranges is not None and len(ranges):
            angles = yaw + np.arange(len(ranges)) * (2 * math.pi / len(ranges))
            hit = np.isfinite(ranges)
            r = np.where(hit, ranges, range_max)
            for a, d, h in zip(angles, r, hit):
                ax.plot([ox, ox + d * math.cos(a)], [oy, oy + d * math.sin(a)],
                        color="orange" if h else "moccasin", lw=0.5, alpha=0.8 if h else 0.4, zorder=2)
            ax.plot(ox + r[hit] * np.cos(angles[hit]), oy + r[hit] * np.sin(angles[hit]), ".",
                    color="darkorange", ms=2.5, zorder=4)
        ax.plot(x, y, "o", color="black", ms=7, zorder=6, label="robot")
        ax.arrow(x, y, 0.3 * math.cos(yaw), 0.3 * math.sin(yaw), width=0.02, color="black", zorder=6)
    ax.set_xlim(x_min - 0.2, x_max + 0.2)
    ax.set_ylim(y_min - 0.2, y_max + 0.2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{'maze' if isinstance(maze, Maze) else 'world'} '{maze.name}'")
    ax.legend(loc="lower left", fontsize=8, framealpha=0.9)


def _draw_maze_walls(ax: Any, maze: Maze) -> None:
    """The maze's cell grid (pale) and its walls."""
    x_min, _, y_min, _ = maze.bounds
    c = maze.cell_size
    for i in range(maze.cols + 1):
        ax.axvline(x_min + i * c, color="0.92", lw=0.6, zorder=0)
    for j in range(maze.rows + 1):
        ax.axhline(y_min + j * c, color="0.92", lw=0.6, zorder=0)
    for x0, y0, x1, y1 in maze.wall_segments():
        ax.plot([x0, x1], [y0, y1], color="0.15", lw=4, solid_capstyle="projecting", zorder=3)


def _known_bounds(world: World) -> tuple[float, float, float, float]:
    """The axis-aligned box of the world's known (not unknown) cells."""
    rows, cols = np.nonzero(world.cells != UNKNOWN)
    if rows.size == 0:
        return world.bounds
    r = world.resolution
    corners = world.to_world(np.array([[cols.min(), rows.min()], [cols.max() + 1, rows.min()],
                                       [cols.min(), rows.max() + 1], [cols.max() + 1, rows.max() + 1]]) * r)
    return (float(corners[:, 0].min()), float(corners[:, 0].max()),
            float(corners[:, 1].min()), float(corners[:, 1].max()))


def _draw_grid(ax: Any, world: World) -> None:
    """The world's cells at their pose: free white, occupied black, unknown pale blue-grey (a
    scale map's values in between in greys)."""
    from matplotlib.transforms import Affine2D

    cells = world.cells.astype(np.float64)
    shade = 1.0 - np.clip(cells, 0, OCCUPIED) / OCCUPIED
    rgb = np.repeat(shade[..., None], 3, axis=2)
    rgb[cells == UNKNOWN] = (0.80, 0.83, 0.88)
    x0, y0, yaw = world.origin
    extent = (0.0, world.cols * world.resolution, 0.0, world.rows * world.resolution)
    turn = Affine2D().rotate(yaw).translate(x0, y0) + ax.transData
    ax.imshow(rgb, origin="lower", extent=extent, interpolation="nearest", transform=turn, zorder=1)
