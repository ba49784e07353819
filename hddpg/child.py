"""An ``hddpg`` subcommand in a child process that announces itself with a JSON ``ready`` line
(``hddpg sim --json``, ``hddpg serve --json``): started, waited for, stopped, its stderr kept.

This module imports neither mujoco nor zenoh nor torch.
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


class ChildStartError(HddpgError):
    """The child exited or did not report ready in time; the message carries its stderr."""


class ChildCommand:
    """``python -m hddpg ARGS`` (or another ``module``) in its own session (so that signals to the
    parent's group spare it)."""

    error: type[ChildStartError] = ChildStartError

    def __init__(self, args: list[str], *, log_path: str | Path | None = None, module: str = "hddpg") -> None:
        """Describe the child; ``log_path`` collects its stderr (a temp file by default)."""
        self.args = [sys.executable, "-m", module, *args]
        self.name = f"hddpg {args[0]}" if module == "hddpg" else module
        if log_path is None:
            fd, log_path = tempfile.mkstemp(prefix=f"{self.name.replace(' ', '-')}-", suffix=".log")
            os.close(fd)
        self.log_path = Path(log_path)
        self.proc: subprocess.Popen[str] | None = None
        self.ready: dict[str, Any] = {}

    def start(self, timeout: float = 60.0) -> "ChildCommand":
        """Start the child and wait for its ready line."""
        self.launch()
        return self.wait_ready(time.monotonic() + timeout)

    def launch(self) -> None:
        """Start the child without waiting (several children then start side by side)."""
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        with open(self.log_path, "a") as stderr:
            self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=stderr, text=True,
                                         env=env, start_new_session=True)

    def wait_ready(self, deadline: float) -> "ChildCommand":
        """Wait until ``deadline`` (time.monotonic) for the ready line; raise ``self.error`` otherwise."""
        assert self.proc is not None and self.proc.stdout is not None
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise self.error(f"{self.name} exited with code {self.proc.returncode}: {self.log_tail()}")
            if select.select([self.proc.stdout], [], [], 0.2)[0]:
                line = self.proc.stdout.readline()
                if line.strip().startswith("{"):
                    info = json.loads(line)
                    if info.get("event") == "ready":
                        self.ready = info
                        return self
        self.stop()
        raise self.error(f"{self.name} did not report ready in time: {self.log_tail()}")

    def log_tail(self) -> str:
        """The end of the child's stderr."""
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
        """SIGKILL the child at once (fault injection in tests)."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    def __enter__(self) -> "ChildCommand":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
