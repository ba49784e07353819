"""The Zenoh key layout.

Two layouts carry ROS 2 topics:

* ``bridge`` (the default): what ``zenoh-bridge-ros2dds`` produces, the topic name without its
  leading slash under an optional namespace: ``scan``, ``tb3_0/scan``, ``sim/0/cmd_vel``.
* ``rmw``: what ``rmw_zenoh`` uses, ``<domain>/<topic>/<pkg>::msg::dds_::<Type>_/<RIHS01 hash>``.

Our own control keys (reset, maze, events, stats) live under ``<namespace>/sim/``.
"""

from __future__ import annotations

STANDARD_TOPICS: dict[str, str] = {
    "scan": "sensor_msgs/msg/LaserScan",
    "odom": "nav_msgs/msg/Odometry",
    "cmd_vel": "geometry_msgs/msg/Twist",
    "goal_pose": "geometry_msgs/msg/PoseStamped",
    "clock": "rosgraph_msgs/msg/Clock",
    "tf": "tf2_msgs/msg/TFMessage",
    "tf_static": "tf2_msgs/msg/TFMessage",
    "map": "nav_msgs/msg/OccupancyGrid",
}
"""Message type of each standard TurtleBot topic, by topic name."""

SIM_RESET = "sim/reset"
SIM_MAZE = "sim/maze"
SIM_EVENTS = "sim/events"
SIM_STATS = "sim/stats"
SIM_ALIVE = "sim/alive"
QUERY_TIMEOUT = "timeout"
"""Selector parameter of a sim query giving its client's timeout in seconds (``sim/reset?timeout=5``):
the bridge does not apply a reset its client has given up on."""
SIM_GOAL = "sim/goal"
POLICY_SUBGOAL = "policy/subgoal"
POLICY_MARKERS = "policy/markers"

OWN_TYPED_KEYS: dict[str, str] = {
    SIM_GOAL: "geometry_msgs/msg/PoseStamped",
    POLICY_SUBGOAL: "geometry_msgs/msg/PoseStamped",
    POLICY_MARKERS: "visualization_msgs/msg/MarkerArray",
}
"""Message type of our own ROS-typed keys (the episode's goal, the server's subgoal and markers)."""


def join(namespace: str, name: str) -> str:
    """Join a namespace and a relative key, dropping empty parts and stray slashes."""
    parts = [p for p in (namespace.strip("/"), name.strip("/")) if p]
    return "/".join(parts)


def env_namespaces(namespace: str, envs: int) -> list[str]:
    """Namespaces of ``envs`` environments: ``[ns]`` for one, ``[ns/0, ..., ns/N-1]`` for more."""
    if envs < 1:
        raise ValueError(f"envs must be >= 1, got {envs}")
    if envs == 1:
        return [namespace.strip("/")]
    return [join(namespace, str(i)) for i in range(envs)]


def rmw_type_name(typename: str) -> str:
    """``geometry_msgs/msg/Twist`` -> ``geometry_msgs::msg::dds_::Twist_`` (rmw_zenoh mangling)."""
    pkg, kind, name = typename.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def rmw_key(domain: int, topic: str, typename: str, type_hash: str) -> str:
    """The rmw_zenoh key of a topic: ``<domain>/<topic>/<mangled type>/<RIHS01 hash>``."""
    return f"{domain}/{topic.strip('/')}/{rmw_type_name(typename)}/{type_hash}"


def parse_rmw_key(key: str) -> tuple[int, str, str, str] | None:
    """Split an rmw_zenoh key into (domain, topic, ROS type name, hash), or None if it is not one."""
    parts = key.split("/")
    if len(parts) < 4 or not parts[0].isdigit() or not parts[-1].startswith("RIHS01_"):
        return None
    mangled = parts[-2]
    pieces = mangled.split("::")
    if len(pieces) != 4 or pieces[2] != "dds_" or not pieces[3].endswith("_"):
        return None
    typename = f"{pieces[0]}/{pieces[1]}/{pieces[3][:-1]}"
    return int(parts[0]), "/".join(parts[1:-2]), typename, parts[-1]
