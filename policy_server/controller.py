"""The navigation controller: messages in, velocity commands out, with every safety rule.

Transport-free, so the Zenoh server, the offline evaluator and the tests drive the same code:
each ``on_*`` method takes a raw CDR payload and the time it arrived, decodes it with the shared
wire codecs, builds observations with the shared observation builder, and runs the bundle's
policies. The high level runs when a subgoal is due (:func:`hddpg.task.subgoal_due`, the rule the trainer
follows: no subgoal yet, reached, or ``subgoal.steps`` steps on it); the low level on every usable scan.

Safety: commands are always within the bundle's limits and the robot's own hardware limits
(NaN from a model is a stop); bad payloads, NaN poses and odometry spikes are counted and
skipped; the policy runs only on a pose the odometry filter accepted: while the newest odometry
was rejected the robot stops (state ``reacquiring``) until the filter accepts one again or adopts
a jumped stream as a new origin (counted, and reported in the status); without fresh scan and
odometry the watchdog commands a stop (state ``stale``); an emergency stop latches zero until
cleared; at the goal (``arrival_margin`` inside the reach radius by odometry, so that the robot is
inside it in truth too) the robot stops and the state becomes ``goal_reached``.

With ``localize.enabled`` the pose is the odometry corrected against the map by
:mod:`policy_server.localizer` on every scan: the policies, the arrival stop, the score and the
status use it; until the map has come the robot stays stopped (state ``no_map``).
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from hddpg.errors import DecodeError
from hddpg.guard import Guard, trained_guard
from hddpg.messages import Odom, Scan, decode_goal, decode_grid, decode_odom, decode_scan
from hddpg.observation import (Beams, ScanError, high_observation, low_observation,
                               min_valid_range, pick_beams)
from hddpg.sight import clear_subgoal, shortest_subgoal
from hddpg.task import Workspace, clip_subgoal, distance, progress_reward, reached, subgoal_due
from policy_server.bundle import Bundle
from policy_server.config import GuardConfig, ServeConfig
from policy_server.localizer import MapLocalizer
from policy_server.odometry_filter import FilterLimits, OdometryFilter, Verdict, finite
from policy_server.subgoal_sight import GridSight

WAITING, RUNNING, STALE, ESTOP, GOAL_REACHED, NO_GOAL, REACQUIRING, NO_MAP = (
    "waiting", "running", "stale", "estop", "goal_reached", "no_goal", "reacquiring", "no_map")


@dataclass(frozen=True)
class Command:
    """A velocity command and why it was chosen."""

    v: float
    w: float
    reason: str
    subgoal: tuple[float, float] | None = None
    high_ran: bool = False


STOP = {reason: Command(0.0, 0.0, reason) for reason in (STALE, ESTOP, GOAL_REACHED, NO_GOAL, REACQUIRING, NO_MAP)}


class NavigationController:
    """Runs a bundle's policies on a TurtleBot's scan and odometry."""

    def __init__(self, bundle: Bundle, config: ServeConfig | None = None,
                 goal: tuple[float, float] | None = None) -> None:
        self.bundle = bundle
        self.config = config or ServeConfig()
        self.spec = bundle.obs_spec
        self.task = bundle.task
        self.workspace = Workspace(*self.config.workspace) if self.config.workspace else bundle.workspace
        self.arrival_radius = max(self.task.reach_radius - self.config.arrival_margin, 0.0)
        self.v_max = min(self.task.v_max, self.config.max_v)
        self.w_max = min(self.task.w_max, self.config.max_w)
        c = self.config
        self.odometry = OdometryFilter(FilterLimits(spike_speed=c.spike_speed, spike_rate=c.spike_rate,
                                                    max_gap=c.odom_max_gap, confirm=c.odom_confirm))
        self.reacquisitions = 0
        self.last_reacquisition: dict[str, Any] | None = None
        self._jump_at: float | None = None
        self.dropped: Counter[str] = Counter()
        self.filled = Counter({"missing_beams": 0, "gap_beams": 0})
        self.goal: tuple[float, float] | None = None
        self.subgoal: tuple[float, float] | None = None
        self.steps_on_subgoal = 0
        self.prev_action = (0.0, 0.0)
        self.odom: Odom | None = None
        self.localizer: MapLocalizer | None = None
        self.sight_on = subgoal_filter_on(bundle, self.config.sight.mode)
        self.snap = trained_snap(bundle)
        self.guard = served_guard(bundle, self.config.guard)
        self.ahead = math.inf
        self.guard_caps = 0
        self.sight: GridSight | None = None
        self.subgoals_cut = 0
        self.pose: Odom | None = None  # the pose of the last decision: the odometry, or its localised correction
        self.last_scan_at = -math.inf
        self.last_odom_at = -math.inf
        self.estop = False
        self.state = WAITING
        self.arrived = False  # the current goal was reached (stays true through later stops)
        self.scans = 0
        self.steps = 0
        self.high_runs = 0
        self.min_range = math.inf
        self.latencies: deque[float] = deque(maxlen=self.config.latency_window)
        self.last_refusal = ""
        self.score = 0.0
        self.scored_steps = 0
        self.first_scan_stamp: int | None = None
        self.last_scan_stamp: int | None = None
        self.lidar_collisions = 0
        self._in_collision = False
        self._score_from: tuple[float, float] | None = None
        self._score_done = False
        if goal is not None:
            ok, reason = self.set_goal(*goal)
            if not ok:
                raise ValueError(reason)

    # ------------------------------------------------------------------ inputs
    def set_goal(self, x: float, y: float) -> tuple[bool, str]:
        """Accept a new goal inside the workspace; otherwise keep the old one and say why."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return self._refuse(f"goal ({x}, {y}) is not finite")
        if not self.workspace.contains(x, y):
            return self._refuse(f"goal ({x:.2f}, {y:.2f}) is outside the workspace "
                                f"{self.workspace.as_list()}")
        self.goal = (float(x), float(y))
        self.subgoal = None
        self.steps_on_subgoal = 0
        self._restart_score()
        self.arrived = False
        if self.state in (GOAL_REACHED, NO_GOAL):
            self.state = RUNNING
        self.last_refusal = ""
        return True, f"goal set to ({x:.2f}, {y:.2f})"

    def _refuse(self, reason: str) -> tuple[bool, str]:
        self.dropped["goal_refused"] += 1
        self.last_refusal = reason
        return False, reason

    def on_goal_payload(self, payload: bytes) -> tuple[bool, str]:
        """A ``geometry_msgs/msg/PoseStamped`` goal, taken only in the configured frame (the
        odometry's): the server has no transform from any other."""
        try:
            g = decode_goal(payload)
        except DecodeError as err:
            self.dropped["goal_malformed"] += 1
            return False, str(err)
        frame = self.config.goal_frame
        if g.frame_id != frame:
            return self._refuse(f"goal ({g.x:.2f}, {g.y:.2f}) is in frame '{g.frame_id}', expected '{frame}' "
                                f"(the frame of the robot's odometry; the server does not transform goals)")
        return self.set_goal(g.x, g.y)

    @property
    def needs_map(self) -> bool:
        """Whether the server acts on a map: to localise, or to filter subgoals."""
        return self.config.localize.enabled or self.sight_on

    def map_users(self) -> str:
        """What the map is needed for, in words ('localisation and the subgoal filter')."""
        return " and ".join(name for name, on in (("localisation", self.config.localize.enabled),
                                                   ("the subgoal filter", self.sight_on)) if on)

    def on_map_payload(self, payload: bytes) -> tuple[bool, str]:
        """An OccupancyGrid to localise against (``localize.enabled``) and to filter subgoals on
        (``sight``); ignored when neither is on."""
        if not self.needs_map:
            return False, "map ignored: localisation and the subgoal filter are off"
        try:
            grid = decode_grid(payload)
            localizer = MapLocalizer(grid, self.config.localize) if self.config.localize.enabled else None
            sight = GridSight(grid, self.config.sight.clearance) if self.sight_on else None
        except (DecodeError, ValueError) as err:
            self.dropped["map_malformed"] += 1
            return False, f"map refused: {err}"
        self.localizer, self.sight = localizer, sight
        rows, cols = grid.cells.shape
        uses = " and ".join(u for u, on in (("localising", localizer), ("filtering subgoals", sight)) if on)
        return True, f"map of {cols} x {rows} cells at {grid.resolution} m in frame '{grid.frame_id}': {uses}"

    def set_estop(self, on: bool) -> None:
        """Latch (or clear) the emergency stop."""
        self.estop = on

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
        self.last_odom_at = now

    def _new_origin(self, odom: Odom, now: float) -> None:
        """Adopt a jumped odometry stream: the episode toward the goal starts afresh from it."""
        old = self.odom
        self.reacquisitions += 1
        self.last_reacquisition = {
            "from": None if old is None else [round(old.x, 3), round(old.y, 3)],
            "to": [round(odom.x, 3), round(odom.y, 3)], "stamp_ns": odom.stamp_ns,
            "after_s": round(now - self._jump_at, 4) if self._jump_at is not None else 0.0}
        self.subgoal = None
        self.steps_on_subgoal = 0
        self.prev_action = (0.0, 0.0)
        self._restart_score()
        if self.localizer is not None:
            self.localizer.reset()
        if self.arrived or self.state == GOAL_REACHED:
            self.arrived = False
            self.state = RUNNING

    def _restart_score(self) -> None:
        self.score, self.scored_steps, self._score_from, self._score_done = 0.0, 0, None, False

    def on_scan_payload(self, payload: bytes, now: float) -> Command | None:
        """Decode a LaserScan and run the policy on it; None when nothing should be published."""
        try:
            scan = decode_scan(payload)
        except DecodeError:
            self.dropped["scan_malformed"] += 1
            return None
        if scan.stamp_ns == self.last_scan_stamp:
            # the same scan again (a lockstep sim's reset repeats its last stamp): answering it
            # twice would start a second command/step chain
            self.dropped["scan_repeated"] += 1
            return None
        try:
            beams = pick_beams(scan, self.spec)
        except ScanError:
            self.dropped["scan_unusable"] += 1
            return None
        self.scans += 1
        self.last_scan_at = now
        if self.first_scan_stamp is None:
            self.first_scan_stamp = scan.stamp_ns
        self.last_scan_stamp = scan.stamp_ns
        self.filled["missing_beams"] += beams.missing
        self.filled["gap_beams"] += beams.gaps
        self.min_range = min_valid_range(scan.ranges)
        if self.guard.on:
            self.ahead = self.guard.ahead(scan)
        collided = self.min_range < self.task.collision_range
        self.lidar_collisions += int(collided and not self._in_collision)
        self._in_collision = collided
        fresh = self.odom is not None and now - self.last_odom_at <= self.config.stale_after
        pose = self._locate(scan) if fresh and not self.odometry.suspect else None
        if pose is not None:
            self._score(pose, collided)
        if not fresh:
            self.dropped["scan_without_odom"] += 1
            return self._stop(STALE) if self.odom is not None else None
        if self.odometry.suspect:
            self.dropped["scan_on_rejected_odom"] += 1
            return self._stop(ESTOP if self.estop else REACQUIRING)
        if pose is None:
            return self._stop(ESTOP if self.estop else NO_MAP)
        return self.decide(beams, pose)

    def _locate(self, scan: Scan) -> Odom | None:
        """The pose at this scan: the odometry, or with localisation its correction against the
        map (None while the map has not come)."""
        assert self.odom is not None
        if self.sight_on and self.sight is None:
            return None
        if not self.config.localize.enabled:
            self.pose = self.odom
        elif self.localizer is None:
            return None
        else:
            self.pose = self.localizer.update(self.odom, scan)
        return self.pose

    def _score(self, odom: Odom, collided: bool) -> None:
        """The flat score of SPEC section 3 toward the goal, one term per scan, until the first
        collision (lidar rule) or arrival."""
        if self.goal is None or self._score_done:
            return
        here = (odom.x, odom.y)
        if self._score_from is not None:
            arrived = reached(odom.x, odom.y, *self.goal, self.task)
            self.score += progress_reward(distance(*self._score_from, *self.goal), distance(*here, *self.goal),
                                          collided=collided, arrived=arrived, spec=self.task)
            self.scored_steps += 1
            self._score_done = collided or arrived
        self._score_from = here

    # ------------------------------------------------------------------ decisions
    def decide(self, beams: Beams, odom: Odom) -> Command:
        """The command for one scan's beams at pose ``odom``."""
        if self.estop:
            return self._stop(ESTOP)
        if self.goal is None:
            return self._stop(NO_GOAL)
        if self.state == GOAL_REACHED or distance(odom.x, odom.y, *self.goal) < self.arrival_radius:
            self.arrived = True
            return self._stop(GOAL_REACHED)
        self.state = RUNNING
        high_ran = False
        target = self.goal
        if self.bundle.hierarchical:
            if subgoal_due(self.subgoal, self.steps_on_subgoal, odom.x, odom.y, self.task):
                proposal = self.bundle.high(high_observation(odom, self.goal)[None])[0]
                self.subgoal = (clip_subgoal(odom.x, odom.y, proposal, self.task, self.workspace)
                                if np.all(np.isfinite(proposal)) else (odom.x, odom.y))
                if self.sight is not None:
                    clear = clear_subgoal(self.sight, (odom.x, odom.y), self.subgoal,
                                          shortest_subgoal(self.task.reach_radius), self.goal,
                                          self.task.reach_radius, self.snap)
                    self.subgoals_cut += clear != self.subgoal
                    self.subgoal = clear
                self.steps_on_subgoal = 0
                self.high_runs += 1
                high_ran = True
            target = self.subgoal
        obs = low_observation(beams, self.prev_action, odom, target, self.goal, self.spec)
        action = self.bundle.low(obs[None], np.array([target], dtype=np.float32))[0]
        if not np.all(np.isfinite(action)):
            self.dropped["policy_nan"] += 1
            v = w = 0.0
        else:
            v = min(max(float(action[0]), 0.0), self.v_max)
            w = min(max(float(action[1]), -self.w_max), self.w_max)
            capped = self.guard.cap(v, self.ahead, self.task.v_max)
            self.guard_caps += capped < v
            v = capped
        self.prev_action = (v, w)
        self.steps += 1
        self.steps_on_subgoal += 1
        return Command(v, w, RUNNING, self.subgoal, high_ran)

    def _stop(self, reason: str) -> Command:
        self.state = reason
        self.prev_action = (0.0, 0.0)
        return STOP[reason]

    def watchdog(self, now: float) -> Command | None:
        """A stop while the emergency stop is latched or scan or odometry went stale (None while
        the data is fresh, or before both have come once)."""
        if self.estop:
            return self._stop(ESTOP)
        if self.odom is None or self.scans == 0:
            return None  # still waiting for the first scan and odometry: nothing to stop yet
        if now - self.last_scan_at > self.config.stale_after or now - self.last_odom_at > self.config.stale_after:
            return self._stop(STALE)
        return None

    def status(self) -> dict[str, Any]:
        """The state as JSON-able values (what the server publishes on its status key)."""
        lat = np.array(self.latencies) if self.latencies else np.zeros(0)
        here = self.pose if self.config.localize.enabled else self.odom
        pose = None if here is None else [here.x, here.y, here.yaw]
        return {
            "state": self.state, "goal": list(self.goal) if self.goal else None,
            "subgoal": list(self.subgoal) if self.subgoal else None, "pose": pose,
            "success": self.arrived, "estop": self.estop,
            "scans": self.scans, "steps": self.steps, "high_runs": self.high_runs,
            "min_range": None if math.isinf(self.min_range) else round(self.min_range, 3),
            "score": round(self.score, 3), "scored_steps": self.scored_steps,
            "lidar_collisions": self.lidar_collisions,
            "first_scan_stamp_ns": self.first_scan_stamp, "last_scan_stamp_ns": self.last_scan_stamp,
            "last_latency_ms": round(lat[-1] * 1e3, 3) if lat.size else None,
            "latency_p50_ms": round(float(np.percentile(lat, 50)) * 1e3, 3) if lat.size else None,
            "latency_p99_ms": round(float(np.percentile(lat, 99)) * 1e3, 3) if lat.size else None,
            "dropped": dict(self.dropped), "filled": dict(self.filled),
            "reacquisitions": self.reacquisitions, "last_reacquisition": self.last_reacquisition,
            "limits": {"v": self.v_max, "w": self.w_max},
            "last_refusal": self.last_refusal or None,
            "localization": self._localization(),
            "subgoal_filter": ({"map": self.sight is not None, "cut": self.subgoals_cut} if self.sight_on else None),
            "guard": ({"stop": self.guard.stop, "slow": self.guard.slow, "capped": self.guard_caps}
                      if self.guard.on else None),
        }

    def _localization(self) -> dict[str, Any] | None:
        if not self.config.localize.enabled:
            return None
        if self.localizer is None:
            return {"map": False}
        return {"map": True, **self.localizer.status()}


def subgoal_filter_on(bundle: Bundle, mode: str) -> bool:
    """Whether ``sight.mode`` filters this bundle's subgoals: 'auto' for a hierarchical bundle
    trained with ``hierarchy.subgoal_test`` on."""
    if mode != "auto":
        return mode == "always" and bundle.hierarchical
    trained = bundle.manifest.training.config.get("hierarchy", {}).get("subgoal_test", "none")
    return bundle.hierarchical and trained != "none"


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
