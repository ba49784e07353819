"""Running the real ``hddpg`` command line from a test."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def hddpg(*args: str, cwd: Path | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    """``python -m hddpg ARGS`` in a child process, its output captured as text."""
    return subprocess.run([sys.executable, "-m", "hddpg", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


def one_line_error(result: subprocess.CompletedProcess, *expected: str) -> str:
    """Assert the command failed with exit code 2 and one ``error:`` line holding each of ``expected``."""
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1 and "error:" in lines[0], result.stderr
    for text in expected:
        assert text in lines[0], lines[0]
    return lines[0]
