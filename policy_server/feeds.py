"""Where a TurtleBot's topics live on Zenoh.

- ``bridge`` (default): the ``zenoh-bridge-ros2dds`` layout, ``[NS/]scan`` etc., raw CDR.
- ``rmw``: the ``rmw_zenoh`` layout, ``<domain>/[NS/]<topic>/<pkg>::msg::dds_::<Type>_/<RIHS01>``,
  both for subscribing and publishing. rmw_zenoh subscribers drop samples without an
  attachment, so every published command carries the 33-byte attachment
  ``z_serialize((Int64(seq), Int64(timestamp_ns), [UInt8] * 16 gid))`` (SPEC section 4).

Our own keys (status, emergency stop, liveliness) live under ``[NS/]policy/`` in both layouts.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

from hddpg import keys
from hddpg.messages import LASER_SCAN, OCCUPANCY_GRID, ODOMETRY, POSE_STAMPED, TF_MESSAGE, TWIST, TWIST_STAMPED, TYPESTORE

BRIDGE, RMW = "bridge", "rmw"


@dataclass(frozen=True)
class Feed:
    """The keys one server subscribes and publishes."""

    kind: str
    stamped: bool  # cmd_vel carries geometry_msgs/msg/TwistStamped instead of Twist
    scan: str
    odom: str
    goal: str
    cmd_vel: str
    status: str
    estop: str
    cancel: str
    alive: str
    tf: str
    tf_static: str
    map: str
    diagnostics: str
    goal_status: str

    @property
    def attach(self) -> bool:
        """True when published commands need the rmw_zenoh attachment."""
        return self.kind == RMW


def make_feed(kind: str, namespace: str = "", domain: int = 0, *, stamped: bool = False, map_topic: str = "map") -> Feed:
    """The keys of a feed layout under ``namespace`` (and ROS domain, for rmw); ``stamped``
    publishes TwistStamped commands; the map comes on ``map_topic``."""
    ours = {n: keys.join(namespace, f"policy/{n}") for n in ("status", "estop", "cancel", "alive", "diagnostics",
                                                               "goal_status")}
    if kind == BRIDGE:
        topic = {t: keys.join(namespace, t) for t in ("scan", "odom", "goal_pose", "cmd_vel", "tf", "tf_static")}
        topic["map"] = keys.join(namespace, map_topic)
    elif kind == RMW:
        def rmw(t: str, typename: str, exact: bool) -> str:
            h = TYPESTORE.hash_rihs01(typename) if exact else "*"
            return keys.rmw_key(domain, keys.join(namespace, t), typename, h)

        topic = {"scan": rmw("scan", LASER_SCAN, False), "odom": rmw("odom", ODOMETRY, False),
                 "goal_pose": rmw("goal_pose", POSE_STAMPED, False), "cmd_vel": rmw("cmd_vel", TWIST_STAMPED if stamped else TWIST, True),
                 "tf": rmw("tf", TF_MESSAGE, True), "tf_static": rmw("tf_static", TF_MESSAGE, True),
                 "map": rmw(map_topic, OCCUPANCY_GRID, False)}
    else:
        raise ValueError(f"feed must be '{BRIDGE}' or '{RMW}', got {kind!r}")
    return Feed(kind, stamped, topic["scan"], topic["odom"], topic["goal_pose"], topic["cmd_vel"],
                ours["status"], ours["estop"], ours["cancel"], ours["alive"], topic["tf"], topic["tf_static"], topic["map"],
                ours["diagnostics"],
                ours["goal_status"])


class RmwAttachment:
    """The attachment rmw_zenoh expects on every sample: sequence number, timestamp, GID."""

    def __init__(self, gid: bytes | None = None) -> None:
        self.gid = gid or os.urandom(16)
        self.seq = 0

    def next(self) -> bytes:
        """The attachment of the next sample (33 bytes)."""
        from zenoh.ext import Int64, UInt8, z_serialize

        self.seq += 1
        return z_serialize((Int64(self.seq), Int64(time.time_ns()), [UInt8(b) for b in self.gid])).to_bytes()


def parse_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(seq, timestamp_ns, gid) of an rmw_zenoh attachment."""
    from zenoh import ZBytes
    from zenoh.ext import Int64, UInt8, z_deserialize

    seq, stamp, gid = z_deserialize(tuple[Int64, Int64, list[UInt8]], ZBytes(data))
    return int(seq), int(stamp), bytes(int(b) for b in gid)
