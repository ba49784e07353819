"""Which odometry messages the server may drive on.

Two messages are *consistent* when the second's stamp is not older than the first's, claims at
most ``max_gap`` seconds more than passed between their arrivals here, and the distance between
their positions implies no more than ``spike_speed`` (over at least ``min_dt``, so that stamps
close together still allow some motion).

The filter keeps the last accepted message as its reference. A message consistent with it is
accepted. Any other is rejected and starts (or extends) a *candidate* stream; when ``confirm``
consecutive messages are consistent with one another but not with the reference, the stream is
a new origin (a sim reset, a robot's odometry restarting, time going backwards after a restart)
and is adopted: a *re-acquisition*. A lone spike therefore costs one message, a far-future
stamp can neither license a jump nor become the reference, and a persistent jump costs
``confirm`` messages. Messages with an absurd twist are dropped before any of this.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from hddpg.messages import Odom
from hddpg.task import distance


class Verdict(Enum):
    """What the filter made of one message."""

    ACCEPTED = "accepted"          # consistent with the reference: drive on it
    REJECTED = "rejected"          # a jump from the reference (a spike, or the start of a new origin)
    REACQUIRED = "reacquired"      # the last ``confirm`` messages agree: a new origin, adopted
    BAD_TWIST = "bad_twist"        # |v| or |w| beyond ``spike_rate``: dropped, reference unchanged


@dataclass(frozen=True)
class FilterLimits:
    """The filter's thresholds (from the serve config)."""

    spike_speed: float = 1.5   # m/s a pose may move between consecutive messages
    spike_rate: float = 10.0   # |twist| above this is nonsense
    min_dt: float = 0.1        # s: the shortest interval a distance is judged over
    max_gap: float = 1.0       # s: how much further a stamp may advance than the arrival time did
    confirm: int = 3           # consecutive consistent messages that make a jump a new origin


@dataclass(frozen=True)
class Arrived:
    """An odometry message and the time it arrived here (s, any monotonic clock)."""

    odom: Odom
    at: float


def consistent(earlier: Arrived, later: Arrived, limits: FilterLimits) -> bool:
    """True when ``later`` can follow ``earlier`` (see the module docstring)."""
    a, b = earlier.odom, later.odom
    dt = (b.stamp_ns - a.stamp_ns) * 1e-9
    if dt < 0 or dt > (later.at - earlier.at) + limits.max_gap:
        return False
    return distance(a.x, a.y, b.x, b.y) <= limits.spike_speed * max(dt, limits.min_dt)


class OdometryFilter:
    """The reference pose and the candidate stream of a jump."""

    def __init__(self, limits: FilterLimits) -> None:
        self.limits = limits
        self.reference: Arrived | None = None
        self.candidates: list[Arrived] = []

    @property
    def suspect(self) -> bool:
        """True while the newest message was rejected (the reference may be out of date)."""
        return bool(self.candidates)

    def offer(self, odom: Odom, at: float) -> Verdict:
        """Judge one finite odometry message that arrived at ``at`` and update the reference."""
        lim = self.limits
        if abs(odom.v) > lim.spike_rate or abs(odom.w) > lim.spike_rate:
            return Verdict.BAD_TWIST
        msg = Arrived(odom, at)
        if self.reference is None or consistent(self.reference, msg, lim):
            self.reference, self.candidates = msg, []
            return Verdict.ACCEPTED
        if self.candidates and consistent(self.candidates[-1], msg, lim):
            self.candidates.append(msg)
        else:
            self.candidates = [msg]
        if len(self.candidates) >= lim.confirm:
            self.reference, self.candidates = msg, []
            return Verdict.REACQUIRED
        return Verdict.REJECTED


def finite(odom: Odom) -> bool:
    """True when every number of the message is finite."""
    return all(math.isfinite(v) for v in (odom.x, odom.y, odom.yaw, odom.v, odom.w))
