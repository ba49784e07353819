"""Room kept on a recording's disk, so that a recorder whose disk fills can still finish its file.

A recorder writes :data:`RESERVE_BYTES` into a reserve file beside its output before it records.
When a write fails because the disk is full, the reserve is deleted and the write tried again:
the room it frees is enough to finish the file (MCAP summary and footer, the bag's last commit
and ``metadata.yaml``), and the recorder then stops. Where the reserve does not help (a file
size limit, or the room taken meanwhile), :class:`ReservedFile` truncates the output back to its
last complete write, so what is on disk is a clean prefix that ``hddpg record --recover`` reads.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

RESERVE_BYTES = 256 * 1024
FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
"""What a write that found no room fails with: no space, a quota, a file size limit."""


def is_full(err: BaseException) -> bool:
    """Whether ``err`` says the disk (or the quota, or the file size limit) is full."""
    if isinstance(err, OSError):
        return err.errno in FULL
    return "disk is full" in str(err) or "disk I/O error" in str(err)  # sqlite3's SQLITE_FULL, SQLITE_IOERR


class DiskReserve:
    """A reserve file of :data:`RESERVE_BYTES` at ``path``, written (not sparse) when made."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            with open(path, "wb") as f:
                f.write(b"\0" * RESERVE_BYTES)
                f.flush()
                os.fsync(f.fileno())
        except OSError:
            path.unlink(missing_ok=True)
            raise

    def release(self) -> bool:
        """Delete the reserve; whether there was one to delete."""
        if not self.path.exists():
            return False
        self.path.unlink()
        return True


class ReservedFile:
    """An output file opened unbuffered: each write is whole or, when the disk is full even after
    the reserve is released, undone (the file truncated back) and raised. ``full`` holds the error
    after the reserve had to be released, so the recorder stops once the current record is in."""

    def __init__(self, path: Path, reserve: DiskReserve) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._reserve = reserve
        self.written = 0
        """Bytes of complete writes: the file's length."""
        self.full: OSError | None = None

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        done = 0
        while done < len(view):
            try:
                done += os.write(self._fd, view[done:])
            except OSError as err:
                if not is_full(err) or not self._reserve.release():
                    os.ftruncate(self._fd, self.written)
                    raise
                self.full = err
        self.written += done
        return done

    def tell(self) -> int:
        return self.written

    def flush(self) -> None:
        """Nothing is buffered here."""

    def fileno(self) -> int:
        return self._fd

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
