"""Where ``map`` -> ``odom`` comes from, and goals in either frame.

The policies run in the map frame (the world the bundles were trained in; the sim's ``map`` and
``odom`` coincide at its start). The transform ``map`` -> ``odom`` that places the odometry on
the map comes from, in this order:

1. the robot, on ``tf`` (AMCL, slam_toolbox): a robot that localises itself is believed; the
   server's own localiser then stays idle and publishes nothing;
2. the server's localiser (``localize.mode``), started from the static transform below (or the
   identity) and published on ``tf`` as AMCL would, so RViz and Foxglove draw the robot on the map;
3. a static ``map`` -> ``odom`` on ``tf_static`` (the sim publishes one);
4. none: poses stay in ``odom``, and goals in ``map`` are refused.

A robot's transform counts as present while one came within ``EXTERNAL_TIMEOUT`` seconds.
"""

from __future__ import annotations

import math

from hddpg.errors import DecodeError
from hddpg.messages import Odom, decode_tf
from policy_server.localizer import compose

EXTERNAL_TIMEOUT = 2.0
"""Seconds a robot's map -> odom on tf stays the source after its last message."""

Pose2 = tuple[float, float, float]


def inverse(t: Pose2) -> Pose2:
    """The inverse planar transform of ``t``."""
    c, s = math.cos(t[2]), math.sin(t[2])
    return -(c * t[0] + s * t[1]), s * t[0] - c * t[1], -t[2]


class MapOdomSources:
    """The map -> odom transforms heard on tf and tf_static."""

    def __init__(self) -> None:
        self.external: Pose2 | None = None
        self.external_at = -math.inf
        self.static: Pose2 | None = None
        self.malformed = 0

    def on_tf(self, payload: bytes, now: float, *, static: bool) -> None:
        """Take any ``map`` -> ``odom`` of a TFMessage (others are ignored)."""
        try:
            transforms = decode_tf(payload)
        except DecodeError:
            self.malformed += 1
            return
        for t in transforms:
            if t.parent.lstrip("/") == "map" and t.child.lstrip("/") == "odom" and \
                    all(math.isfinite(v) for v in (t.x, t.y, t.yaw)):
                if static:
                    self.static = (t.x, t.y, t.yaw)
                else:
                    self.external, self.external_at = (t.x, t.y, t.yaw), now

    def robot_localises(self, now: float) -> bool:
        """Whether the robot publishes its own map -> odom (recently)."""
        return self.external is not None and now - self.external_at <= EXTERNAL_TIMEOUT


def to_map(t: Pose2, odom: Odom) -> Odom:
    """``odom`` placed on the map by ``t`` (map -> odom)."""
    x, y, yaw = compose(t, (odom.x, odom.y, odom.yaw))
    return Odom(odom.stamp_ns, x, y, yaw, odom.v, odom.w)


def point_to_map(t: Pose2, frame: str, x: float, y: float) -> tuple[float, float]:
    """A goal point in ``frame`` ('map' or 'odom') in the map frame."""
    if frame == "map":
        return x, y
    mx, my, _ = compose(t, (x, y, 0.0))
    return mx, my
