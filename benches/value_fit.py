"""Can the high critic's network hold the maze's value? (``hddpg bench value-fit``)

The high level's value of a position is, near enough, minus its distance to the goal along the
maze (the geodesic reward pays exactly that). Two points 1 m apart across a wall may be 13 cells
apart by the maze, so the value is sharp where the walls are. This fits the high networks' shape
(2 x 250 ReLU) by regression to the geodesic distance (:mod:`trainer.worlds.geodesic`), on the raw
coordinates (the paper) and on their Fourier features (``hierarchy.position_features``), with the
same samples and steps, and reports the fit's error and whether greedy 0.75 m moves downhill on
the fitted value, never through a wall, route the robot to the goal: from the maze's start to each
scenario's target, from random starts to each target, and over random start/goal pairs (the
exact distance, as a check of the routing test itself, routes them all on the paper maze).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from hddpg.jsonout import emit
from sim_bridge.maze import load_maze

MOVE = 0.75
"""Length of a greedy move (m): the middle of the subgoal ring 0.5-1 m."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench value-fit``."""
    parser.add_argument("--maze", default="paper", help="maze name or file (default: paper)")
    parser.add_argument("--frequencies", type=int, default=8, help="Fourier frequencies per coordinate (default 8)")
    parser.add_argument("--steps", type=int, default=6000,
                        help="Adam steps per fixed-target fit (pairs get three times as many; default 6000)")
    parser.add_argument("--starts", type=int, default=50, help="random starts per target, and random pairs x 2")
    parser.add_argument("--seed", type=int, default=0, help="seed of the samples and the networks")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


class _Problem:
    """Samples of the maze's free space and the geodesic distances between them."""

    def __init__(self, maze_name: str, seed: int) -> None:
        from trainer.worlds.geodesic import MazeGeodesic

        self.maze = load_maze(maze_name)
        self.geodesic = MazeGeodesic(self.maze)
        reach = self.maze.bfs(self.maze.cell_of(*self.maze.start[:2]))
        self.cells = np.array([(i, j) for i, j in zip(*np.nonzero(reach >= 0))], dtype=np.float64)
        self.rng = np.random.default_rng(seed)
        x_min, x_max, y_min, y_max = self.maze.bounds
        self.workspace = [x_min, x_max, y_min, y_max]

    def points(self, n: int) -> np.ndarray:
        """``n`` points of free cells, at least 0.15 m inside them."""
        cells = self.cells[self.rng.integers(len(self.cells), size=n)]
        origin = np.array(self.maze.origin, dtype=np.float64)
        return origin + (cells + self.rng.uniform(0.15, 0.85, size=(n, 2))) * self.maze.cell_size

    def greedy_reaches(self, value: Any, start: np.ndarray, goal: np.ndarray, moves: int = 60) -> bool:
        """Whether moves of :data:`MOVE` to the lowest fitted distance get within 0.5 m of ``goal``."""
        p = np.asarray(start, dtype=np.float64)
        angles = np.linspace(0.0, 2 * math.pi, 24, endpoint=False)
        ring = MOVE * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        for _ in range(moves):
            if math.dist(p, goal) < 0.5:
                return True
            options = [q for q in p + ring if self.maze.inside(*q) and not self.maze.crosses_wall(tuple(p), tuple(q))]
            p = min(options, key=lambda q: value(q[None], goal[None])[0])
        return False


def _fit(problem: _Problem, frequencies: int, steps: int, target: np.ndarray | None, seed: int) -> Any:
    """A 2 x 250 ReLU network fitted to the geodesic distance; returns ``value(points, goals)``."""
    import torch

    from trainer.learning.networks import PositionFeatures, mlp

    torch.manual_seed(seed)
    features = PositionFeatures(4, problem.workspace, frequencies)
    net = mlp(features.out_dim, 1)
    optimiser = torch.optim.Adam(net.parameters(), lr=1e-3)
    n = 20_000 if target is not None else 100_000
    points = problem.points(n)
    goals = np.tile(target, (n, 1)) if target is not None else problem.points(n)
    inputs = features(torch.as_tensor(np.concatenate([points, goals], axis=1), dtype=torch.float32))
    wanted = torch.as_tensor(problem.geodesic(points, goals), dtype=torch.float32)
    for _ in range(steps):
        rows = torch.randint(0, n, (256,))
        loss = ((net(inputs[rows]).squeeze(-1) - wanted[rows]) ** 2).mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()

    def value(p: np.ndarray, g: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = torch.as_tensor(np.concatenate([p, g], axis=1), dtype=torch.float32)
            return net(features(x)).squeeze(-1).numpy()
    return value


def _errors(problem: _Problem, value: Any, target: np.ndarray | None) -> dict[str, float]:
    points = problem.points(4000)
    goals = np.tile(target, (4000, 1)) if target is not None else problem.points(4000)
    error = np.abs(value(points, goals) - problem.geodesic(points, goals))
    return {"mae_m": round(float(error.mean()), 3), "p95_m": round(float(np.quantile(error, 0.95)), 3)}


def _routed(problem: _Problem, value: Any, target: np.ndarray | None, starts: int) -> float:
    """The share of ``starts`` random starts that greedy moves on ``value`` route to ``target``,
    or (``target`` None) of ``2 * starts`` random start/goal pairs."""
    if target is not None:
        return float(np.mean([problem.greedy_reaches(value, s, target) for s in problem.points(starts)]))
    pairs = zip(problem.points(2 * starts), problem.points(2 * starts))
    return float(np.mean([problem.greedy_reaches(value, s, g) for s, g in pairs]))


def measure(maze: str, frequencies: int, steps: int, starts: int, seed: int) -> dict[str, Any]:
    """Every fit, for the raw input and the Fourier features, on the same samples."""
    import torch
    from tqdm import tqdm

    torch.set_num_threads(1)
    probe = _Problem(maze, seed)
    targets = {probe.maze.scenarios[k].target: np.array(probe.maze.scenario_goal(k))
               for k in sorted(probe.maze.scenarios)}
    start = np.array(probe.maze.start[:2])
    rows: dict[str, dict[str, Any]] = {}
    jobs = [(name, k) for name in targets for k in (0, frequencies)] + [("pairs", k) for k in (0, frequencies)]
    for name, k in tqdm(jobs, desc="value-fit", unit="fit", dynamic_ncols=True):
        problem = _Problem(maze, seed)  # the same samples for both inputs
        target = targets.get(name)
        value = _fit(problem, k, steps * (1 if target is not None else 3), target, seed)
        row: dict[str, Any] = _errors(problem, value, target)
        if target is not None:
            row["from_start"] = problem.greedy_reaches(value, start, target)
            row["from_random_starts"] = _routed(problem, value, target, starts)
        else:
            row["pairs_routed"] = _routed(problem, value, None, starts)
            row["from_start"] = {t: problem.greedy_reaches(value, start, g) for t, g in targets.items()}
        rows.setdefault(name, {})["fourier" if k else "raw"] = row
    exact = _Problem(maze, seed)  # the routing test itself, on the exact distance
    for name, row in rows.items():
        row["mae_ratio_raw_over_fourier"] = round(row["raw"]["mae_m"] / max(row["fourier"]["mae_m"], 1e-9), 2)
        row["exact_routed"] = _routed(exact, exact.geodesic, targets.get(name), starts)
    return {"maze": maze, "frequencies": frequencies, "steps": steps, "fits": rows}


def run(args: argparse.Namespace) -> int:
    result = measure(args.maze, args.frequencies, args.steps, args.starts, args.seed)
    if args.json:
        emit(result, True)
        return 0
    print(f"geodesic value fits on maze '{result['maze']}' (2 x 250 ReLU, {result['steps']} steps per target)")
    print(f"{'goal':<6} {'input':<8} {'MAE m':>6} {'p95 m':>6}  greedy routing")
    for name, row in result["fits"].items():
        for kind in ("raw", "fourier"):
            r = row[kind]
            routed = (f"pairs {r['pairs_routed']:.2f}, from the start: {r['from_start']}" if name == "pairs"
                      else f"from the start {'yes' if r['from_start'] else 'no'}, "
                           f"random starts {r['from_random_starts']:.2f}")
            print(f"{name:<6} {kind:<8} {r['mae_m']:>6.2f} {r['p95_m']:>6.2f}  {routed}")
        print(f"{'':<6} MAE raw / fourier = {row['mae_ratio_raw_over_fourier']:.2f}; "
              f"the exact distance routes {row['exact_routed']:.2f} of the same kind of starts")
    return 0
