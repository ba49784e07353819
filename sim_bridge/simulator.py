"""The TurtleBot3 Waffle simulator on any world, in process: physics, lidar, odometry and episode events.

:class:`MazeSim` knows nothing of Zenoh; it runs in a :class:`hddpg.world.World` (a maze, a map,
a generated world). One :meth:`MazeSim.step` is one control period (0.2 s of
simulated time by default): it maps (v, w) to wheel speeds, steps MuJoCo, casts the 360-beam
lidar with ``mj_multiRay`` and decides the episode's event (collision by wall contact or by the
lidar rule, goal reached, time-out). The same seed and the same commands give the same
trajectory, bit for bit. The realism model (:mod:`sim_bridge.realism`, off by default) makes the
published scans, odometry and the base's response those of the real TurtleBot3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from hddpg.errors import ConfigError
from hddpg.observation import min_valid_range
from sim_bridge.config import SimConfig
from hddpg.world import World
from sim_bridge.maze import Maze, maze_world
from sim_bridge.model import LAGGED_SERVOS, build_model
from sim_bridge.realism import ScanModel, WheelOdometry, episode_config, published_yaw_rate
from hddpg.task import wrap_angle
from sim_bridge.free_space import FreeSpace
from sim_bridge.walls import SLACK, WINDOW, LidarTiles, WallBoxes, WallWindow

DRAW_GOAL = "draw"
"""A reset's goal drawn from the free space reachable from the start (a world without scenarios)."""
COLLISION = "collision"
GOAL = "goal"
TIMEOUT = "timeout"


@dataclass(frozen=True)
class Pose:
    """Planar pose of ``base_footprint`` in the world (= odom) frame."""

    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class StepResult:
    """What one control period produced."""

    time_ns: int
    step: int
    pose: Pose
    v: float
    w: float
    ranges: np.ndarray
    event: str | None
    cause: str | None
    min_range: float
    scan_fields: dict[str, float]
    """The LaserScan fields besides stamp and ranges (angle_min, angle_increment, ...)."""


class MazeSim:
    """One simulated Waffle in one world (a maze is rasterised into its world)."""

    def __init__(self, world: World | Maze, config: SimConfig | None = None) -> None:
        self.config = config or SimConfig()
        cfg = self.config
        self.world = world if isinstance(world, World) else maze_world(world, cfg.walls.thickness)
        if self.world.start is None:
            raise ValueError(f"world '{self.world.name}' has no start pose (give one, or draw it from its free space)")
        self.maze = self.world.maze
        """The cell maze of the world, or None."""
        self._free_space: FreeSpace | None = None
        self._window: WallWindow | None = None
        self._slots = 0
        if self.maze is None:
            self._wall_boxes = WallBoxes(self.world, self.free_space.seen_walls())
            self._slots = self._wall_boxes.slots_needed(WINDOW + SLACK, self.free_space.robot_cells())
            self._lidar_tiles = LidarTiles(self._wall_boxes, cfg.walls.height, cfg.lidar.range_max + 0.1)
        self.realism = episode_config(cfg)
        self._build(lagged=False)
        ratio = cfg.physics.control_period / self.model.opt.timestep
        self.steps_per_control = int(round(ratio))
        if abs(ratio - self.steps_per_control) > 1e-6:
            raise ValueError(f"physics.control_period {cfg.physics.control_period} is not a multiple "
                             f"of physics.timestep {self.model.opt.timestep}")
        self.steps_per_odom = max(1, int(round(cfg.physics.odom_period / self.model.opt.timestep)))
        scan_period = cfg.lidar.scan_period or cfg.physics.control_period
        self.steps_per_scan = max(1, int(round(scan_period / self.model.opt.timestep)))
        if self.steps_per_control % self.steps_per_odom:
            raise ValueError(f"physics.odom_period {cfg.physics.odom_period} does not divide "
                             f"physics.control_period {cfg.physics.control_period}")
        m = self.model
        self._chassis = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "chassis")
        self._lidar_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "lidar")
        self._geomgroup = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
        self._rng = np.random.default_rng(0)
        self._command = (0.0, 0.0)
        self._slip = (0.0, 0.0)
        self._odom_time = 0.0
        self._ray_geom = np.zeros(0, dtype=np.int32)
        self._apply_realism(self.realism)
        self._clock_offset = 0.0
        targets = self.world.targets
        self.goal: tuple[float, float] | None = targets[next(iter(targets))] if targets else None
        """The episode's goal (None: the episode ends only on a collision or a time-out)."""
        self.max_steps = 500
        self.step_count = 0
        self.episode = 0
        self.done = False
        self.last_event: str | None = None
        self._contact = False
        self.reset(goal=self.goal, start=self.world.start)

    def _build(self, *, lagged: bool) -> None:
        """Compile the model (with the base servos' lag filters when ``lagged``)."""
        self.model = build_model(self.world, self.config, lagged=lagged, slots=self._slots)
        self.data = mujoco.MjData(self.model)
        self._probe = mujoco.MjData(self.model)
        self._lagged = lagged
        if self.maze is None:
            self._window = WallWindow(self._wall_boxes, self.model, self.config.walls.height)

    @property
    def free_space(self) -> FreeSpace:
        """The world's free space for the robot (computed on first use)."""
        if self._free_space is None:
            self._free_space = FreeSpace(self.world)
        return self._free_space

    def _apply_realism(self, rc: SimConfig) -> None:
        """Take one episode's realism values: lidar grid and model, odometry, latency, lag (a
        ConfigError before anything changes when they do not fit together)."""
        base = rc.base
        scan = ScanModel(rc.lidar)
        latency_steps = int(round(base.latency / self.model.opt.timestep))
        if latency_steps > self.steps_per_control:
            raise ConfigError(f"config key 'base.latency': {base.latency} s is more than one control period "
                              f"({self.config.physics.control_period} s)")
        self._latency_steps = latency_steps
        if (base.time_constant_v or base.time_constant_w) and not self._lagged:
            self._build(lagged=True)
        if self._lagged:
            ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in LAGGED_SERVOS]
            self.model.actuator_dynprm[ids, 0] = (base.time_constant_v, base.time_constant_w)
        self.realism = rc
        self._scan = scan
        self._odometry = WheelOdometry(rc.odom, rc.robot.wheel_separation / 2.0, slips=base.slip_std > 0)
        self._set_grid(0.0, 2.0 * math.pi / rc.lidar.beams, rc.lidar.beams)

    def _set_grid(self, angle_min: float, increment: float, n: int) -> None:
        """The lidar's beam directions (robot frame) and the scan fields that describe them."""
        self.beam_angles = angle_min + np.arange(n, dtype=np.float64) * increment
        self._beam_cos, self._beam_sin = np.cos(self.beam_angles), np.sin(self.beam_angles)
        if len(self._ray_geom) != n:
            self._ray_vec = np.zeros((n, 3), dtype=np.float64)
            self._ray_geom = np.zeros(n, dtype=np.int32)
            self._ray_dist = np.zeros(n, dtype=np.float64)
        lc = self.config.lidar
        self._scan_fields = {"angle_min": angle_min, "angle_increment": increment,
                             "range_min": lc.range_min, "range_max": lc.range_max,
                             "scan_time": self.config.physics.control_period}

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        """Simulated seconds since the simulator was created (monotonic across resets)."""
        return self._clock_offset + self.data.time

    @property
    def time_ns(self) -> int:
        return int(round(self.time * 1e9))

    def pose(self) -> Pose:
        """Ground-truth pose of base_footprint (yaw wrapped to [-pi, pi))."""
        q = self.data.qpos
        return Pose(float(q[0]), float(q[1]), wrap_angle(float(q[2])))

    def velocity(self) -> tuple[float, float]:
        """Body-frame forward speed and yaw rate of base_footprint."""
        qv = self.data.qvel
        yaw = float(self.data.qpos[2])
        v = qv[0] * math.cos(yaw) + qv[1] * math.sin(yaw)
        return float(v), float(qv[2])

    # ------------------------------------------------------------------ episodes
    def reset(self, *, goal: tuple[float, float] | str | None, start: tuple[float, float, float] | None = None,
              seed: int | None = None, max_steps: int = 500, jitter_xy: float = 0.0,
              jitter_yaw: float = 0.0, realism: dict[str, Any] | None = None) -> Pose:
        """Start a new episode at ``start`` (default: the world's), optionally jittered, toward
        ``goal`` (:data:`DRAW_GOAL`: one drawn with ``seed`` from the free space reachable from the start).

        ``jitter_xy`` draws the start uniformly in a disc of that radius around ``start`` and
        ``jitter_yaw`` adds a uniform yaw in [-jitter_yaw, jitter_yaw]; both use ``seed``, which
        also seeds the sensor noise and the realism model. ``realism`` holds this episode's
        values of realism keys (:data:`sim_bridge.realism.EPISODE_KEYS`) over the config's. A start
        pose whose chassis touches a wall, or a jittered one outside the maze or across a wall from
        ``start``, raises :class:`StartPoseError`, and realism values out of bounds a ConfigError;
        either leaves the simulator as it was.
        """
        rc = episode_config(self.config, realism) if realism else episode_config(self.config)
        rng = np.random.default_rng(seed)
        x, y, yaw = start if start is not None else self.world.start  # type: ignore[misc]
        if jitter_xy > 0:
            r = jitter_xy * math.sqrt(rng.uniform())
            a = rng.uniform(-math.pi, math.pi)
            x0, y0 = x, y
            x, y = x + r * math.cos(a), y + r * math.sin(a)
            if not self.world.inside(x, y) or self.world.crosses_wall((x0, y0), (x, y)):
                raise StartPoseError(f"'jitter_xy' {jitter_xy} drew the start ({x:.3f}, {y:.3f}) outside "
                                     f"the maze or across a wall from ({x0:.3f}, {y0:.3f}); use a smaller "
                                     "jitter_xy or another seed")
        if jitter_yaw > 0:
            yaw = yaw + rng.uniform(-jitter_yaw, jitter_yaw)
        yaw = wrap_angle(yaw)
        if self._pose_touches_wall(x, y, yaw):
            raise StartPoseError(f"start pose ({x:.3f}, {y:.3f}, {yaw:.3f}) puts the chassis into a wall")
        if isinstance(goal, str):
            goal = self.free_space.draw_goal(rng, (x, y))
        elif goal is not None:
            self._check_goal((x, y), goal)
        now = self.time
        self._apply_realism(rc)
        self._clock_offset = now
        self._rng = rng
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[0:3] = (x, y, yaw)
        if self._window is not None:
            self._window.place(x, y)
        mujoco.mj_forward(m, d)
        self._odometry.reset((x, y, yaw), rng)
        self._odom_time = self.time
        self._command = (0.0, 0.0)
        self.goal = None if goal is None else (float(goal[0]), float(goal[1]))
        self.max_steps = int(max_steps)
        self.step_count = 0
        self.episode += 1
        self.done = False
        self.last_event = None
        self._contact = False
        return self.pose()

    def _check_goal(self, start: tuple[float, float], goal: tuple[float, float]) -> None:
        """A :class:`GoalPoseError` when the robot does not fit at ``goal`` or no passable way leads
        there from ``start`` (not checked from a start too near a wall to lie on a way itself)."""
        space = self.free_space
        clearance = space.clearance_at(goal)
        if clearance < space.radius:
            where = "inside a wall" if clearance <= 0 else f"{clearance:.3f} m from a wall"
            raise GoalPoseError(f"goal ({goal[0]:.3f}, {goal[1]:.3f}) lies {where}: the robot "
                                f"({space.radius:.3f} m about base_footprint) does not fit there")
        if space.component(start) and not space.reachable(start, goal):
            raise GoalPoseError(f"goal ({goal[0]:.3f}, {goal[1]:.3f}) is not reachable from the start "
                                f"({start[0]:.3f}, {start[1]:.3f}): no way wide enough for the robot joins them")

    def _pose_touches_wall(self, x: float, y: float, yaw: float) -> bool:
        probe = self._probe
        probe.qpos[0:3] = (x, y, yaw)
        if self._window is not None:
            self._window.place(x, y)
        mujoco.mj_kinematics(self.model, probe)
        mujoco.mj_collision(self.model, probe)
        touches = _chassis_in_contact(probe, self._chassis)
        if self._window is not None:  # back around the robot
            self._window.place(float(self.data.qpos[0]), float(self.data.qpos[1]))
        return touches

    # ------------------------------------------------------------------ stepping
    def set_command(self, v: float, w: float) -> None:
        """Command body velocities (v, w) through the differential drive, within hardware limits.

        (v, w) is clipped, mapped to the two wheel speeds, each wheel speed clipped to what the
        robot's v_limit allows, and mapped back: what the base servos track is what the wheels
        would drive. After an episode has ended the robot is held still until the next reset.
        The realism model's slip takes a share of each wheel's speed and its gains scale what the
        servos track.
        """
        rc, base = self.config.robot, self.realism.base
        self._command = (v, w)
        if self.done:
            v = w = 0.0
        v = min(max(v, -rc.v_limit), rc.v_limit)
        w = min(max(w, -rc.w_limit), rc.w_limit)
        half = rc.wheel_separation / 2.0
        wheel_max = rc.v_limit / rc.wheel_radius
        left = min(max((v - w * half) / rc.wheel_radius, -wheel_max), wheel_max)
        right = min(max((v + w * half) / rc.wheel_radius, -wheel_max), wheel_max)
        if base.slip_std:
            slip = np.minimum(np.abs(self._rng.normal(0.0, base.slip_std, 2)), 0.9)
            self._slip = (float(slip[0]), float(slip[1]))
            left, right = left * (1.0 - slip[0]), right * (1.0 - slip[1])
        self.data.ctrl[0] = base.gain_v * rc.wheel_radius * (left + right) / 2.0
        self.data.ctrl[1] = 0.0
        self.data.ctrl[2] = base.gain_w * rc.wheel_radius * (right - left) / (2.0 * half)

    def advance(self, n_physics_steps: int) -> None:
        """Step the physics ``n_physics_steps`` times, watching for wall contact every odom period."""
        left = n_physics_steps
        while left > 0:
            if self._window is not None:
                self._window.follow(float(self.data.qpos[0]), float(self.data.qpos[1]))
            chunk = min(left, self.steps_per_odom)
            mujoco.mj_step(self.model, self.data, chunk)
            left -= chunk
            if self.touching_wall():
                self._contact = True

    def step(self, v: float, w: float) -> StepResult:
        """One control period under command (v, w): physics, lidar, and the episode's event.

        With the realism model the previous command holds for the latency, and the period is
        jittered by whole physics steps.
        """
        steps = self.steps_per_control
        jitter = self.realism.lidar.period_jitter
        if jitter:
            steps = max(1, int(round(steps * (1.0 + self._rng.normal(0.0, jitter)))))
        late = min(self._latency_steps, steps)
        if late:
            self.set_command(*self._command)
            self.advance(late)
        self.set_command(v, w)
        self.advance(steps - late)
        return self.end_period()

    def observe(self) -> StepResult:
        """Sense without counting a step or deciding an event (the observation after a reset)."""
        ranges = self.cast_lidar()
        return self._result(self._published(ranges), min_valid_range(ranges), None, None)

    def observe_odom(self) -> StepResult:
        """Pose and velocity only (realtime odometry between scans); ``ranges`` is empty."""
        return self._result(np.zeros(0, dtype=np.float32), math.inf, None, None)

    def end_period(self) -> StepResult:
        """Close a control period: cast the lidar, count the step, decide the event.

        Collision (wall contact during the period, or the lidar rule), then goal, then time-out,
        on the true pose and the ideal ranges. Once an event has ended the episode, later periods
        report no new event.
        """
        ranges = self.cast_lidar()
        min_range = min_valid_range(ranges)
        event = cause = None
        if not self.done:
            self.step_count += 1
            x, y = self.data.qpos[0], self.data.qpos[1]
            if self._contact:
                event, cause = COLLISION, "contact"
            elif min_range < self.config.task.collision_range:
                event, cause = COLLISION, "lidar"
            elif self.goal is not None and math.hypot(self.goal[0] - x, self.goal[1] - y) < self.config.task.reach_radius:
                event = GOAL
            elif self.step_count >= self.max_steps:
                event = TIMEOUT
            if event is not None:
                self.done = True
                self.last_event = event
                self.set_command(0.0, 0.0)
        return self._result(self._published(ranges), min_range, event, cause)

    def _published(self, ranges: np.ndarray) -> np.ndarray:
        """The ranges the scan carries (the realism model's dropouts, blind zone and noise)."""
        return self._scan.corrupt(ranges, self._rng) if self._scan.corrupts else ranges

    def _result(self, ranges: np.ndarray, min_range: float, event: str | None,
                cause: str | None) -> StepResult:
        v, w = self.velocity()
        pose = self.pose()
        oc = self.realism.odom
        if self._odometry.active:
            dt, self._odom_time = self.time - self._odom_time, self.time
            pose = Pose(*self._odometry.update((pose.x, pose.y, pose.yaw), self._slip, dt, self._rng))
        if oc.twist_noise_w or oc.spike_prob:
            w = published_yaw_rate(w, oc, self._rng)
        return StepResult(self.time_ns, self.step_count, self._noisy(pose), v, w, ranges,
                          event, cause, min_range, self._scan_fields)

    # ------------------------------------------------------------------ sensors
    def cast_lidar(self) -> np.ndarray:
        """The ideal ranges (float32) counter-clockwise from the robot's front (360 by default, or
        the realism model's beams of this scan); no return reads inf."""
        if self._scan.varies:
            self._set_grid(*self._scan.geometry(self._rng))
        d = self.data
        origin = d.site_xpos[self._lidar_site].copy()
        yaw = float(d.qpos[2])
        cy, sy = math.cos(yaw), math.sin(yaw)
        np.subtract(self._beam_cos * cy, self._beam_sin * sy, out=self._ray_vec[:, 0])
        np.add(self._beam_sin * cy, self._beam_cos * sy, out=self._ray_vec[:, 1])
        lc = self.config.lidar
        walls = (self.model, d) if self._window is None else self._lidar_tiles.at(origin[0], origin[1])
        mujoco.mj_multiRay(*walls, origin, self._ray_vec.reshape(-1), self._geomgroup, 1, -1,
                           self._ray_geom, self._ray_dist, None, len(self._ray_geom), lc.range_max)
        ranges = self._ray_dist.astype(np.float32)
        ranges[(self._ray_geom < 0) | (self._ray_dist > lc.range_max)] = np.inf
        if lc.noise_std > 0:
            hit = np.isfinite(ranges)
            ranges[hit] += self._rng.normal(0.0, lc.noise_std, int(hit.sum())).astype(np.float32)
        return ranges

    def scan_message_fields(self) -> dict[str, float]:
        """The LaserScan fields (besides stamp and ranges) of the last scan."""
        return dict(self._scan_fields)

    def _noisy(self, pose: Pose) -> Pose:
        oc = self.config.odom
        if oc.xy_noise_std == 0 and oc.yaw_noise_std == 0:
            return pose
        n = self._rng.normal(0.0, 1.0, 3)
        return Pose(pose.x + oc.xy_noise_std * n[0], pose.y + oc.xy_noise_std * n[1],
                    pose.yaw + oc.yaw_noise_std * n[2])

    def touching_wall(self) -> bool:
        """True while the chassis is in contact with a wall."""
        return _chassis_in_contact(self.data, self._chassis)


class StartPoseError(ValueError):
    """A reset's start pose puts the robot into a wall."""


class GoalPoseError(StartPoseError):
    """A reset's goal lies where the robot does not fit, or where no way from the start leads."""


def _chassis_in_contact(data: mujoco.MjData, chassis: int) -> bool:
    n = data.ncon
    return n > 0 and bool(np.any(data.contact.geom[:n] == chassis))
