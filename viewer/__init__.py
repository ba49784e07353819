"""A live view of the stack without ROS: Zenoh keys forwarded to the Foxglove app over its
WebSocket protocol (``hddpg view``). Imports neither torch nor mujoco nor onnxruntime."""
