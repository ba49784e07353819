"""What RViz and Foxglove need to draw a simulated robot: frames, the world as a map, the goal.

Keys of one environment under namespace ``ns`` (the ``zenoh-bridge-ros2dds`` layout, so a ROS 2
machine running the bridge sees ordinary topics):

| key            | type                          | when                                        |
|----------------|-------------------------------|---------------------------------------------|
| `ns/tf`        | tf2_msgs/msg/TFMessage        | with each odometry: `odom` -> `base_footprint` (while subscribed) |
| `ns/tf_static` | tf2_msgs/msg/TFMessage        | once: `map` -> `odom`, `base_footprint` -> `base_scan` |
| `ns/map`       | nav_msgs/msg/OccupancyGrid    | once: the world's grid, in frame `map`      |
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

import zenoh

from hddpg import keys
from hddpg.messages import FrameTransform, encode_goal, encode_grid, encode_tf
from hddpg.world import World
from hddpg.zenoh_link import declare_latched_publisher
from sim_bridge.maze import Maze, maze_world
from sim_bridge.simulator import MazeSim, StepResult


def world_map_message(world: World, stamp: int = 0) -> bytes:
    """The world's grid as the ``nav_msgs/msg/OccupancyGrid`` map_server would publish on ``map``:
    its own cells (-1, 0 to 100), resolution and origin (with its yaw), frame ``map``."""
    x, y, yaw = world.origin
    return encode_grid(stamp, world.cells, resolution=world.resolution, origin=(x, y), yaw=yaw)


def map_message(maze: Maze, thickness: float, stamp: int = 0) -> bytes:
    """The maze's walls as the ``nav_msgs/msg/OccupancyGrid`` the sim publishes on ``map``."""
    return world_map_message(maze_world(maze, thickness), stamp)


def static_transforms(sim: MazeSim) -> list[FrameTransform]:
    """``map`` -> ``odom`` (identity) and ``base_footprint`` -> ``base_scan`` at the model's lidar site."""
    x, y, z = (float(v) for v in sim.model.site("lidar").pos)
    return [FrameTransform("map", "odom", 0.0, 0.0), FrameTransform("base_footprint", "base_scan", x, y, z)]


class SimVisuals:
    """The visualisation keys of one environment: declare, publish the latched ones, then ``tf``
    with each odometry and the goal at each reset."""

    def __init__(self, session: zenoh.Session, namespace: str, sim: MazeSim) -> None:
        join = keys.join
        # A viewer never slows the simulation: tf drops rather than blocks under congestion.
        self._tf = session.declare_publisher(join(namespace, "tf"), congestion_control=zenoh.CongestionControl.DROP)
        self._latched = {name: declare_latched_publisher(session, join(namespace, name))
                         for name in ("tf_static", "map", keys.SIM_GOAL)}
        self.world(sim)

    def world(self, sim: MazeSim) -> None:
        """The sim's world on ``map`` and its static transforms (again after a reset switched worlds)."""
        stamp = sim.time_ns
        self._latched["tf_static"].put(encode_tf(stamp, static_transforms(sim)))
        self._latched["map"].put(world_map_message(sim.world, stamp))

    def odometry(self, r: StepResult) -> None:
        """``odom`` -> ``base_footprint`` at the pose the odometry of ``r`` carries."""
        if not self._tf.matching_status.matching:  # no viewer: neither encoded nor sent
            return
        p = r.pose
        self._tf.put(encode_tf(r.time_ns, [FrameTransform("odom", "base_footprint", p.x, p.y, 0.0, p.yaw)]))

    def goal(self, stamp: int, goal: tuple[float, float]) -> None:
        """The episode's goal as a PoseStamped in ``odom``."""
        self._latched[keys.SIM_GOAL].put(encode_goal(stamp, *goal))

    def close(self) -> None:
        self._tf.undeclare()
        for pub in self._latched.values():
            pub.undeclare()
