"""The navigation controller: messages in, velocity commands out, in the parts a Nav2 user knows.

Transport-free, so the Zenoh server, the offline evaluator and the tests drive the same code:
each ``on_*`` method takes a raw CDR payload and the time it arrived. The parts:

- frames (:mod:`policy_server.frames`): map -> odom from the robot's tf, the server's localiser
  (:mod:`policy_server.localizer`) or tf_static; goals in ``map`` or ``odom``;
- the map (:mod:`policy_server.map_digest`): bounded, digested off the safety path by the
  server, checked against the scans; goals checked against it;
- subgoal planner (:mod:`policy_server.planner`): the high level and the subgoal filter;
- local controller (:mod:`policy_server.local_controller`): the low level;
- control clock (:mod:`policy_server.control_clock`): one policy step per trained period;
- safety (:mod:`policy_server.safety`): limits, the trained guard, the collision monitor,
  e-stop and staleness, with the odometry filter (:mod:`policy_server.odometry_filter`);
- recovery (:mod:`policy_server.recovery`): progress checker, recoveries, abort;
- telemetry (:mod:`policy_server.telemetry`): goal outcomes and diagnostics.

States: ``waiting`` (no scan and odometry yet), ``no_goal`` (still, waiting for a goal),
``running``, ``recovering``, ``goal_reached``, ``aborted``, ``estop``, ``stale``,
``reacquiring`` (odometry jumped), ``no_map`` (a map is needed and has not come),
``planning`` (a map-aware high level waits for the goal's geodesic field), ``map_mismatch`` (the
scans disagree with the map). Every state but running and recovering
commands zero.

Replies. The controller answers a scan with at most one command and sends none of its own
accord but the e-stop's, so a lockstep sim (one step per command) and the server pass one step
back and forth, and a served run repeats to the step. While it waits for an input (``no_goal``,
``planning``, ``no_map``) it *holds*: a few stops (:data:`HOLD_STOPS`), then no answer; the
robot stands still and a lockstep sim waits. Once the input has come (the goal, its geodesic field, the map)
:meth:`NavigationController.release` sends one stop that wakes the sim, and the policy acts on
the scan after it. A goal reached or aborted is answered with stops, so that an evaluation's
episode runs on to the sim's own end. ``policy/cancel`` ends the goal
(:meth:`NavigationController.cancel_goal`). A served evaluation cancels each episode's goal and
waits until the server holds before it resets the sim, and again until the server holds on the
reset's scan before it sends the next goal (:mod:`trainer.evaluation.served_policy`).
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from hddpg.errors import DecodeError
from hddpg.guard import Guard, trained_guard
from hddpg.messages import (GOAL_ABORTED, GOAL_CANCELED, GOAL_SUCCEEDED, Odom, Scan, decode_goal,
                            decode_odom, decode_scan)
from hddpg.map_view import high_state
from hddpg.observation import Beams, ScanError, min_valid_range, pick_beams
from hddpg.sight import surface_clearance
from hddpg.task import Workspace, distance
from policy_server.bundle import Bundle
from policy_server.config import GuardConfig, ServeConfig, SightConfig
from policy_server.control_clock import ControlClock
from policy_server.frames import MapOdomSources, Pose2, point_to_map, to_map
from policy_server.flat_score import FlatScore
from policy_server.goal_check import check_goal
from policy_server.local_controller import LocalController
from policy_server.localizer import MapLocalizer
from hddpg.low_frame import LowFrame
from policy_server.map_digest import MapDigest, MapRefused, digest
from policy_server.map_fit import MapAgreement
from policy_server.map_guide import geodesic_left, map_subgoal
from policy_server.odometry_filter import FilterLimits, OdometryFilter, Verdict, finite
from policy_server.planner import SubgoalPlanner
from policy_server.recovery_supervisor import RecoverySupervisor
from policy_server.safety import SafetyLayer
from policy_server.subgoal_sight import GridSight
from policy_server.telemetry import GoalBook, controller_status

(WAITING, RUNNING, RECOVERING, STALE, ESTOP, GOAL_REACHED, NO_GOAL, REACQUIRING, NO_MAP, PLANNING, MAP_MISMATCH,
 ABORTED) = ("waiting", "running", "recovering", "stale", "estop", "goal_reached", "no_goal", "reacquiring",
             "no_map", "planning", "map_mismatch", "aborted")
REASONS = {NO_GOAL: "waiting for a goal on goal_pose", STALE: "no fresh scan or odometry",
           ESTOP: "emergency stop latched: publish false on policy/estop to clear",
           REACQUIRING: "odometry jumped: stopped until it is consistent again",
           NO_MAP: "waiting for the map", PLANNING: "waiting for the goal's geodesic field on the map",
           MAP_MISMATCH: "the scans disagree with the map: stopped"}

HOLD_STOPS = 3
"""Stops in a row before the server holds: one lost on the way must not leave a robot driving."""

STILL_V, STILL_W = 0.01, 0.05
"""A command below both (m/s, rad/s) moves the robot too little to count as motion."""


@dataclass(frozen=True)
class Command:
    """A velocity command and why it was chosen."""

    v: float
    w: float
    reason: str
    subgoal: tuple[float, float] | None = None
    high_ran: bool = False


class NavigationController:
    """Runs a bundle's policies on a TurtleBot's scan and odometry, safely."""

    def __init__(self, bundle: Bundle, config: ServeConfig | None = None,
                 goal: tuple[float, float] | None = None) -> None:
        self.bundle = bundle
        self.config = c = config or ServeConfig()
        self.spec = bundle.obs_spec
        self.task = bundle.task
        self.workspace = Workspace(*c.workspace) if c.workspace else bundle.workspace
        self.arrival_radius = max(self.task.reach_radius - c.arrival_margin, 0.0)
        self.odometry = OdometryFilter(FilterLimits(spike_speed=c.spike_speed, spike_rate=c.spike_rate,
                                                    max_gap=c.odom_max_gap, confirm=c.odom_confirm))
        self.safety = SafetyLayer(c, self.task, served_guard(bundle, c.guard))
        self.planner = SubgoalPlanner(bundle, self.workspace, trained_snap(bundle))
        self.local = LocalController(bundle, LowFrame(c.low_frame_span))
        self.clock = ControlClock(c.control_period)
        self.recovery = RecoverySupervisor(c, self.task, self.planner, self.safety.monitor, self.arrival_radius,
                                           self._map_subgoal)
        self.progress, self.recoveries = self.recovery.progress, self.recovery.recoveries
        self.frames = MapOdomSources()
        self.goals = GoalBook()
        self.sight_on = subgoal_filter_on(bundle, c.sight.mode)
        self.sight_clearance = served_sight_clearance(bundle, c.sight)
        self.map: MapDigest | None = None
        self.localizer: MapLocalizer | None = None
        self.sight: GridSight | None = None
        self.agreement: MapAgreement | None = None
        self.goal_field: np.ndarray | None = None
        self.request_goal_field: Callable[[int, MapDigest, float, float], None] = self._goal_field_in_place
        self._now = 0.0
        self.reacquisitions = 0
        self.last_reacquisition: dict[str, Any] | None = None
        self._jump_at: float | None = None
        self.dropped: Counter[str] = Counter()
        self.filled = Counter({"missing_beams": 0, "gap_beams": 0})
        self.goal: tuple[float, float] | None = None  # in the map frame
        self.odom: Odom | None = None
        self.pose: Odom | None = None  # the map-frame pose of the last scan
        self.held = (0.0, 0.0)
        self.state = WAITING
        self.reason = "waiting for the first scan and odometry"
        self.arrived = False
        self.scans = 0
        self.steps = 0
        self.min_range = math.inf
        self.latencies: deque[float] = deque(maxlen=c.latency_window)
        self.last_refusal = ""
        self.flat = FlatScore(self.task)
        self.first_scan_stamp: int | None = None
        self.last_scan_stamp: int | None = None
        self.lidar_collisions = 0
        self._in_collision = False
        self.stops = 0          # stops sent since the last command that moves (a hold stops HOLD_STOPS times first)
        self.holding = False    # the newest scan went unanswered on purpose (see Replies above)
        self.cancels = 0
        self.repeated_scans = 0  # scans taken again under the held scan's stamp (a lockstep sim's resets)
        if goal is not None:
            ok, reason = self.set_goal(*goal, frame="odom")
            if not ok:
                raise ValueError(reason)

    # ------------------------------------------------------------------ compatibility views
    @property
    def subgoal(self) -> tuple[float, float] | None:
        return self.planner.subgoal

    @property
    def high_runs(self) -> int:
        return self.planner.high_runs

    @property
    def estop(self) -> bool:
        return self.safety.estop

    @property
    def score(self) -> float:
        return self.flat.score

    @property
    def scored_steps(self) -> int:
        return self.flat.steps

    # ------------------------------------------------------------------ frames
    def map_odom(self, now: float | None = None) -> tuple[Pose2 | None, str]:
        """The map -> odom in force and where it comes from ('tf', 'localizer', 'tf_static', 'none')."""
        if self.frames.robot_localises(self._now if now is None else now):
            return self.frames.external, "tf"
        if self.localizer is not None:
            x, y, yaw = (float(v) for v in self.localizer.correction)
            return (x, y, yaw), "localizer"
        if self.frames.static is not None:
            return self.frames.static, "tf_static"
        return None, "none"

    @property
    def localizing(self) -> bool:
        """Whether the server's own localiser corrects the odometry (and publishes map -> odom)."""
        return self.localizer is not None and not self.frames.robot_localises(self._now)

    def on_tf_payload(self, payload: bytes, now: float, *, static: bool = False) -> None:
        """A TFMessage from ``tf`` or ``tf_static``: its map -> odom, if any."""
        self.frames.on_tf(payload, now, static=static)
        if static and self.localizer is not None and self.frames.static is not None:
            self.localizer.start = np.array(self.frames.static)

    # ------------------------------------------------------------------ goals
    def set_goal(self, x: float, y: float, frame: str = "odom", stamp_ns: int = 0) -> tuple[bool, str]:
        """Take a new goal in ``frame``, checked against the workspace and the map; otherwise keep
        the old one and say why."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return self._refuse(f"goal ({x}, {y}) is not finite")
        if frame not in self.config.goal_frames:
            return self._refuse(f"goal ({x:.2f}, {y:.2f}) is in frame '{frame}'; goals are taken in "
                                f"{self.config.goal_frames}")
        t, source = self.map_odom()
        if frame == "map" and t is None:
            return self._refuse(f"goal ({x:.2f}, {y:.2f}) is in frame 'map' but no map -> odom is known (no "
                                "localiser, no tf from the robot, no tf_static): send it in 'odom'")
        mx, my = point_to_map(t or (0.0, 0.0, 0.0), frame, x, y)
        if not self.workspace.contains(mx, my):
            return self._refuse(f"goal ({mx:.2f}, {my:.2f}) is outside the workspace {self.workspace.as_list()}")
        checked = check_goal(self.map, self.pose, mx, my, self.config.map) if self.map is not None else ((mx, my), "")
        if isinstance(checked, str):
            return self._refuse(checked)
        (mx, my), moved = checked
        self.goal = (float(mx), float(my))
        record = self.goals.accept(mx, my, frame, stamp_ns)
        self.planner.replan()
        self.clock.restart()
        self.recovery.new_goal()
        self.flat.restart()
        self.arrived = False
        self.goal_field = None
        if self.map is not None:
            self.request_goal_field(record.number, self.map, mx, my)
        if self.state in (GOAL_REACHED, NO_GOAL, ABORTED, RECOVERING):
            self.state = RUNNING
        self.last_refusal = ""
        return True, f"goal set to ({mx:.2f}, {my:.2f}) in map{moved}" + (f" (from {frame})" if frame != "map" else "")

    def _refuse(self, reason: str) -> tuple[bool, str]:
        self.dropped["goal_refused"] += 1
        self.last_refusal = reason
        return False, reason

    def on_goal_payload(self, payload: bytes) -> tuple[bool, str]:
        """A ``geometry_msgs/msg/PoseStamped`` goal in ``map`` or ``odom``."""
        try:
            g = decode_goal(payload)
        except DecodeError as err:
            self.dropped["goal_malformed"] += 1
            return False, str(err)
        return self.set_goal(g.x, g.y, frame=g.frame_id.lstrip("/"), stamp_ns=g.stamp_ns)

    # ------------------------------------------------------------------ the map
    @property
    def needs_map(self) -> bool:
        """Whether the server waits for a map before it drives: localisation forced on, the
        subgoal filter of a bundle trained with it, or a map-aware high level."""
        return self.config.localize.mode == "always" or self.sight_on or self.bundle.map_view is not None

    def map_users(self) -> str:
        """What the map is needed for, in words."""
        return " and ".join(name for name, on in (("localisation", self.config.localize.mode == "always"),
                                                   ("the subgoal filter", self.sight_on),
                                                   ("the map-aware high level", self.bundle.map_view is not None))
                            if on)

    def on_map_payload(self, payload: bytes) -> tuple[bool, str]:
        """Digest an OccupancyGrid here and now (the server digests in a worker process instead
        and calls :meth:`install_map`)."""
        try:
            return self.install_map(digest(payload, self.config))
        except MapRefused as err:
            return self.refuse_map(str(err))

    def refuse_map(self, reason: str) -> tuple[bool, str]:
        """Count a refused map (the old one stays in force)."""
        self.dropped["map_refused"] += 1
        return False, f"map refused: {reason}"

    def install_map(self, m: MapDigest) -> tuple[bool, str]:
        """Put a digested map in force: the localiser, the subgoal filter, the goal checks."""
        start = self.frames.static or (0.0, 0.0, 0.0)
        localize = self.config.localize.mode != "never"
        self.localizer = MapLocalizer(m, self.config.localize, lidar_x=self.config.robot.lidar_x,
                                      start=start) if localize else None
        self.sight = GridSight(m, self.sight_clearance) if self.sight_on else None
        self.agreement = MapAgreement(m, self.config.map, self.config.robot.lidar_x)
        self.map = m
        if self.goal is not None and self.goals.current is not None:
            self.request_goal_field(self.goals.current.number, m, *self.goal)
        rows, cols = m.shape
        uses = ", ".join(u for u, on in (("localising", localize), ("filtering subgoals", self.sight is not None),
                                         ("checking goals", True)) if on)
        return True, f"map of {cols} x {rows} cells at {m.resolution} m in frame '{m.frame_id}': {uses}"

    def _goal_field_in_place(self, number: int, m: MapDigest, x: float, y: float) -> None:
        self.install_goal_field(number, m.geodesic_to(x, y))

    def install_goal_field(self, number: int, field: np.ndarray) -> None:
        """The geodesic distance to goal ``number`` on the map in force (ignored for an older goal)."""
        current = self.goals.current
        if current is not None and current.number == number and self.map is not None and \
                field.shape == self.map.shape:
            self.goal_field = field
            self.progress.restart()  # the distance is measured along the map from now on

    def map_high_state(self, pose: Odom) -> np.ndarray | None:
        """A map-aware high level's state at the map-frame ``pose`` (:mod:`hddpg.map_view`, from the
        map's digest and the goal's field, as the trainer builds it); None until both have come."""
        view, m = self.bundle.map_view, self.map
        if view is None or m is None or self.goal_field is None or self.goal is None:
            return None
        return high_state(m.field, self.goal_field, m.resolution, m.origin, (pose.x, pose.y), self.goal, view)

    def goal_distance(self, pose: Odom) -> float:
        """The distance left to the goal: geodesic on the map when known, else straight."""
        assert self.goal is not None
        along = geodesic_left(self.map, self.goal_field, pose) if self.map is not None and \
            self.goal_field is not None else None
        return along if along is not None else distance(pose.x, pose.y, *self.goal)

    # ------------------------------------------------------------------ inputs
    def set_estop(self, on: bool) -> None:
        """Latch (or clear) the emergency stop."""
        self.safety.estop = on

    def on_odom_payload(self, payload: bytes, now: float) -> None:
        """Offer an odometry message to the filter (see :mod:`policy_server.odometry_filter`)."""
        try:
            odom = decode_odom(payload)
        except DecodeError:
            self.dropped["odom_malformed"] += 1
            return
        if not finite(odom):
            self.dropped["odom_nan"] += 1
            return
        verdict = self.odometry.offer(odom, now)
        if verdict in (Verdict.BAD_TWIST, Verdict.REJECTED):
            self.dropped["odom_spike"] += 1
            if verdict is Verdict.REJECTED and self._jump_at is None:
                self._jump_at = now
            return
        if verdict is Verdict.REACQUIRED:
            self._new_origin(odom, now)
        self._jump_at = None
        self.odom = odom
        self.safety.last_odom_at = now

    def _new_origin(self, odom: Odom, now: float) -> None:
        """Adopt a jumped odometry stream: the way toward the goal starts afresh from it."""
        old = self.odom
        self.reacquisitions += 1
        self.last_reacquisition = {
            "from": None if old is None else [round(old.x, 3), round(old.y, 3)],
            "to": [round(odom.x, 3), round(odom.y, 3)], "stamp_ns": odom.stamp_ns,
            "after_s": round(now - self._jump_at, 4) if self._jump_at is not None else 0.0}
        self.planner.replan()
        self.local.reset()
        self.clock.restart()
        self.progress.restart()
        self.flat.restart()
        if self.localizer is not None:
            self.localizer.reset()
        if self.arrived or self.state == GOAL_REACHED:
            self.arrived = False
            self.state = RUNNING

    def on_scan_payload(self, payload: bytes, now: float) -> Command | None:
        """Decode a LaserScan and answer it; None when nothing should be published."""
        self._now = now
        try:
            scan = decode_scan(payload)
        except DecodeError:
            self.dropped["scan_malformed"] += 1
            return None
        if scan.stamp_ns == self.last_scan_stamp:
            # the same stamp again: a lockstep sim's reset repeats its last one. Answered, it
            # would start a second command/step chain; held, the scan is the new episode's.
            if not self.holding:
                self.dropped["scan_repeated"] += 1
                return None
            self.repeated_scans += 1
        try:
            beams = pick_beams(scan, self.spec)
        except ScanError:
            self.dropped["scan_unusable"] += 1
            return None
        self.scans += 1
        self.holding = False
        if self.first_scan_stamp is None:
            self.first_scan_stamp = scan.stamp_ns
        self.last_scan_stamp = scan.stamp_ns
        self.filled["missing_beams"] += beams.missing
        self.filled["gap_beams"] += beams.gaps
        self.min_range = min_valid_range(scan.ranges)
        self.safety.observe(scan, now)
        collided = self.min_range < self.task.collision_range
        self.lidar_collisions += int(collided and not self._in_collision)
        self._in_collision = collided
        if self.odom is None or now - self.safety.last_odom_at > self.config.stale_after:
            self.dropped["scan_without_odom"] += 1
            return self._stop(STALE) if self.odom is not None else None
        if self.odometry.suspect:
            self.dropped["scan_on_rejected_odom"] += 1
            return self._stop(ESTOP if self.estop else REACQUIRING)
        pose = self._locate(scan)
        if pose is None:  # waiting for the map, digested beside the loop
            return self._stop(ESTOP) if self.estop else self._hold(NO_MAP)
        self.flat.book(pose, self.goal, collided)
        return self.decide(beams, pose, scan)

    def _locate(self, scan: Scan) -> Odom | None:
        """The map-frame pose at this scan (None while a needed map has not come)."""
        assert self.odom is not None
        if self.map is None and self.needs_map:
            return None
        if self.localizing:
            assert self.localizer is not None
            self.pose = self.localizer.update(self.odom, scan)
        else:
            t, _ = self.map_odom()
            self.pose = to_map(t, self.odom) if t is not None else self.odom
        if self.agreement is not None:
            self.agreement.book(self.pose, scan)
        return self.pose

    # ------------------------------------------------------------------ decisions
    def decide(self, beams: Beams, pose: Odom, scan: Scan) -> Command | None:
        """The command for one scan's beams at the map-frame ``pose`` (None: nothing to publish)."""
        if self.estop:
            return self._stop(ESTOP)
        if self.goal is None:
            return self._hold(NO_GOAL)
        if self.agreement is not None and self.agreement.disagrees and self.config.map.on_disagreement == "stop":
            return self._stop(MAP_MISMATCH)
        if self.state == ABORTED:
            return self._stop(ABORTED, self.reason)
        if self.state == GOAL_REACHED or distance(pose.x, pose.y, *self.goal) < self.arrival_radius:
            if not self.arrived:
                self.goals.finish(GOAL_SUCCEEDED)
            self.arrived = True
            return self._stop(GOAL_REACHED, f"goal ({self.goal[0]:.2f}, {self.goal[1]:.2f}) reached")
        if self.bundle.map_view is not None and self.goal_field is None:
            return self._hold(PLANNING)  # the goal's field comes from the map worker
        if not self.clock.tick(scan.stamp_ns * 1e-9):
            return self._send(*self._held_command(), RUNNING if self.state != RECOVERING else RECOVERING)
        self.steps += 1
        now = scan.stamp_ns * 1e-9
        if self.recovery.due(pose, scan, self.goal, self.goal_distance(pose), now):
            return self._abort(pose)
        cmd = self.recoveries.command(pose)
        if cmd is not None:
            self.held = cmd
            f = self.safety.recovery_command(*cmd)
            if f.monitor_scale == 0.0:
                self.recoveries.blocked()
            return self._send(f.v, f.w, RECOVERING)
        self.recovery.guide(pose)
        sight = self.sight if self._map_trusted else None
        target, high_ran = self.planner.target(pose, self.goal, sight, lambda: self.map_high_state(pose))
        v, w = self.local.command(beams, pose, target, self.goal)
        self.planner.stepped()
        self.held = (v, w)
        f = self.safety.policy_command(v, w)
        self.recovery.book_still(now, abs(f.v) < STILL_V and abs(f.w) < STILL_W)
        return self._send(f.v, f.w, RUNNING, high_ran)

    @property
    def _map_trusted(self) -> bool:
        return self.agreement is None or not self.agreement.disagrees

    def _held_command(self) -> tuple[float, float]:
        """The last step's command, checked again against the newest scan."""
        v, w = self.held
        f = self.safety.recovery_command(v, w) if self.state == RECOVERING else self.safety.policy_command(v, w)
        return f.v, f.w

    def _map_subgoal(self, pose: Odom) -> tuple[float, float] | None:
        """Where the map's shortest way to the goal leads within the subgoal radius (None without a
        map and a goal field)."""
        if self.map is None or self.goal_field is None:
            return None
        sight = self.sight or GridSight(self.map, self.sight_clearance)
        return map_subgoal(self.map, self.goal_field, pose, self.task.subgoal_radius, sight)

    def _abort(self, pose: Odom) -> Command:
        c = self.config.recovery
        reason = (f"no progress toward ({self.goal[0]:.2f}, {self.goal[1]:.2f}) for {c.progress_timeout:.0f} s after "
                  f"{self.recoveries.used} recoveries, at ({pose.x:.2f}, {pose.y:.2f})")
        self.goals.finish(GOAL_ABORTED, reason)
        return self._stop(ABORTED, reason)

    def _send(self, v: float, w: float, state: str, high_ran: bool = False) -> Command:
        self.state = state
        self.reason = ""
        self.local.sent(v, w)
        self.stops = 0
        return Command(v, w, state, self.planner.subgoal, high_ran)

    def _stop(self, state: str, reason: str = "") -> Command:
        self.state = state
        self.reason = reason or REASONS.get(state, "")
        self.local.reset()
        self.held = (0.0, 0.0)
        self.recoveries.active = None
        self.stops += 1
        return Command(0.0, 0.0, state)

    def _hold(self, state: str, reason: str = "") -> Command | None:
        """Stand still while an input is awaited: a stop until :data:`HOLD_STOPS` came in a row,
        then no answer (the scan is held until :meth:`release`)."""
        stopping = self.stops < HOLD_STOPS
        stop = self._stop(state, reason)
        self.holding = not stopping
        return stop if stopping else None

    def ready(self) -> bool:
        """Whether the policy could act: a goal not reached or aborted, no e-stop, and the map and
        the goal's field where the bundle needs them."""
        return (self.goal is not None and not self.arrived and self.state != ABORTED and not self.estop
                and (self.map is not None or not self.needs_map)
                and (self.goal_field is not None or self.bundle.map_view is None))

    def release(self, now: float) -> Command | None:
        """The stop that wakes a lockstep sim once the input a hold waited for has come (None while
        not holding or not ready). The robot stands still, so the data's age counts from now."""
        if not (self.holding and self.ready()):
            return None
        self.holding = False
        self.safety.last_scan_at = self.safety.last_odom_at = now
        return Command(0.0, 0.0, self.state)

    def cancel_goal(self) -> str:
        """End the goal (cancelled; one reached or aborted is forgotten): the robot stops and waits
        for the next."""
        record = self.goals.finish(GOAL_CANCELED, "cancelled on policy/cancel")
        goal, self.goal, self.goal_field, self.arrived = self.goal, None, None, False
        self.cancels += 1
        if self.holding:
            self.state, self.reason = NO_GOAL, REASONS[NO_GOAL]
        if goal is None:
            return "no goal to cancel"
        return f"goal ({goal[0]:.2f}, {goal[1]:.2f}) " + ("cancelled" if record is not None else "forgotten")

    def watchdog(self, now: float) -> Command | None:
        """A stop while the emergency stop is latched or scan or odometry went stale (None while
        the data is fresh, or before both have come once)."""
        if self.estop:
            return self._stop(ESTOP)
        if self.odom is None or self.scans == 0 or self.holding:
            return None  # nothing to stop yet, or standing still on purpose while a hold waits
        if not self.safety.fresh(now):
            return self._stop(STALE)
        return None

    # ------------------------------------------------------------------ status
    def status(self) -> dict[str, Any]:
        """The state as JSON-able values (what the server publishes on its status key)."""
        return controller_status(self)


def subgoal_filter_on(bundle: Bundle, mode: str) -> bool:
    """Whether ``sight.mode`` filters this bundle's subgoals: 'auto' for a hierarchical bundle
    trained with ``hierarchy.subgoal_test`` on."""
    if mode != "auto":
        return mode == "always" and bundle.hierarchical
    trained = bundle.manifest.training.config.get("hierarchy", {}).get("subgoal_test", "none")
    return bundle.hierarchical and trained != "none"


def served_sight_clearance(bundle: Bundle, config: SightConfig) -> float:
    """The subgoal filter's clearance from the walls' surface: under ``sight.mode`` 'auto' the one
    the bundle was trained with (``hierarchy.subgoal_clearance``, from centre lines), else
    ``sight.clearance``."""
    trained = bundle.manifest.training.config.get("hierarchy", {}).get("subgoal_clearance")
    if config.mode != "auto" or trained is None:
        return config.clearance
    return surface_clearance(float(trained))


def served_guard(bundle: Bundle, config: GuardConfig) -> Guard:
    """The collision guard ``guard.mode`` asks for: the bundle's own under 'auto' (the guard is part
    of the dynamics its policies learned), the configured one under 'always', none under 'never'."""
    if config.mode == "auto":
        return trained_guard(bundle.manifest.training.config)
    if config.mode == "never":
        return Guard()
    try:
        return Guard(stop=config.stop, slow=config.slow, half_width=config.half_width)
    except ValueError as err:
        raise ValueError(f"serve config {err}") from None


def trained_snap(bundle: Bundle) -> float:
    """The ``hierarchy.subgoal_snap`` the bundle was trained with (0: none): the filter snaps a
    blocked subgoal as training did."""
    return float(bundle.manifest.training.config.get("hierarchy", {}).get("subgoal_snap", 0.0))
