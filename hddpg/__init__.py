"""HDDPG maze navigation: the shared wire contract of the stack.

This package is the one piece every part of the stack imports: the Zenoh key layout
(:mod:`hddpg.keys`), the ROS 2 message codecs (:mod:`hddpg.messages`), the scan adapter and
observation builder (:mod:`hddpg.observation`), the task geometry and reward tables
(:mod:`hddpg.task`), the policy bundle's manifest (:mod:`hddpg.manifest`), the common Zenoh
command-line flags (:mod:`hddpg.zenoh_link`), YAML configuration (:mod:`hddpg.config`) and the
``hddpg`` command line (:mod:`hddpg.cli`).
It depends on numpy, pyyaml, rosbags and eclipse-zenoh only: never on torch or mujoco.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
