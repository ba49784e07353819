"""Configuration of the policy server (``policy_server/configs/default.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass

from hddpg.config import option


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
