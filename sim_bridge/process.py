"""Run ``hddpg sim`` as a child process (the trainer's embedded default, benchmarks and tests).

This module imports neither mujoco nor zenoh: the simulator lives only in the child.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from hddpg.errors import HddpgError
from hddpg.zenoh_link import free_port, loopback


class BridgeStartError(HddpgError):
    """The child bridge exited or did not report ready in time; the message carries its stderr."""


class BridgeProcess:
    """``hddpg sim`` in a child process listening on a loopback port of its own."""

    def __init__(self, *, namespace: str = "sim", envs: int = 1, mode: str = "lockstep",
                 speed: float = 1.0, maze: str = "paper", scenario: int = 1, port: int | None = None,
                 extra_args: tuple[str, ...] = (), log_path: str | Path | None = None) -> None:
        """Describe the child; ``log_path`` collects its stderr (a temp file by default)."""
        self.port = port or free_port()
        self.namespace = namespace
        self.args = [sys.executable, "-m", "hddpg", "sim", "--json", "--listen", self.endpoint,
                     "--namespace", namespace, "--envs", str(envs), "--mode", mode,
                     "--speed", str(speed), "--maze", maze, "--scenario", str(scenario), "--exit-with-parent",
                     *extra_args]
        if log_path is None:
            fd, log_path = tempfile.mkstemp(prefix="hddpg-sim-", suffix=".log")
            os.close(fd)
        self.log_path = Path(log_path)
        self.proc: subprocess.Popen[str] | None = None
        self.ready: dict[str, Any] = {}

    @property
    def endpoint(self) -> str:
        """The loopback endpoint the child listens on."""
        return loopback(self.port)

    def start(self, timeout: float = 60.0) -> "BridgeProcess":
        """Start the child and wait for its ready line."""
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        with open(self.log_path, "a") as stderr:
            self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=stderr, text=True,
                                         env=env, start_new_session=True)
        deadline = time.monotonic() + timeout
        assert self.proc.stdout is not None
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise BridgeStartError(f"hddpg sim exited with code {self.proc.returncode}: "
                                       f"{self._stderr_tail()}")
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.2)
            if ready:
                line = self.proc.stdout.readline()
                if line.strip().startswith("{"):
                    info = json.loads(line)
                    if info.get("event") == "ready":
                        self.ready = info
                        return self
        self.stop()
        raise BridgeStartError(f"hddpg sim did not report ready within {timeout} s: {self._stderr_tail()}")

    def _stderr_tail(self) -> str:
        return self.log_path.read_text()[-2000:].strip() or "(no output)"

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout: float = 10.0) -> int | None:
        """SIGTERM the child (it closes Zenoh cleanly), SIGKILL after ``timeout``; its exit code."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout:
            self.proc.stdout.close()
        return self.proc.returncode

    def kill(self) -> None:
        """SIGKILL the child at once (fault-injection in tests)."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    def __enter__(self) -> "BridgeProcess":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
