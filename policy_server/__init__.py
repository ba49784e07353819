"""The lightweight policy server: ONNX policies on any TurtleBot feed, over Zenoh.

It imports neither torch nor mujoco (a test proves it): onnxruntime, numpy, zenoh and the shared
wire package only, so a robot computer installs it with ``pip install 'hddpg-tb3[serve]'``.

- :mod:`policy_server.bundle`: load and verify a bundle (hashes against the manifest).
- :mod:`policy_server.controller`: the navigation logic, transport-free (also used offline).
- :mod:`policy_server.feeds`: the key layouts of ``zenoh-bridge-ros2dds`` and ``rmw_zenoh``.
- :mod:`policy_server.server`: the Zenoh wiring; :mod:`policy_server.cli`: ``hddpg serve``.
"""

__all__: list[str] = []
