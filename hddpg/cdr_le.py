"""Fast readers of the hot messages' little-endian CDR bytes: LaserScan, Odometry, Twist,
TwistStamped and TFMessage, read field by field with ``struct`` (a handful of reads instead of
rosbags' message objects).

They take only what they can read completely: a ``bytes`` payload with the little-endian
encapsulation header whose every field lies inside it, strings NUL-terminated UTF-8, and no more
trailing bytes than rosbags allows. For anything else they return None and :mod:`hddpg.messages`
decodes with rosbags, which reads it or refuses it with its own error; so what a decoder returns
never depends on which reader read it (``tests/test_fast_cdr.py`` holds them to rosbags).
Offsets follow CDR: each field aligned to its size, counted from the end of the 4-byte header.
"""

from __future__ import annotations

import struct

import numpy as np

CDR_LE = b"\x00\x01\x00\x00"
HEADER = 4
"""Bytes of the encapsulation header; alignment counts from its end."""
TAIL = 3
"""Bytes rosbags tolerates after a message's last field (CDR padding)."""

_STAMP = struct.Struct("<iI")
_U32 = struct.Struct("<I")
_F32x7 = struct.Struct("<7f")
_F64x6 = struct.Struct("<6d")
_F64x7 = struct.Struct("<7d")
COVARIANCE = 36 * 8
"""Bytes of a 6 x 6 float64 covariance."""

HeaderFields = tuple[int, str, int]
"""(stamp ns, frame_id, offset after it)."""


def _align(pos: int, size: int) -> int:
    return HEADER + ((pos - HEADER + size - 1) & -size)


def _string(b: bytes, pos: int) -> tuple[str, int] | None:
    """The CDR string at ``pos`` (aligned to 4) and the offset after it."""
    pos = _align(pos, 4)
    if pos + 4 > len(b):
        return None
    end = pos + 4 + _U32.unpack_from(b, pos)[0]
    if end <= pos + 4 or end > len(b) or b[end - 1] != 0:
        return None
    try:
        return b[pos + 4:end - 1].decode(), end
    except UnicodeDecodeError:
        return None


def _header(b: bytes) -> HeaderFields | None:
    """A ``std_msgs/msg/Header`` at the start of a little-endian ``bytes`` payload."""
    if type(b) is not bytes or len(b) < HEADER + 12 or b[:HEADER] != CDR_LE:
        return None
    sec, nanosec = _STAMP.unpack_from(b, HEADER)
    frame = _string(b, HEADER + 8)
    if frame is None:
        return None
    return sec * 1_000_000_000 + nanosec, frame[0], frame[1]


def _ends_at(b: bytes, end: int) -> bool:
    return end <= len(b) <= end + TAIL


def laser_scan(b: bytes) -> tuple[int, str, tuple[float, ...], np.ndarray] | None:
    """(stamp ns, frame_id, (angle_min, angle_max, angle_increment, time_increment, scan_time,
    range_min, range_max), ranges float32) of a LaserScan, or None."""
    head = _header(b)
    if head is None:
        return None
    stamp, frame, pos = head
    pos = _align(pos, 4)
    if pos + 32 > len(b):
        return None
    fields = _F32x7.unpack_from(b, pos)
    n = _U32.unpack_from(b, pos + 28)[0]
    ranges_at = pos + 32
    pos = ranges_at + 4 * n
    if pos + 4 > len(b):
        return None
    end = pos + 4 + 4 * _U32.unpack_from(b, pos)[0]  # the intensities, unused
    if not _ends_at(b, end):
        return None
    return stamp, frame, fields, np.frombuffer(b, dtype=np.float32, count=n, offset=ranges_at)


def odometry(b: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...]] | None:
    """(stamp ns, pose (x, y, z, qx, qy, qz, qw), twist (vx, vy, vz, wx, wy, wz)) of an
    Odometry, or None."""
    head = _header(b)
    if head is None:
        return None
    child = _string(b, head[2])
    if child is None:
        return None
    pose_at = _align(child[1], 8)
    twist_at = pose_at + 56 + COVARIANCE
    if not _ends_at(b, twist_at + 48 + COVARIANCE):
        return None
    return head[0], _F64x7.unpack_from(b, pose_at), _F64x6.unpack_from(b, twist_at)


def twist(b: bytes) -> tuple[float, ...] | None:
    """(vx, vy, vz, wx, wy, wz) of a 52-byte Twist, or None."""
    if type(b) is not bytes or len(b) != HEADER + 48 or b[:HEADER] != CDR_LE:
        return None
    return _F64x6.unpack_from(b, HEADER)


def twist_stamped(b: bytes) -> tuple[int, tuple[float, ...]] | None:
    """(stamp ns, (vx, vy, vz, wx, wy, wz)) of a TwistStamped exactly as long as its fields (no
    trailing bytes: :func:`hddpg.messages.decode_velocity` refuses any), or None."""
    head = _header(b)
    if head is None:
        return None
    at = _align(head[2], 8)
    if len(b) != at + 48:
        return None
    return head[0], _F64x6.unpack_from(b, at)


def tf_message(b: bytes) -> list[tuple[str, str, tuple[float, ...]]] | None:
    """Each transform of a TFMessage as (parent frame, child frame, (x, y, z, qx, qy, qz, qw)),
    or None."""
    if type(b) is not bytes or len(b) < HEADER + 4 or b[:HEADER] != CDR_LE:
        return None
    count = _U32.unpack_from(b, HEADER)[0]
    pos = HEADER + 4
    out = []
    for _ in range(count):
        pos = _align(pos, 4)
        if pos + 12 > len(b):
            return None
        parent = _string(b, pos + 8)  # after the stamp, which TF's readers here do not use
        child = None if parent is None else _string(b, parent[1])
        if child is None:
            return None
        at = _align(child[1], 8)
        pos = at + 56
        if pos > len(b):
            return None
        out.append((parent[0], child[0], _F64x7.unpack_from(b, at)))
    return out if _ends_at(b, pos) else None
