"""Configuration of the simulator and the bridge (``sim_bridge/configs/default.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass, field

from hddpg.config import option


@dataclass
class PhysicsConfig:
    timestep: float = option(0.005, "MuJoCo physics step (s); SPEC asks for 2-5 ms", min=0.001, max=0.01)
    control_period: float = option(0.2, "simulated time per environment step and lidar period (s)",
                                   min=0.01, max=2.0)
    odom_period: float = option(0.05, "odometry period in realtime mode (s); divides control_period",
                                min=0.005, max=1.0)


@dataclass
class RobotConfig:
    wheel_radius: float = option(0.033, "wheel radius (m)", min=0.01, max=0.2)
    wheel_separation: float = option(0.287, "distance between the wheels (m)", min=0.05, max=1.0)
    v_limit: float = option(0.26, "hardware limit of the forward speed magnitude (m/s); commands are clipped",
                            min=0.01, max=2.0)
    w_limit: float = option(1.82, "hardware limit of the yaw rate magnitude (rad/s); commands are clipped",
                            min=0.01, max=10.0)


@dataclass
class LidarConfig:
    beams: int = option(360, "beams per scan, counter-clockwise from the robot's front", min=1, max=4096)
    range_min: float = option(0.12, "range_min field of the LaserScan (m)", min=0.0, max=1.0)
    range_max: float = option(3.5, "maximum range; farther returns read as inf (m)", min=0.2, max=100.0)
    noise_std: float = option(0.0, "Gaussian noise on each range (m), seeded by the reset seed", min=0.0)
    noise_per_m: float = option(0.0, "realism (lidar): Gaussian range noise growing with the range (m per m)",
                                min=0.0, max=0.2)
    per_revolution_std: float = option(0.0, "realism (lidar): scan-to-scan spread of the beams per revolution "
                                            "(a spinning lidar's motor speed); each scan's increment is "
                                            "2 pi / (beams + N(0, this))", min=0.0, max=20.0)
    random_phase: bool = option(False, "realism (lidar): the first beam's angle drawn uniformly within one "
                                       "increment, as a spinning lidar's")
    missing_beams: list[float] = option([], "realism (lidar): P(0, 1, 2, ... beams missing from a scan), split "
                                            "at random between its start and end; the rest of 1 - sum is a "
                                            "short scan (short_scan_missing); empty: every scan is whole",
                                        min=0.0, max=1.0)
    short_scan_missing: list[int] = option([], "realism (lidar): a short scan misses a uniform number of beams "
                                               "in [low, high]", min=0)
    dropout_prob: float = option(0.0, "realism (lidar): share of ranges with no return", min=0.0, max=0.9)
    dropout_run: float = option(1.0, "realism (lidar): mean length (beams) of a run of dropouts along the scan "
                                     "(1: independent beams)", min=1.0, max=50.0)
    dropout_value: str = option("nan", "realism (lidar): what a dropout reads", choices=("nan", "inf", "zero"))
    blind_range: float = option(0.0, "realism (lidar): returns closer than this read as dropouts (m; LDS-02: "
                                     "0.16)", min=0.0, max=1.0)
    scan_period: float = option(0.0, "realtime mode: a scan every this many seconds of sim time, whatever the "
                                     "control period (0: one per control period; the LDS-02 of the real bags: "
                                     "0.09, about 11 Hz); a whole number of physics steps", min=0.0, max=2.0)
    period_jitter: float = option(0.0, "realism (lidar): relative spread of the scan period; a lockstep step "
                                       "lasts control_period * (1 + N(0, this)), in whole physics steps",
                                  min=0.0, max=0.5)


@dataclass
class OdomConfig:
    xy_noise_std: float = option(0.0, "Gaussian noise on the published x and y (m)", min=0.0)
    yaw_noise_std: float = option(0.0, "Gaussian noise on the published yaw (rad)", min=0.0)
    scale_error_std: float = option(0.0, "realism (odometry): the odometry's distance scale error at the "
                                         "episode's start, N(0, this)", min=0.0, max=0.2)
    scale_walk: float = option(0.0, "realism (odometry): random walk of that scale error, std per sqrt(m) "
                                    "travelled", min=0.0, max=0.2)
    heading_walk: float = option(0.0, "realism (odometry): random walk of the odometry heading (the gyro's), "
                                      "rad per sqrt(s)", min=0.0, max=0.5)
    twist_noise_w: float = option(0.0, "realism (odometry): Gaussian noise on the published yaw rate (rad/s)",
                                  min=0.0, max=1.0)
    spike_prob: float = option(0.0, "realism (odometry): share of messages whose yaw rate is a bogus spike",
                               min=0.0, max=0.1)
    spike_rate: float = option(125.0, "realism (odometry): size of such a spike (rad/s, random sign)",
                               min=0.0, max=1000.0)


@dataclass
class BaseConfig:
    latency: float = option(0.0, "realism (response): a command takes effect this long after it arrives (s; "
                                 "lockstep: at most one control period, the previous command holds until then)",
                            min=0.0, max=2.0)
    time_constant_v: float = option(0.0, "realism (response): first-order lag of the forward speed (s; 0: "
                                         "none)", min=0.0, max=2.0)
    time_constant_w: float = option(0.0, "realism (response): first-order lag of the yaw rate (s; 0: none)",
                                    min=0.0, max=2.0)
    gain_v: float = option(1.0, "realism (response): steady-state forward speed per commanded one",
                           min=0.1, max=2.0)
    gain_w: float = option(1.0, "realism (response): steady-state yaw rate per commanded one", min=0.1, max=2.0)
    slip_std: float = option(0.0, "realism (slip): each wheel loses |N(0, this)| of its speed to slip, drawn "
                                  "per command; the wheel odometry does not see it", min=0.0, max=0.5)


@dataclass
class RealismConfig:
    parts: list[str] = option(["lidar", "odometry", "response", "slip"],
                              "realism parts in force; the keys of a part not listed keep their defaults "
                              "(sim_bridge/realism.py lists each part's keys)",
                              choices=("lidar", "odometry", "response", "slip"))


@dataclass
class TaskConfig:
    collision_range: float = option(0.13, "l_a: a scan minimum below this is a collision (m)", min=0.0)
    reach_radius: float = option(0.2, "l_b: the goal closer than this is reached (m)", min=0.01)


@dataclass
class WallConfig:
    thickness: float = option(0.1, "wall thickness (m)", min=0.01, max=0.5)
    height: float = option(0.5, "wall height (m)", min=0.2, max=3.0)


@dataclass
class SimConfig:
    """Everything tunable about the simulated world and robot."""

    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    odom: OdomConfig = field(default_factory=OdomConfig)
    base: BaseConfig = field(default_factory=BaseConfig)
    realism: RealismConfig = field(default_factory=RealismConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    walls: WallConfig = field(default_factory=WallConfig)
