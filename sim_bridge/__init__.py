"""The MuJoCo maze simulator of a TurtleBot3 Waffle, served over Zenoh as ROS 2 messages.

- :mod:`sim_bridge.maze`: the maze file format; :mod:`sim_bridge.maze_checks`: SPEC constraints.
- :mod:`sim_bridge.model`: MJCF of the scene; :mod:`sim_bridge.simulator`: physics, lidar, events.
- :mod:`sim_bridge.bridge`: the Zenoh server; :mod:`sim_bridge.process`: run it as a child process.
- :mod:`sim_bridge.render`: top-down pictures (``hddpg bench sim`` is :mod:`benches.sim`).

Importing this package imports neither mujoco nor zenoh; its modules do what they need.
"""

__all__: list[str] = []
