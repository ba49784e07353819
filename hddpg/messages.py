"""ROS 2 messages on the wire: CDR bytes with the 4-byte encapsulation header, via ``rosbags``
(the hot ones, scans, odometry, velocities and tf, read first by :mod:`hddpg.cdr_le`).

Decoded messages become small typed views (:class:`Scan`, :class:`Odom`, :class:`Velocity`,
:class:`Goal`) so that the observation builder never touches a ROS type directly. Every decoder
raises :class:`~hddpg.errors.DecodeError` naming the expected type and what was wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from rosbags.typesys import Stores, get_typestore

from hddpg import cdr_le
from hddpg.cdr_le import CDR_LE
from hddpg.errors import DecodeError

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
"""The rosbags type store used for every message of the stack (Jazzy; the same bytes as Humble)."""

LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
CLOCK = "rosgraph_msgs/msg/Clock"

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
    return quaternion_yaw(q.x, q.y, q.z, q.w)  # type: ignore[attr-defined]


def quaternion_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about z) of the quaternion (x, y, z, w)."""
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
    """A velocity command: forward speed ``v`` (m/s) and yaw rate ``w`` (rad/s); ``stamp_ns`` the
    header stamp of a TwistStamped (None for a Twist)."""

    v: float
    w: float
    stamp_ns: int | None = None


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
    """Decode a LaserScan payload into a :class:`Scan` (:mod:`hddpg.cdr_le` reads what it can)."""
    fast = cdr_le.laser_scan(payload)
    if fast is not None:
        stamp, frame_id, (angle_min, _, angle_increment, _, _, range_min, range_max), ranges = fast
        return Scan(stamp, angle_min, angle_increment, range_min, range_max, ranges, frame_id)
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
    """Decode an Odometry payload into an :class:`Odom` (:mod:`hddpg.cdr_le` reads what it can)."""
    fast = cdr_le.odometry(payload)
    if fast is not None:
        stamp, (x, y, _, qx, qy, qz, qw), (v, _, _, _, _, w) = fast
        return Odom(stamp, x, y, quaternion_yaw(qx, qy, qz, qw), v, w)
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
    """Decode a velocity command sent as either Twist or TwistStamped (told apart by size;
    :mod:`hddpg.cdr_le` reads what it can)."""
    fast = cdr_le.twist(payload)
    if fast is not None:
        return Velocity(v=fast[0], w=fast[5])
    stamped = cdr_le.twist_stamped(payload)
    if stamped is not None:
        return Velocity(v=stamped[1][0], w=stamped[1][5], stamp_ns=stamped[0])
    if len(payload) == TWIST_CDR_SIZE:
        twist, stamp = decode(payload, TWIST), None
    else:
        msg = decode(payload, TWIST_STAMPED)
        if len(encode(msg, TWIST_STAMPED)) != len(payload):
            raise DecodeError(
                f"{TWIST_STAMPED}: {len(payload)} bytes do not form a Twist (52 bytes) "
                "or a TwistStamped"
            )
        twist, stamp = msg.twist, msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return Velocity(v=float(twist.linear.x), w=float(twist.angular.z), stamp_ns=stamp)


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


# ---------------------------------------------------------------------- visualisation messages
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
MARKER = "visualization_msgs/msg/Marker"
MARKER_ARROW, MARKER_SPHERE, MARKER_CYLINDER, MARKER_LINE_STRIP = 0, 2, 3, 4
"""``visualization_msgs/msg/Marker`` types used here."""
MARKER_ADD, MARKER_DELETE = 0, 2


@dataclass(frozen=True)
class FrameTransform:
    """A planar transform ``parent`` -> ``child``: translation (x, y, z) and a rotation about z."""

    parent: str
    child: str
    x: float
    y: float
    z: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class Grid:
    """A decoded ``nav_msgs/msg/OccupancyGrid``: ``cells[row, col]`` with row 0 at ``origin`` (the
    lowest y), -1 unknown, 0 free, 100 occupied."""

    stamp_ns: int
    frame_id: str
    resolution: float
    origin: tuple[float, float]
    cells: np.ndarray
    yaw: float = 0.0
    """The origin's rotation about z (map_server's third origin value)."""


@dataclass(frozen=True)
class MarkerSpec:
    """One ``visualization_msgs/msg/Marker``: what is drawn, where, how big and in which colour
    (r, g, b, a in 0..1); ``points`` for line strips; ``action`` MARKER_DELETE removes it."""

    ns: str
    id: int
    type: int
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    scale: tuple[float, float, float] = (0.1, 0.1, 0.1)
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    points: tuple[tuple[float, float, float], ...] = ()
    action: int = MARKER_ADD
    text: str = ""


def encode_tf(stamp: int, transforms: list[FrameTransform]) -> bytes:
    """A ``tf2_msgs/msg/TFMessage`` holding ``transforms``, all stamped ``stamp`` (ns)."""
    msg = _T[TF_MESSAGE](transforms=[
        _T["geometry_msgs/msg/TransformStamped"](
            header=_Header(stamp=_time(stamp), frame_id=t.parent),
            child_frame_id=t.child,
            transform=_T["geometry_msgs/msg/Transform"](
                translation=_Vector3(x=float(t.x), y=float(t.y), z=float(t.z)), rotation=_yaw_quaternion(t.yaw)))
        for t in transforms])
    return encode(msg, TF_MESSAGE)


def decode_tf(payload: bytes) -> list[FrameTransform]:
    """Decode a TFMessage payload into its planar transforms (:mod:`hddpg.cdr_le` reads what it can)."""
    fast = cdr_le.tf_message(payload)
    if fast is not None:
        return [FrameTransform(parent, child, x, y, z, quaternion_yaw(qx, qy, qz, qw))
                for parent, child, (x, y, z, qx, qy, qz, qw) in fast]
    msg = decode(payload, TF_MESSAGE)
    return [FrameTransform(t.header.frame_id, t.child_frame_id, float(t.transform.translation.x),
                           float(t.transform.translation.y), float(t.transform.translation.z),
                           yaw_of(t.transform.rotation)) for t in msg.transforms]


def encode_grid(stamp: int, cells: np.ndarray, *, resolution: float, origin: tuple[float, float],
                frame_id: str = "map", yaw: float = 0.0) -> bytes:
    """An OccupancyGrid of ``cells`` (rows along y from ``origin``, int8: -1, 0 to 100), the grid
    turned by ``yaw`` about its origin."""
    cells = np.ascontiguousarray(cells, dtype=np.int8)
    if cells.ndim != 2:
        raise ValueError(f"occupancy cells must be a 2-D array (rows, columns), got shape {cells.shape}")
    info = _T["nav_msgs/msg/MapMetaData"](
        map_load_time=_time(stamp), resolution=float(resolution), width=cells.shape[1], height=cells.shape[0],
        origin=_Pose(position=_Point(x=float(origin[0]), y=float(origin[1]), z=0.0), orientation=_yaw_quaternion(yaw)))
    msg = _T[OCCUPANCY_GRID](header=_Header(stamp=_time(stamp), frame_id=frame_id), info=info,
                             data=cells.reshape(-1))
    return encode(msg, OCCUPANCY_GRID)


def decode_grid(payload: bytes) -> Grid:
    """Decode an OccupancyGrid payload into a :class:`Grid`."""
    msg = decode(payload, OCCUPANCY_GRID)
    info = msg.info
    data = np.asarray(msg.data, dtype=np.int8)
    if data.size != info.width * info.height:
        raise DecodeError(f"{OCCUPANCY_GRID}: {data.size} cells for a {info.width} x {info.height} grid")
    return Grid(stamp_ns(msg.header.stamp), msg.header.frame_id, float(info.resolution),
                (float(info.origin.position.x), float(info.origin.position.y)),
                data.reshape(info.height, info.width), yaw_of(info.origin.orientation))


def _marker(stamp: int, frame_id: str, m: MarkerSpec) -> object:
    return _T[MARKER](
        header=_Header(stamp=_time(stamp), frame_id=frame_id), ns=m.ns, id=m.id, type=m.type, action=m.action,
        pose=_Pose(position=_Point(x=float(m.x), y=float(m.y), z=float(m.z)), orientation=_yaw_quaternion(0.0)),
        scale=_Vector3(x=m.scale[0], y=m.scale[1], z=m.scale[2]),
        color=_T["std_msgs/msg/ColorRGBA"](r=m.color[0], g=m.color[1], b=m.color[2], a=m.color[3]),
        lifetime=_T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
        points=[_Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in m.points], colors=[],
        texture_resource="", texture=_T["sensor_msgs/msg/CompressedImage"](
            header=_Header(stamp=_time(0), frame_id=""), format="", data=np.zeros(0, dtype=np.uint8)),
        uv_coordinates=[], text=m.text, mesh_resource="",
        mesh_file=_T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, dtype=np.uint8)),
        mesh_use_embedded_materials=False)


def encode_markers(stamp: int, markers: list[MarkerSpec], frame_id: str = "odom") -> bytes:
    """A MarkerArray (Jazzy's Marker definition) of ``markers`` in ``frame_id``."""
    return encode(_T[MARKER_ARRAY](markers=[_marker(stamp, frame_id, m) for m in markers]), MARKER_ARRAY)


def decode_markers(payload: bytes) -> list[MarkerSpec]:
    """Decode a MarkerArray payload into :class:`MarkerSpec` views."""
    msg = decode(payload, MARKER_ARRAY)
    return [MarkerSpec(m.ns, int(m.id), int(m.type), float(m.pose.position.x), float(m.pose.position.y),
                       float(m.pose.position.z), (float(m.scale.x), float(m.scale.y), float(m.scale.z)),
                       (float(m.color.r), float(m.color.g), float(m.color.b), float(m.color.a)),
                       tuple((float(p.x), float(p.y), float(p.z)) for p in m.points), int(m.action), m.text)
            for m in msg.markers]


BOOL = "std_msgs/msg/Bool"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
GOAL_STATUS_ARRAY = "action_msgs/msg/GoalStatusArray"
DIAGNOSTIC_OK, DIAGNOSTIC_WARN, DIAGNOSTIC_ERROR, DIAGNOSTIC_STALE = 0, 1, 2, 3
"""``diagnostic_msgs/msg/DiagnosticStatus`` levels."""
GOAL_EXECUTING, GOAL_SUCCEEDED, GOAL_CANCELED, GOAL_ABORTED = 2, 4, 5, 6
"""``action_msgs/msg/GoalStatus`` codes."""


def encode_bool(value: bool) -> bytes:
    """A ``std_msgs/msg/Bool``."""
    return encode(_T[BOOL](data=bool(value)), BOOL)


def decode_bool(payload: bytes) -> bool:
    """Decode a ``std_msgs/msg/Bool`` payload (:class:`DecodeError` when it is not one)."""
    if len(payload) < 5 or len(payload) > 8:
        raise DecodeError(f"{BOOL}: {len(payload)} bytes, expected 5 to 8")
    return bool(decode(payload, BOOL).data)


@dataclass(frozen=True)
class Diagnostic:
    """One ``diagnostic_msgs/msg/DiagnosticStatus``: level, name, message and key-value pairs."""

    level: int
    name: str
    message: str
    values: tuple[tuple[str, str], ...]
    hardware_id: str = ""


def encode_diagnostics(stamp: int, statuses: list[Diagnostic]) -> bytes:
    """A ``diagnostic_msgs/msg/DiagnosticArray`` of ``statuses``."""
    kv, st = _T["diagnostic_msgs/msg/KeyValue"], _T["diagnostic_msgs/msg/DiagnosticStatus"]
    msg = _T[DIAGNOSTIC_ARRAY](header=_Header(stamp=_time(stamp), frame_id=""), status=[
        st(level=np.uint8(d.level), name=d.name, message=d.message, hardware_id=d.hardware_id,
           values=[kv(key=k, value=v) for k, v in d.values]) for d in statuses])
    return encode(msg, DIAGNOSTIC_ARRAY)


def decode_diagnostics(payload: bytes) -> list[Diagnostic]:
    """Decode a DiagnosticArray payload."""
    msg = decode(payload, DIAGNOSTIC_ARRAY)
    return [Diagnostic(int(s.level), s.name, s.message, tuple((v.key, v.value) for v in s.values), s.hardware_id)
            for s in msg.status]


@dataclass(frozen=True)
class GoalState:
    """One goal's ``action_msgs/msg/GoalStatus``: its id (16 bytes), when it was accepted, its code."""

    goal_id: bytes
    stamp_ns: int
    status: int


def encode_goal_status(statuses: list[GoalState]) -> bytes:
    """An ``action_msgs/msg/GoalStatusArray``."""
    info, uuid = _T["action_msgs/msg/GoalInfo"], _T["unique_identifier_msgs/msg/UUID"]
    msg = _T[GOAL_STATUS_ARRAY](status_list=[
        _T["action_msgs/msg/GoalStatus"](
            goal_info=info(goal_id=uuid(uuid=np.frombuffer(g.goal_id.ljust(16, b"\0")[:16], dtype=np.uint8)),
                           stamp=_time(g.stamp_ns)), status=np.int8(g.status))
        for g in statuses])
    return encode(msg, GOAL_STATUS_ARRAY)


def decode_goal_status(payload: bytes) -> list[GoalState]:
    """Decode a GoalStatusArray payload."""
    msg = decode(payload, GOAL_STATUS_ARRAY)
    return [GoalState(bytes(s.goal_info.goal_id.uuid), stamp_ns(s.goal_info.stamp), int(s.status))
            for s in msg.status_list]
