"""What RViz and Foxglove need to draw a simulated robot: frames, the maze as a map, the goal.

Keys of one environment under namespace ``ns`` (the ``zenoh-bridge-ros2dds`` layout, so a ROS 2
machine running the bridge sees ordinary topics):

| key            | type                          | when                                        |
|----------------|-------------------------------|---------------------------------------------|
| `ns/tf`        | tf2_msgs/msg/TFMessage        | with each odometry: `odom` -> `base_footprint` |
| `ns/tf_static` | tf2_msgs/msg/TFMessage        | once: `map` -> `odom`, `base_footprint` -> `base_scan` |
| `ns/map`       | nav_msgs/msg/OccupancyGrid    | once: the maze's walls, in frame `map`      |
| `ns/sim/goal`  | geometry_msgs/msg/PoseStamped | at each reset: the episode's goal, in `odom` |

The frames follow REP-105: the simulator's odometry is ground truth (plus optional noise) with its
origin at the maze's centre, so `map` -> `odom` is the identity; the lidar is where the robot
model mounts it (the `lidar` site of ``assets/turtlebot3_waffle.xml``, 0.064 m behind
`base_footprint`). The latched keys (`tf_static`, `map`, `sim/goal`) are Zenoh advanced
publishers with a one-sample cache, as ``zenoh-bridge-ros2dds`` bridges transient-local topics:
a late joiner declared with history (:func:`hddpg.zenoh_link.declare_latched_subscriber`) gets
the last sample.
"""

from __future__ import annotations

import math

import numpy as np
import zenoh

from hddpg import keys
from hddpg.messages import FrameTransform, encode_goal, encode_grid, encode_tf
from hddpg.zenoh_link import declare_latched_publisher
from sim_bridge.maze import Maze
from sim_bridge.simulator import MazeSim, StepResult

MAP_RESOLUTION = 0.05
"""Metres per occupancy cell (5 cm: a 0.1 m wall is two cells thick)."""
MAP_MARGIN = 0.1
"""The map reaches this far beyond the maze's outer boundary, so outer walls are whole."""
OCCUPIED, FREE = 100, 0


def occupancy(maze: Maze, thickness: float, resolution: float = MAP_RESOLUTION,
              margin: float = MAP_MARGIN) -> tuple[np.ndarray, tuple[float, float]]:
    """The maze's walls rasterised: int8 cells (row 0 at the lowest y), OCCUPIED where a cell's
    centre lies within a wall box (``thickness`` wide), and the world (x, y) of cell (0, 0)'s corner."""
    if resolution <= 0:
        raise ValueError(f"map resolution must be > 0 m, got {resolution}")
    x_min, x_max, y_min, y_max = maze.bounds
    ox, oy = x_min - margin, y_min - margin
    cols = int(math.ceil((x_max - x_min + 2 * margin) / resolution - 1e-9))
    rows = int(math.ceil((y_max - y_min + 2 * margin) / resolution - 1e-9))
    cx = ox + (np.arange(cols) + 0.5) * resolution
    cy = oy + (np.arange(rows) + 0.5) * resolution
    gx, gy = np.meshgrid(cx, cy)
    walls = np.zeros((rows, cols), dtype=bool)
    half = thickness / 2
    for x0, y0, x1, y1 in maze.wall_segments():
        walls |= ((gx >= min(x0, x1) - half) & (gx <= max(x0, x1) + half)
                  & (gy >= min(y0, y1) - half) & (gy <= max(y0, y1) + half))
    return np.where(walls, OCCUPIED, FREE).astype(np.int8), (ox, oy)


def map_message(maze: Maze, thickness: float, stamp: int = 0) -> bytes:
    """The maze's walls as the ``nav_msgs/msg/OccupancyGrid`` the sim publishes on ``map``."""
    cells, origin = occupancy(maze, thickness)
    return encode_grid(stamp, cells, resolution=MAP_RESOLUTION, origin=origin)


def static_transforms(sim: MazeSim) -> list[FrameTransform]:
    """``map`` -> ``odom`` (identity) and ``base_footprint`` -> ``base_scan`` at the model's lidar site."""
    x, y, z = (float(v) for v in sim.model.site("lidar").pos)
    return [FrameTransform("map", "odom", 0.0, 0.0), FrameTransform("base_footprint", "base_scan", x, y, z)]


class SimVisuals:
    """The visualisation keys of one environment: declare, publish the latched ones, then ``tf``
    with each odometry and the goal at each reset."""

    def __init__(self, session: zenoh.Session, namespace: str, sim: MazeSim, *, wall_thickness: float) -> None:
        join = keys.join
        # A viewer never slows the simulation: tf drops rather than blocks under congestion.
        self._tf = session.declare_publisher(join(namespace, "tf"), congestion_control=zenoh.CongestionControl.DROP)
        self._latched = {name: declare_latched_publisher(session, join(namespace, name))
                         for name in ("tf_static", "map", keys.SIM_GOAL)}
        stamp = sim.time_ns
        self._latched["tf_static"].put(encode_tf(stamp, static_transforms(sim)))
        self._latched["map"].put(map_message(sim.maze, wall_thickness, stamp))

    def odometry(self, r: StepResult) -> None:
        """``odom`` -> ``base_footprint`` at the pose the odometry of ``r`` carries."""
        p = r.pose
        self._tf.put(encode_tf(r.time_ns, [FrameTransform("odom", "base_footprint", p.x, p.y, 0.0, p.yaw)]))

    def goal(self, stamp: int, goal: tuple[float, float]) -> None:
        """The episode's goal as a PoseStamped in ``odom``."""
        self._latched[keys.SIM_GOAL].put(encode_goal(stamp, *goal))

    def close(self) -> None:
        self._tf.undeclare()
        for pub in self._latched.values():
            pub.undeclare()
