"""The benchmarks' classical reference: the shortest way on the map's inflated grid followed by pure
pursuit at the TurtleBot3 Waffle's limits, through the policy server's own safety layer; what
Nav2's planner and controller would get on the same pairs. It is no shipped policy: ``hddpg bench
worlds --bundle classical`` serves it against ``hddpg sim`` as ``hddpg serve`` serves a bundle, in a
process of its own (``python -m benches.classical``, the flags of ``hddpg serve`` but the bundle's),
from the same inputs over Zenoh: scan, odom, map, tf and goal_pose.

- The planner. For every goal the server's map worker computes the geodesic distance from each
  cell of the map's inflated free space to the goal (:meth:`policy_server.map_digest.MapDigest.
  geodesic_to`: Dijkstra on the 8-connected grid, SciPy's ``csgraph``, through
  :mod:`hddpg.grid_paths`), the search NavFn runs on Nav2's costmap. The reference plans on it, so
  it plans on the very grid the server checks goals and progress on, with no planner of its own
  to keep. The free space is inflated by :data:`INFLATION`, the Waffle's circumscribed radius
  about ``base_footprint``: anywhere on the way it may turn in place.
- The controller. Pure pursuit (Coulter 1992): the carrot is the point within :data:`LOOKAHEAD` of
  the robot nearest the goal along that field that the robot sees with :data:`SIGHT_CLEARANCES`
  (:func:`policy_server.map_guide.map_subgoal`; the goal itself once it is that near and in
  sight), or one in the middle of the corridor (:data:`ROOMY_CLEARANCE`) that is nearly as far
  along; the robot drives the arc through it at 0.26 m/s, slower where the arc's turn rate would
  pass 1.82 rad/s, and turns in place toward a carrot more than :data:`ROTATE_ABOVE` off its
  heading, as Regulated Pure Pursuit does.
- Everything else is the policy server's: :class:`policy_server.controller.NavigationController`
  (goal checks, localisation, the control period, the safety layer with its limits, collision
  monitor, e-stop and staleness, the progress checker and its recoveries, telemetry) and
  :class:`policy_server.server.PolicyServer` (the Zenoh wiring).

Neither torch nor mujoco is imported here.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Callable

import numpy as np

from hddpg import config as cfgmod
from hddpg.child import ChildCommand, ChildStartError
from hddpg.errors import ConfigError, HddpgError
from hddpg.messages import Odom
from hddpg.observation import Beams, ObservationSpec
from hddpg.task import TaskSpec, Workspace, distance, wrap_angle
from policy_server.cli import add_serving_arguments, serve
from policy_server.config import ServeConfig
from policy_server.controller import NavigationController
from policy_server.map_digest import MapDigest
from policy_server.map_guide import map_subgoal
from policy_server.subgoal_sight import GridSight

NAME = "classical"
"""What ``--bundle`` names the reference by."""
V_MAX, W_MAX = 0.26, 1.82
"""The TurtleBot3 Waffle's own limits (m/s, rad/s; SPEC section 2)."""
INFLATION = math.hypot(0.281 / 2 + 0.064, 0.306 / 2)
"""0.255 m: the Waffle footprint's farthest point from base_footprint, the inflation of the free
space the way runs through (``map.clearance``)."""
LOOKAHEAD = 0.4
"""How far ahead (m) of the robot the carrot lies along the way."""
SIGHT_CLEARANCES = (0.26, 0.2, 0.0)
"""The straight way to the carrot keeps the first of these (m) from the walls' surface that some
point of the way allows (or as far as the robot already is): the Waffle's half width, 0.153 m,
with the collision monitor's 0.04 m margin and some to spare, before less."""
ROOMY_CLEARANCE, ROOMY_SLACK = 0.35, 0.1
"""A carrot this far (m) from the walls, its way as far, is taken instead when it lies at most
``ROOMY_SLACK`` (m) farther from the goal along the way: the robot keeps to the middle of a
corridor, where it can turn in place (its rear corners 0.255 m from base_footprint, the
monitor's 0.04 m margin), wherever that costs the way next to nothing."""
ROTATE_ABOVE = 0.8
"""A carrot more than this (rad) off the heading: turn in place first."""
TURN_GAIN = 2.5
"""Turning in place: the turn rate (rad/s) per radian off the heading, up to the limit."""
TASK = TaskSpec(v_max=V_MAX, w_max=W_MAX)
"""The task as the reference drives it: the Waffle's limits, the spec's reach and collision rules."""


class ReferenceBundle:
    """What the server's controller reads of a bundle, for a policy without models: one level, no
    training record (so no trained guard and no subgoal filter), goals anywhere on the map."""

    path = Path(NAME)
    task = TASK
    workspace = Workspace(-math.inf, math.inf, -math.inf, math.inf)
    hierarchical = False
    map_view = None

    def __init__(self) -> None:
        self.obs_spec = ObservationSpec()
        self.manifest = SimpleNamespace(training=SimpleNamespace(config={}))


class PurePursuit:
    """The reference's local controller, in place of a bundle's low level: pure pursuit of the
    carrot on the map's way to the goal (module docstring)."""

    def __init__(self, way: Callable[[], tuple[MapDigest | None, np.ndarray | None]]) -> None:
        """``way()`` gives the map in force and the goal's geodesic field on it (None until they came)."""
        self.way = way
        self.carrot: tuple[float, float] | None = None
        self._sights: tuple[MapDigest, list[GridSight]] | None = None

    def reset(self) -> None:
        """A stop: nothing to forget (pure pursuit has no state)."""

    def sent(self, v: float, w: float) -> None:
        """Pure pursuit does not look at what was sent."""

    def sights(self, m: MapDigest) -> list[GridSight]:
        """Line of sight on ``m`` with :data:`ROOMY_CLEARANCE` and each of :data:`SIGHT_CLEARANCES`
        (made once per map)."""
        if self._sights is None or self._sights[0] is not m:
            self._sights = (m, [GridSight(m, c) for c in (ROOMY_CLEARANCE, *SIGHT_CLEARANCES)])
        return self._sights[1]

    def pick_carrot(self, pose: Odom, goal: tuple[float, float]) -> tuple[float, float] | None:
        """The point to pursue: the goal when it is within the lookahead and in sight, else the
        point of the way within it nearest the goal that the robot sees with the largest clearance
        any allows; None without a map and a field, or with no such point."""
        m, field_ = self.way()
        if m is None or field_ is None:
            return None
        roomy, *sights = self.sights(m)
        if distance(pose.x, pose.y, *goal) <= LOOKAHEAD and not sights[-1].blocked((pose.x, pose.y), goal):
            return goal
        for sight in sights:
            carrot = map_subgoal(m, field_, pose, LOOKAHEAD, sight)
            if carrot is not None:
                middle = map_subgoal(m, field_, pose, LOOKAHEAD, roomy)
                if middle is not None and along(m, field_, middle) <= along(m, field_, carrot) + ROOMY_SLACK:
                    return middle
                return carrot
        return None

    def command(self, beams: Beams, pose: Odom, target: tuple[float, float],
                goal: tuple[float, float]) -> tuple[float, float]:
        """(v, w) toward the carrot on the way to ``goal`` (0, 0 while there is none)."""
        self.carrot = self.pick_carrot(pose, goal)
        if self.carrot is None:
            return 0.0, 0.0
        return pursue(pose, self.carrot)


def along(m: MapDigest, field_: np.ndarray, point: tuple[float, float]) -> float:
    """The way's distance (m) from a point of the map (a carrot: a cell with a field value) to the goal."""
    cell = m.cell(*point)
    assert cell is not None, f"{point} lies off the map"
    return float(field_[cell])


def pursue(pose: Odom, carrot: tuple[float, float]) -> tuple[float, float]:
    """Pure pursuit's (v, w) from ``pose`` toward ``carrot``: the arc through it at the speed limit,
    slower where the turn rate would pass its limit; a turn in place toward a carrot more than
    :data:`ROTATE_ABOVE` off the heading (or behind)."""
    dx, dy = carrot[0] - pose.x, carrot[1] - pose.y
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    ahead, left = c * dx + s * dy, -s * dx + c * dy
    off = wrap_angle(math.atan2(left, ahead))
    if abs(off) > ROTATE_ABOVE:
        return 0.0, max(-W_MAX, min(W_MAX, TURN_GAIN * off))
    d2 = ahead * ahead + left * left
    if d2 < 1e-12:
        return 0.0, 0.0
    curvature = 2.0 * left / d2
    v = V_MAX if abs(curvature) * V_MAX <= W_MAX else W_MAX / abs(curvature)
    return v, v * curvature


class ClassicalController(NavigationController):
    """The policy server's controller with the classical reference in place of a bundle's policies:
    the map's way and pure pursuit; it waits for the map before it drives."""

    def __init__(self, config: ServeConfig | None = None, goal: tuple[float, float] | None = None) -> None:
        config = config or reference_config()
        super().__init__(ReferenceBundle(), config, goal)  # type: ignore[arg-type]
        self.local = PurePursuit(lambda: (self.map, self.goal_field))  # type: ignore[assignment]

    @property
    def needs_map(self) -> bool:
        """The reference plans on the map: it stands still until one has come."""
        return True

    def map_users(self) -> str:
        return "the classical reference's planner"

    @property
    def subgoal(self) -> tuple[float, float] | None:
        """The carrot pursued (shown and published as the subgoal)."""
        return self.local.carrot  # type: ignore[attr-defined]


def reference_config(overrides: list[str] | None = None, files: list[str] | None = None) -> ServeConfig:
    """The serve config of the reference: the server's defaults with the free space inflated by
    :data:`INFLATION` (``map.clearance``), then ``files`` and ``overrides``."""
    return cfgmod.load(ServeConfig, list(files or []), [f"map.clearance={INFLATION:.4f}", *(overrides or [])])


class ClassicalProcess(ChildCommand):
    """``python -m benches.classical --json`` connected to ``connect``: the reference in a process of
    its own, as :class:`policy_server.process.ServerProcess` runs a bundle."""

    error = ChildStartError

    def __init__(self, *, namespace: str = "", connect: list[str] | tuple[str, ...] = (),
                 extra_args: tuple[str, ...] = (), log_path: str | Path | None = None) -> None:
        self.namespace = namespace
        endpoints = [a for e in connect for a in ("--connect", e)]
        super().__init__(["--namespace", namespace, "--json", *endpoints, *extra_args], log_path=log_path,
                         module=__name__)


def launch(namespace: str, endpoints: list[str], extra: tuple[str, ...], log: Path) -> ClassicalProcess:
    """The reference's server for a served evaluation (:data:`trainer.evaluation.served_policy.Launcher`)."""
    return ClassicalProcess(namespace=namespace, connect=endpoints, extra_args=extra, log_path=log)


def main(argv: list[str] | None = None) -> int:
    """Serve the reference on a feed, with the flags of ``hddpg serve`` but the bundle's."""
    import logging

    parser = argparse.ArgumentParser(prog="python -m benches.classical", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_serving_arguments(parser)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="classical: %(message)s", stream=sys.stderr)
    try:
        config = reference_config(args.set, args.config)
        if args.localize:
            config.localize.mode = args.localize
        try:
            controller = ClassicalController(config, goal=args.goal)
        except ValueError as err:
            raise ConfigError(f"--goal: {err}") from None
        return serve(controller, args, {"policy": NAME})
    except HddpgError as err:
        print(f"classical: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
