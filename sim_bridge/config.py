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


@dataclass
class OdomConfig:
    xy_noise_std: float = option(0.0, "Gaussian noise on the published x and y (m)", min=0.0)
    yaw_noise_std: float = option(0.0, "Gaussian noise on the published yaw (rad)", min=0.0)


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
    task: TaskConfig = field(default_factory=TaskConfig)
    walls: WallConfig = field(default_factory=WallConfig)
