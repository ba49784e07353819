"""ROS 2 messages on the wire: CDR bytes with the 4-byte encapsulation header, via ``rosbags``.

Decoded messages become small typed views (:class:`Scan`, :class:`Odom`, :class:`Velocity`,
:class:`Goal`) so that the observation builder never touches a ROS type directly. Every decoder
raises :class:`~hddpg.errors.DecodeError` naming the expected type and what was wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from rosbags.typesys import Stores, get_typestore

from hddpg.errors import DecodeError

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
"""The rosbags type store used for every message of the stack (Jazzy; the same bytes as Humble)."""

LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
CLOCK = "rosgraph_msgs/msg/Clock"

CDR_LE = b"\x00\x01\x00\x00"
CDR_BE = b"\x00\x00\x00\x00"
TWIST_CDR_SIZE = 4 + 6 * 8
"""A Twist is six float64 after the encapsulation header: 52 bytes."""

_T = TYPESTORE.types
_Time = _T["builtin_interfaces/msg/Time"]
_Header = _T["std_msgs/msg/Header"]
_Vector3 = _T["geometry_msgs/msg/Vector3"]
_Point = _T["geometry_msgs/msg/Point"]
_Quaternion = _T["geometry_msgs/msg/Quaternion"]
_Pose = _T["geometry_msgs/msg/Pose"]
_Twist = _T[TWIST]
_ZERO_COV = np.zeros(36, dtype=np.float64)


def stamp_ns(stamp: object) -> int:
    """A ``builtin_interfaces/msg/Time`` as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)  # type: ignore[attr-defined]


def _time(ns: int) -> object:
    return _Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def yaw_of(q: object) -> float:
    """Yaw (rotation about z) of a ``geometry_msgs/msg/Quaternion``."""
    x, y, z, w = q.x, q.y, q.z, q.w  # type: ignore[attr-defined]
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _yaw_quaternion(yaw: float) -> object:
    return _Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


@dataclass(frozen=True)
class Scan:
    """A decoded ``sensor_msgs/msg/LaserScan``: only what the scan adapter needs."""

    stamp_ns: int
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray
    frame_id: str = ""


@dataclass(frozen=True)
class Odom:
    """A decoded ``nav_msgs/msg/Odometry``: planar pose and body-frame velocities."""

    stamp_ns: int
    x: float
    y: float
    yaw: float
    v: float
    w: float


@dataclass(frozen=True)
class Velocity:
    """A velocity command: forward speed ``v`` (m/s) and yaw rate ``w`` (rad/s)."""

    v: float
    w: float


@dataclass(frozen=True)
class Goal:
    """A decoded ``geometry_msgs/msg/PoseStamped`` goal: its position in the odom frame."""

    stamp_ns: int
    x: float
    y: float
    frame_id: str


def encode(msg: object, typename: str) -> bytes:
    """Serialise a rosbags message object to CDR bytes (little endian, with header)."""
    return bytes(TYPESTORE.serialize_cdr(msg, typename))


def decode(payload: bytes, typename: str) -> object:
    """Deserialise CDR bytes into a rosbags message object, or raise :class:`DecodeError`."""
    if len(payload) < 4 or payload[:4] not in (CDR_LE, CDR_BE):
        head = payload[:4].hex() or "nothing"
        raise DecodeError(f"{typename}: not CDR (encapsulation header {head}, expected 00010000)")
    try:
        return TYPESTORE.deserialize_cdr(payload, typename)
    except Exception as err:  # rosbags raises struct.error, IndexError, ValueError, ...
        raise DecodeError(f"{typename}: cannot decode {len(payload)} bytes ({err})") from err


def encode_scan(
    stamp: int,
    ranges: np.ndarray,
    *,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    scan_time: float,
    frame_id: str = "base_scan",
) -> bytes:
    """A LaserScan with ``ranges`` (float32) starting at ``angle_min``, counter-clockwise."""
    ranges = np.ascontiguousarray(ranges, dtype=np.float32)
    msg = _T[LASER_SCAN](
        header=_Header(stamp=_time(stamp), frame_id=frame_id),
        angle_min=float(angle_min),
        angle_max=float(angle_min + angle_increment * (len(ranges) - 1)),
        angle_increment=float(angle_increment),
        time_increment=0.0,
        scan_time=float(scan_time),
        range_min=float(range_min),
        range_max=float(range_max),
        ranges=ranges,
        intensities=np.zeros(0, dtype=np.float32),
    )
    return encode(msg, LASER_SCAN)


def decode_scan(payload: bytes) -> Scan:
    """Decode a LaserScan payload into a :class:`Scan`."""
    msg = decode(payload, LASER_SCAN)
    return Scan(
        stamp_ns=stamp_ns(msg.header.stamp),
        angle_min=float(msg.angle_min),
        angle_increment=float(msg.angle_increment),
        range_min=float(msg.range_min),
        range_max=float(msg.range_max),
        ranges=np.asarray(msg.ranges, dtype=np.float32),
        frame_id=msg.header.frame_id,
    )


def encode_odom(
    stamp: int, x: float, y: float, yaw: float, v: float, w: float,
    *, frame_id: str = "odom", child_frame_id: str = "base_footprint",
) -> bytes:
    """An Odometry message: planar pose (x, y, yaw) and body-frame twist (v, w)."""
    pose = _T["geometry_msgs/msg/PoseWithCovariance"](
        pose=_Pose(position=_Point(x=float(x), y=float(y), z=0.0), orientation=_yaw_quaternion(yaw)),
        covariance=_ZERO_COV,
    )
    twist = _T["geometry_msgs/msg/TwistWithCovariance"](
        twist=_Twist(
            linear=_Vector3(x=float(v), y=0.0, z=0.0), angular=_Vector3(x=0.0, y=0.0, z=float(w))
        ),
        covariance=_ZERO_COV,
    )
    msg = _T[ODOMETRY](
        header=_Header(stamp=_time(stamp), frame_id=frame_id),
        child_frame_id=child_frame_id,
        pose=pose,
        twist=twist,
    )
    return encode(msg, ODOMETRY)


def decode_odom(payload: bytes) -> Odom:
    """Decode an Odometry payload into an :class:`Odom`."""
    msg = decode(payload, ODOMETRY)
    p = msg.pose.pose
    return Odom(
        stamp_ns=stamp_ns(msg.header.stamp),
        x=float(p.position.x),
        y=float(p.position.y),
        yaw=yaw_of(p.orientation),
        v=float(msg.twist.twist.linear.x),
        w=float(msg.twist.twist.angular.z),
    )


def encode_twist(v: float, w: float) -> bytes:
    """A Twist with linear.x = ``v`` and angular.z = ``w``."""
    msg = _Twist(linear=_Vector3(x=float(v), y=0.0, z=0.0), angular=_Vector3(x=0.0, y=0.0, z=float(w)))
    return encode(msg, TWIST)


def encode_twist_stamped(stamp: int, v: float, w: float, frame_id: str = "base_footprint") -> bytes:
    """A TwistStamped with linear.x = ``v`` and angular.z = ``w``."""
    twist = _Twist(linear=_Vector3(x=float(v), y=0.0, z=0.0), angular=_Vector3(x=0.0, y=0.0, z=float(w)))
    msg = _T[TWIST_STAMPED](header=_Header(stamp=_time(stamp), frame_id=frame_id), twist=twist)
    return encode(msg, TWIST_STAMPED)


def decode_velocity(payload: bytes) -> Velocity:
    """Decode a velocity command sent as either Twist or TwistStamped (told apart by size)."""
    if len(payload) == TWIST_CDR_SIZE:
        twist = decode(payload, TWIST)
    else:
        msg = decode(payload, TWIST_STAMPED)
        if len(encode(msg, TWIST_STAMPED)) != len(payload):
            raise DecodeError(
                f"{TWIST_STAMPED}: {len(payload)} bytes do not form a Twist (52 bytes) "
                "or a TwistStamped"
            )
        twist = msg.twist
    return Velocity(v=float(twist.linear.x), w=float(twist.angular.z))


def encode_goal(stamp: int, x: float, y: float, frame_id: str = "odom") -> bytes:
    """A PoseStamped goal at (x, y)."""
    msg = _T[POSE_STAMPED](
        header=_Header(stamp=_time(stamp), frame_id=frame_id),
        pose=_Pose(position=_Point(x=float(x), y=float(y), z=0.0), orientation=_yaw_quaternion(0.0)),
    )
    return encode(msg, POSE_STAMPED)


def decode_goal(payload: bytes) -> Goal:
    """Decode a PoseStamped payload into a :class:`Goal`."""
    msg = decode(payload, POSE_STAMPED)
    return Goal(
        stamp_ns=stamp_ns(msg.header.stamp),
        x=float(msg.pose.position.x),
        y=float(msg.pose.position.y),
        frame_id=msg.header.frame_id,
    )


def encode_clock(stamp: int) -> bytes:
    """A ``rosgraph_msgs/msg/Clock`` carrying sim time ``stamp`` (ns)."""
    return encode(_T[CLOCK](clock=_time(stamp)), CLOCK)


def decode_clock(payload: bytes) -> int:
    """Sim time (ns) carried by a Clock payload."""
    return stamp_ns(decode(payload, CLOCK).clock)
