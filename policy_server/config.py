"""Configuration of the policy server (``policy_server/configs/default.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass, field

from hddpg.config import option


@dataclass
class LocalizeConfig:
    """Scan-to-map correction of the odometry's drift (:mod:`policy_server.localizer`)."""

    mode: str = option("auto", "correct the odometry against the map by a scan-to-map match and publish the "
                               "map -> odom it finds on tf: 'auto' does once a map has come and as long as no "
                               "map -> odom comes from the robot on tf (AMCL, slam_toolbox); 'always' (the robot "
                               "stays stopped, state 'no_map', until the map comes); 'never'",
                       choices=("auto", "always", "never"))
    map_key: str = option("map", "key of the nav_msgs/msg/OccupancyGrid, under the namespace (latched: a map "
                                 "published before the server started is fetched), in frame 'map'")
    stride: int = option(2, "match every stride-th valid beam", min=1)
    iterations: int = option(6, "Gauss-Newton steps per scan", min=1)
    inlier_distance: float = option(0.10, "beam endpoints farther than this from the walls (m) are left out",
                                    min=0.01)
    min_inliers: float = option(0.6, "a match counts only when this share of the valid beams ends on walls",
                                min=0.0, max=1.0)
    max_rms: float = option(0.03, "a match counts only when its inliers lie this close to the walls (RMS, m)",
                            min=0.001)
    max_step: float = option(0.15, "a match that moves the pose farther than this (m) from the corrected "
                                   "odometry is refused", min=0.0)
    prior_sigma: float = option(0.05, "the prior's spread (m, rad): it holds what a scan cannot see, such as "
                                      "the position along a corridor", min=0.001)
    gain: float = option(0.5, "share of each accepted match taken into the correction", min=0.01, max=1.0)


@dataclass
class SightConfig:
    """The subgoal filter on the map (:mod:`policy_server.subgoal_sight`)."""

    mode: str = option("auto", "replace a subgoal whose straight way crosses a wall on the map by its clear part "
                               "(hddpg/sight.py): 'auto' does for bundles trained with hierarchy.subgoal_test, "
                               "'always' for any hierarchical bundle, 'never' does not; while on, the map on localize.map_key is needed and "
                               "the robot stays stopped until it comes (state 'no_map')",
                       choices=("auto", "always", "never"))
    clearance: float = option(0.35, "a subgoal must lie this far from the walls' surface, and its way stay as far, "
                                    "or as far as the robot already is (m); under 'auto' a bundle's own "
                                    "hierarchy.subgoal_clearance less 0.05 m (half the paper maze's walls) "
                                    "replaces it", min=0.0)


@dataclass
class GuardConfig:
    """The collision guard on the forward speed (:mod:`hddpg.guard`)."""

    mode: str = option("auto", "cap the forward speed from the scan's points in the path ahead: 'auto' as the "
                               "bundle was trained (task.guard_stop; no guard for bundles trained without), "
                               "'always' with the values below for any bundle, 'never' not at all",
                       choices=("auto", "always", "never"))
    stop: float = option(0.3, "'always': the forward speed is capped at 0 when the nearest scan point in the path "
                              "ahead is this close (m, from the scanner)", min=0.01)
    slow: float = option(0.6, "'always': the cap rises linearly to the full speed at this distance (m)", min=0.01)
    half_width: float = option(0.2, "'always': half the width of the path watched (m)", min=0.01)


@dataclass
class RobotConfig:
    """The robot's body, as the collision monitor and the localiser see it."""

    footprint: list[float] = option([-0.2045, 0.0765, -0.153, 0.153],
                                    "the body's outline in base_footprint: [x_min, x_max, y_min, y_max] (m; "
                                    "TurtleBot3 Waffle: 0.281 x 0.306 m, its centre 0.064 m behind the wheel axis)")
    lidar_x: float = option(-0.064, "the lidar's position ahead of base_footprint (m; TurtleBot3 Waffle: 0.064 "
                                    "behind)")


@dataclass
class MonitorConfig:
    """The collision monitor on the raw scan and the footprint (:mod:`policy_server.collision_monitor`)."""

    enabled: bool = option(True, "slow down or stop every command (the policy's and the recoveries') that would "
                                 "bring the body within the margin of a scan point")
    time_before_collision: float = option(1.0, "a command is scaled down so that, kept up, it would bring the body "
                                               "to the margin no sooner than this (s)", min=0.05)
    margin: float = option(0.04, "the distance (m) the body keeps from every scan point", min=0.0)
    min_scale: float = option(0.1, "below this share of the command the robot stops instead", min=0.0, max=1.0)


@dataclass
class RecoveryConfig:
    """The progress checker and the recoveries (:mod:`policy_server.recovery`)."""

    enabled: bool = option(True, "no progress toward the goal for progress_timeout starts a recovery; after "
                                 "max_recoveries the goal is aborted with its reason")
    progress_timeout: float = option(15.0, "seconds of robot time without progress that start a recovery", min=0.5)
    min_progress: float = option(0.3, "progress is the distance to the goal (geodesic on the map when there is one) "
                                      "falling by this much (m) below its best", min=0.01)
    blocked_timeout: float = option(2.0, "seconds of robot time held still away from the goal (the collision "
                                         "monitor stopped the policy's commands, or the policy asked for no "
                                         "motion) that start an escape: the slow motion the monitor finds that "
                                         "ends farthest from the scan's points, for a second", min=0.2)
    max_recoveries: int = option(5, "recoveries without progress before the goal is aborted", min=0)
    behaviours: list[str] = option(["map_subgoal", "map_drive", "back_up", "spin", "replan"],
                                   "the recoveries for no progress, in the order they are tried, cycling: "
                                   "map_subgoal (follow the map's shortest path for the rest of this goal: the "
                                   "high level leads again at the next goal; needs a map, else a replan), back_up "
                                   "(reverse "
                                   "within the free space the scan shows), spin (turn toward the most open "
                                   "side), replan (ask the high level again), map_drive (turn to where the "
                                   "map's shortest path leads within the subgoal radius and drive straight there "
                                   "at map_drive_speed, without the policy; needs a map, else a replan)")
    guided_steps: int = option(25, "while a map_subgoal recovery leads, a new subgoal every this many steps (or "
                                   "when one is reached)", min=1)
    back_up_distance: float = option(0.25, "how far back_up reverses (m)", min=0.0)
    back_up_speed: float = option(0.08, "back_up's speed (m/s)", min=0.01)
    spin_angle: float = option(1.57, "how far spin turns (rad)", min=0.0)
    spin_speed: float = option(0.8, "spin's turn rate (rad/s)", min=0.05)
    map_drive_speed: float = option(0.1, "map_drive's forward speed (m/s)", min=0.01)


@dataclass
class MapConfig:
    """What the server accepts on map and how it checks goals and scans against it."""

    max_cells: int = option(4_000_000, "maps with more cells are refused (the digest's memory and time are "
                                       "bounded by this: 100 x 100 m at 0.05 m)", min=1)
    min_resolution: float = option(0.01, "maps finer than this (m per cell) are refused", min=1e-4)
    clearance: float = option(0.2, "a goal must lie this far from walls and unknown space (m; the Waffle's half "
                                   "width and a margin)", min=0.0)
    unknown_is_wall: bool = option(True, "unknown cells (-1) count as walls for goals, sight and paths")
    goal_policy: str = option("refuse", "a goal the map rules out (in a wall, too near one, or unreachable): "
                                        "'refuse' it with the reason, or 'nearest' move it to the nearest free point "
                                        "reachable from the robot", choices=("refuse", "nearest"))
    agreement_window: int = option(25, "scans over which the scan's agreement with the map is judged", min=1)
    min_agreement: float = option(0.7, "below this share of scan points lying on the map's walls, over the whole "
                                       "window, the map disagrees with the world (the paper maze's own map: 0.97 "
                                       "and more under the realism preset; moved by 1 m, mirrored or turned: 0.62 "
                                       "and less)", min=0.0, max=1.0)
    on_disagreement: str = option("stop", "what a map that disagrees with the scans makes the server do: 'stop' "
                                          "(state 'map_mismatch', stopped until the scans agree again) or 'ignore' "
                                          "(drive without the map: odometry pose, no subgoal filter)",
                                  choices=("stop", "ignore"))


@dataclass
class ServeConfig:
    """Safety and reporting settings of ``hddpg serve``."""

    stale_after: float = option(0.5, "no fresh scan or odometry for this long (s): publish zero, report stale",
                                min=0.01)
    watchdog_period: float = option(0.05, "how often the watchdog checks freshness (s)", min=0.001)
    status_period: float = option(0.5, "status is published at least this often (s)", min=0.01)
    spike_speed: float = option(1.5, "odometry implying a faster motion (m/s) is a spike: skipped", min=0.0)
    spike_rate: float = option(10.0, "odometry whose twist magnitude exceeds this (rad/s or m/s) is a spike: skipped",
                               min=0.0)
    odom_confirm: int = option(3, "consecutive consistent odometry messages that make a jump a new origin "
                                  "(a reset or a restart): the pose is re-acquired", min=2)
    odom_max_gap: float = option(1.0, "odometry whose stamp advanced this much more (s) than its arrival time "
                                      "did is a jump", min=0.01)
    arrival_margin: float = option(0.05, "the server stops at the goal only when its odometry puts it this much "
                                         "(m) inside the reach radius l_b: odometry is off by centimetres, and a "
                                         "stop just outside l_b never arrives (0: stop at l_b)", min=0.0)
    max_v: float = option(0.26, "the robot's hardware limit on |v| (m/s): every command is clamped to it, "
                                "whatever the bundle says (TurtleBot3 Waffle: 0.26)", min=0.0)
    max_w: float = option(1.82, "the robot's hardware limit on |w| (rad/s): every command is clamped to it "
                                "(TurtleBot3 Waffle: 1.82)", min=0.0)
    workspace: list[float] = option([], "goals must lie in [x_min, x_max, y_min, y_max] "
                                        "(empty: the bundle's training workspace)")
    low_frame_span: float = option(7.0, "the low level reads the subgoal and the goal in map coordinates while both "
                                        "lie within this much (m) of the map's origin on each axis, where the bundles' "
                                        "low levels were trained; beyond, in a frame placed on the robot at each new "
                                        "subgoal, the goal brought within it (hddpg/low_frame.py)", min=0.01)
    latency_window: int = option(10_000, "scans over which latency percentiles are reported", min=1)
    control_period: float = option(0.2, "the policy steps once per this much robot time (s), on the newest scan and "
                                        "odometry, whatever the scan rate; the bundles were trained at 0.2 s",
                                   min=0.01)
    goal_frames: list[str] = option(["map", "odom"], "goal_pose is taken in these frames; 'map' goals need a "
                                                     "map -> odom (the server's localiser, the robot's tf, or "
                                                     "tf_static); goals in other frames are refused")
    cmd_type: str = option("twist", "message published on cmd_vel: geometry_msgs Twist, or TwistStamped "
                                    "(ROS 2 Jazzy robots)", choices=("twist", "twist_stamped"))
    quiet_warning: float = option(3.0, "no scan for this long (s): warn on the console, naming the key, and "
                                       "send a zero command (which wakes a lockstep sim)", min=0.1)
    trusted_key: str = option("", "ed25519 public key (PEM): serve only bundles signed by it "
                                  "(empty: any bundle whose SHA256SUMS matches)")
    robot: RobotConfig = field(default_factory=RobotConfig)
    monitor: MonitorConfig = field(default_factory=MonitorConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    map: MapConfig = field(default_factory=MapConfig)
    localize: LocalizeConfig = field(default_factory=LocalizeConfig)
    sight: SightConfig = field(default_factory=SightConfig)
    guard: GuardConfig = field(default_factory=GuardConfig)
