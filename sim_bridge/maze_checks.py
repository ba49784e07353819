"""Structural checks of a maze against the constraints of SPEC section 2.

``hddpg sim --maze FILE --check`` prints them; the test suite runs them on the shipped mazes.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from sim_bridge.maze import Maze


@dataclass(frozen=True)
class Check:
    """One named constraint, whether it holds, and the figures behind the verdict."""

    name: str
    ok: bool
    detail: str


def _segments_intersect(p: tuple[float, float], q: tuple[float, float],
                        a: tuple[float, float], b: tuple[float, float]) -> bool:
    def cross(o: tuple[float, float], u: tuple[float, float], w: tuple[float, float]) -> float:
        return (u[0] - o[0]) * (w[1] - o[1]) - (u[1] - o[1]) * (w[0] - o[0])

    d1, d2 = cross(a, b, p), cross(a, b, q)
    d3, d4 = cross(p, q, a), cross(p, q, b)
    return (d1 * d2 <= 0) and (d3 * d4 <= 0) and not (d1 == d2 == 0)


def straight_line_blocked(maze: Maze, target: tuple[float, float]) -> bool:
    """True when the straight segment from the start to ``target`` crosses a wall."""
    start = maze.start[:2]
    return any(_segments_intersect(start, target, (s[0], s[1]), (s[2], s[3]))
               for s in maze.wall_segments())


def _open_block(maze: Maze, i: int, j: int) -> bool:
    """True when the 2 x 2 block with lower-left cell (i, j) has no inner wall."""
    return not (maze.v_walls[j, i + 1] or maze.v_walls[j + 1, i + 1]
                or maze.h_walls[j + 1, i] or maze.h_walls[j + 1, i + 1])


def rooms(maze: Maze) -> list[set[tuple[int, int]]]:
    """Open areas: connected unions of wall-free 2 x 2 blocks of cells."""
    in_room = np.zeros((maze.cols, maze.rows), dtype=bool)
    for i in range(maze.cols - 1):
        for j in range(maze.rows - 1):
            if _open_block(maze, i, j):
                in_room[i:i + 2, j:j + 2] = True
    seen: set[tuple[int, int]] = set()
    found = []
    for cell in zip(*np.nonzero(in_room)):
        cell = (int(cell[0]), int(cell[1]))
        if cell in seen:
            continue
        room, queue = {cell}, deque([cell])
        while queue:
            for nb in maze.open_neighbours(*queue.popleft()):
                if in_room[nb] and nb not in room:
                    room.add(nb)
                    queue.append(nb)
        seen |= room
        found.append(room)
    return found


def corridor_links(maze: Maze, found: list[set[tuple[int, int]]]) -> set[tuple[int, int]]:
    """Pairs of rooms (by index) joined through 1-cell-wide corridor cells (cells in no room)."""
    owner = {cell: k for k, room in enumerate(found) for cell in room}
    links: set[tuple[int, int]] = set()
    for k, room in enumerate(found):
        frontier = deque(nb for cell in room for nb in maze.open_neighbours(*cell) if nb not in owner)
        seen = set(frontier)
        while frontier:
            cell = frontier.popleft()
            for nb in maze.open_neighbours(*cell):
                if nb in owner and owner[nb] != k:
                    links.add((min(k, owner[nb]), max(k, owner[nb])))
                elif nb not in owner and nb not in seen:
                    seen.add(nb)
                    frontier.append(nb)
    return links


def paper_constraints(maze: Maze, targets: tuple[str, ...] = ("S1", "S2", "S3"),
                      min_last_path: int = 14) -> list[Check]:
    """Every constraint SPEC section 2 puts on the ``paper`` maze, as named checks."""
    checks = []
    missing = [t for t in targets if t not in maze.targets]
    if missing:
        return [Check("targets present", False, f"missing targets: {', '.join(missing)}")]
    start_cell = maze.cell_of(*maze.start[:2])
    dist = maze.bfs(start_cell)
    lengths = [int(dist[maze.cell_of(*maze.targets[t])]) for t in targets]
    checks.append(Check("every target reachable", all(n > 0 for n in lengths),
                        ", ".join(f"{t}: {n}" for t, n in zip(targets, lengths))))
    for t in targets:
        checks.append(Check(f"straight line start-{t} crosses a wall",
                            straight_line_blocked(maze, maze.targets[t]), f"target {maze.targets[t]}"))
    checks.append(Check("BFS path lengths strictly grow", all(a < b for a, b in zip(lengths, lengths[1:])),
                        " < ".join(str(n) for n in lengths)))
    checks.append(Check(f"last target at least {min_last_path} cells", lengths[-1] >= min_last_path,
                        f"{targets[-1]}: {lengths[-1]} cells"))
    found = rooms(maze)
    links = corridor_links(maze, found)
    linked = _connected(len(found), links)
    checks.append(Check("at least three rooms of 2 x 2 cells or more", len(found) >= 3,
                        f"{len(found)} rooms of sizes {sorted(len(r) for r in found)}"))
    checks.append(Check("rooms joined by 1-cell corridors", len(found) >= 3 and linked,
                        f"corridor links between rooms: {sorted(links)}"))
    for t in targets:
        cell = maze.cell_of(*maze.targets[t])
        center = maze.cell_center(*cell)
        checks.append(Check(f"{t} at a cell centre", np.allclose(center, maze.targets[t]),
                            f"{maze.targets[t]} in cell {cell}"))
    return checks


def _connected(n: int, links: set[tuple[int, int]]) -> bool:
    if n == 0:
        return False
    seen, stack = {0}, [0]
    while stack:
        k = stack.pop()
        for a, b in links:
            for u, w in ((a, b), (b, a)):
                if u == k and w not in seen:
                    seen.add(w)
                    stack.append(w)
    return len(seen) == n
