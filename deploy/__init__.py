"""What a robot computer needs to run the policies: ``hddpg deploy pack`` builds a tarball
(bundle, serve config, systemd unit, Zenoh client config, install script, the project's wheel)
and ``hddpg deploy check`` verifies one. Importing this package needs neither torch nor mujoco.
"""

__all__: list[str] = []
