"""Configuration of the policy server (``policy_server/configs/default.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass, field

from hddpg.config import option


@dataclass
class LocalizeConfig:
    """Scan-to-map correction of the odometry's drift (:mod:`policy_server.localizer`)."""

    enabled: bool = option(False, "correct the odometry against the map: the pose the policies, the arrival stop "
                                  "and the status use is the odometry moved by a scan-to-map match (needs the "
                                  "map on map_key; until it comes the robot stays stopped, state 'no_map')")
    map_key: str = option("map", "key of the nav_msgs/msg/OccupancyGrid, under the namespace (latched: a map "
                                 "published before the server started is fetched); its frame is the odometry's "
                                 "at the start")
    lidar_x: float = option(-0.064, "the lidar's position ahead of base_footprint (m; TurtleBot3 Waffle: 0.064 "
                                    "behind)")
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
                                    "or as far as the robot already is (m; training's 0.40 m from the centre "
                                    "lines of 0.1 m walls)", min=0.0)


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
    latency_window: int = option(10_000, "scans over which latency percentiles are reported", min=1)
    goal_frame: str = option("odom", "goal_pose is taken in this frame only (the odometry's); others are refused")
    cmd_type: str = option("twist", "message published on cmd_vel: geometry_msgs Twist, or TwistStamped "
                                    "(ROS 2 Jazzy robots)", choices=("twist", "twist_stamped"))
    quiet_warning: float = option(3.0, "no scan for this long (s): warn on the console, naming the key, and "
                                       "send a zero command (which wakes a lockstep sim)", min=0.1)
    trusted_key: str = option("", "ed25519 public key (PEM): serve only bundles signed by it "
                                  "(empty: any bundle whose SHA256SUMS matches)")
    localize: LocalizeConfig = field(default_factory=LocalizeConfig)
    sight: SightConfig = field(default_factory=SightConfig)
    guard: GuardConfig = field(default_factory=GuardConfig)
