"""Imagined high-level transitions (``hierarchy.imagined_subgoals``): subgoals the robot did not
follow, valued on the simulator's map.

The high critic learns what a subgoal is worth only where the robot tried one, and in a maze the
way to a far target often leads away from it, a direction exploration seldom tries. The simulator
knows the maze, so while training each real segment's start state also gets subgoals drawn on the
subgoal ring, stored as if the low level had driven straight to them (Sutton's Dyna with the map
as the model). Their R^h is the one :mod:`hddpg.task` pays along that straight way, step by step
at the top speed: kappa times the progress rewards toward the final goal under the training
measure (``learn.goal_distance``), and the goal bonus, terminal, where the way passes within
reach of the final goal. A proposal the line-of-sight rule blocks is stored as a blocked one is
(:class:`trainer.hierarchy.agent_parts.SubgoalTest`). The policies never see the map; the deployed
high actor is trained on real and imagined transitions alike.

Starts of real segments lie where the robot has been. ``hierarchy.imagined_anywhere`` also
imagines from points drawn over the whole world (:class:`FreePoints`), so the critic learns the
rooms a reverse curriculum has only just reached as well as those it started in.
``hierarchy.imagined_goals`` draws the goal over the maze too: a maze-wide high level then
learns toward goals no episode drove to.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hddpg.task import Measure, TaskSpec, high_bonuses, progress_rewards, weighted_low
from hddpg.sight import Sight
from hddpg.world import World
from trainer.worlds.world_source import free_space_of

CONTROL_PERIOD = 0.2
"""Simulated seconds per environment step (SPEC section 2): the imagined robot moves
``v_max * CONTROL_PERIOD`` per step."""


@dataclass(frozen=True)
class Imagined:
    """One imagined high-level transition toward a clear subgoal."""

    subgoal: tuple[float, float]
    reward: float
    end: tuple[float, float]
    goal_reached: bool


def straight_way(start: tuple[float, float], end: tuple[float, float], step: float) -> np.ndarray:
    """The points a robot driving straight from ``start`` to ``end`` at ``step`` metres per
    control step passes at each step, both ends included."""
    length = float(np.hypot(end[0] - start[0], end[1] - start[1]))
    t = np.linspace(0.0, 1.0, max(1, int(np.ceil(length / step))) + 1)[:, None]
    return np.asarray(start, np.float64) + t * (np.asarray(end, np.float64) - np.asarray(start, np.float64))


def imagine(start: tuple[float, float], subgoal: tuple[float, float], goal: tuple[float, float],
            measure: Measure, spec: TaskSpec) -> Imagined:
    """The segment from ``start`` straight to a clear ``subgoal`` toward ``goal``: its R^h under
    the extrinsic high reward, ending early (at the goal, with its bonus) where the way comes
    within the reach radius of the goal."""
    way = straight_way(start, subgoal, spec.v_max * CONTROL_PERIOD)
    near = np.hypot(way[:, 0] - goal[0], way[:, 1] - goal[1]) < spec.reach_radius
    reached = bool(near[1:].any())
    if reached:
        way = way[: int(np.argmax(near[1:])) + 2]
    left = measure(way, np.broadcast_to(np.asarray(goal, np.float64), way.shape))
    no = np.zeros(len(way) - 1, dtype=bool)
    steps = progress_rewards(left[:-1], left[1:], collided=no, arrived=no, spec=spec)
    reward = float(high_bonuses(np.bool_(False), np.bool_(reached), spec) + weighted_low(float(steps.sum()), spec))
    return Imagined(subgoal=subgoal, reward=reward, end=(float(way[-1, 0]), float(way[-1, 1])),
                    goal_reached=reached)


class FreePoints:
    """Points drawn uniformly over a world's free space where a subgoal may lie (the sight's
    clearance from the walls); off a cell maze, only in the region the robot can reach from the
    world's start (a grid world may hold closed pockets: the inside of a shelf).

    On a grid world each goal's geodesic is a field solved on first use (:mod:`trainer.worlds.grid_geodesic`),
    so imagined goals come from a seeded pool of ``goal_pool`` such points, each solved once; on a
    cell maze, whose geodesic measures any pair at once, from the free space itself."""

    def __init__(self, world: World, sight: Sight, *, goal_pool: int = 0, seed: int = 0) -> None:
        self.world, self.sight = world, sight
        space = free_space_of(world)
        self._space = space
        # a cell maze draws over all its free space, as its runs did (the paper maze's 8 closed cells too)
        self._region = space.component(world.start[:2]) if world.start is not None and world.maze is None else 0
        self.box = world.bounds if not self._region else _box(world, space.labels == self._region)
        """Where points are drawn by rejection: the maze's bounds, or the reachable region's box."""
        pool = np.random.default_rng([seed, 0x706F6F6C])
        self.goals = np.array([self.point(pool) for _ in range(goal_pool)]).reshape(-1, 2)

    def point(self, rng: np.random.Generator) -> tuple[float, float]:
        """A free point, drawn by rejection over the world's bounds."""
        x_min, x_max, y_min, y_max = self.box
        while True:
            p = (float(rng.uniform(x_min, x_max)), float(rng.uniform(y_min, y_max)))
            if not self.sight.blocked(p, p) and (not self._region or self._space.component(p) == self._region):
                return p

    def goal(self, rng: np.random.Generator) -> tuple[float, float]:
        """A goal to imagine toward: from the pool when there is one, else a free point."""
        if not len(self.goals):
            return self.point(rng)
        x, y = self.goals[int(rng.integers(len(self.goals)))]
        return float(x), float(y)


def _box(world: World, cells: np.ndarray) -> tuple[float, float, float, float]:
    """The axis-aligned box (x_min, x_max, y_min, y_max) in the world of the grid's ``cells``."""
    rows, cols = np.nonzero(cells)
    corners = np.concatenate([np.stack([cols + dc, rows + dr], axis=1) for dr in (0, 1) for dc in (0, 1)])
    p = world.to_world(corners * world.resolution)
    return float(p[:, 0].min()), float(p[:, 0].max()), float(p[:, 1].min()), float(p[:, 1].max())
