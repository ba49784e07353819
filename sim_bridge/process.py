"""Run ``hddpg sim`` as a child process (the trainer's embedded default, benchmarks and tests).

This module imports no mujoco: the simulator lives only in the child.
"""

from __future__ import annotations

from pathlib import Path

from hddpg.child import ChildCommand, ChildStartError
from hddpg.zenoh_link import free_port, loopback


class BridgeStartError(ChildStartError):
    """The child bridge exited or did not report ready in time; the message carries its stderr."""


class BridgeProcess(ChildCommand):
    """``hddpg sim`` in a child process listening on a loopback port of its own."""

    error = BridgeStartError

    def __init__(self, *, namespace: str = "sim", envs: int = 1, mode: str = "lockstep",
                 speed: float = 1.0, maze: str = "paper", scenario: int = 1, port: int | None = None,
                 extra_args: tuple[str, ...] = (), log_path: str | Path | None = None,
                 world: str | None = None) -> None:
        """Describe the child (in ``world``, a world file, map or ``random:SEED``, when given, else
        in ``maze``); ``log_path`` collects its stderr (a temp file by default)."""
        self.port = port or free_port()
        self.namespace = namespace
        super().__init__(["sim", "--json", "--listen", self.endpoint, "--namespace", namespace, "--envs", str(envs),
                          "--mode", mode, "--speed", str(speed), *(("--world", world) if world else ("--maze", maze)),
                          "--scenario", str(scenario),
                          "--exit-with-parent", *extra_args], log_path=log_path)

    @property
    def endpoint(self) -> str:
        """The loopback endpoint the child listens on."""
        return loopback(self.port)

    def __enter__(self) -> "BridgeProcess":
        self.start()
        return self
