"""Outputs that never replace an existing file silently, and are written atomically."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator

from hddpg.errors import ConfigError


def refuse_existing(path: Path, force: bool, what: str) -> None:
    """Raise a ConfigError naming ``path`` when it exists and ``force`` is not set.

    ``what`` names the output in the message (e.g. "recording", "plot").
    """
    if force or not (path.exists() or path.is_symlink()):
        return
    kind = "folder" if path.is_dir() else "file"
    raise ConfigError(f"{path}: {what} {kind} already exists; pass --force to replace it, "
                      "or choose another --out")


@contextlib.contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix) that replaces ``path`` on success.

    On an exception the temporary file is removed and ``path`` is left as it was.
    """
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        try:
            os.replace(tmp, path)
        except OSError as err:
            raise ConfigError(f"{path}: cannot write it ({err.strerror})") from err
    finally:
        tmp.unlink(missing_ok=True)
