"""Validation of incoming velocity commands: every bad input is counted, logged once per kind,
and either dropped or made safe; none stops the bridge.

| kind         | what it is                                        | what the bridge does          |
|--------------|---------------------------------------------------|-------------------------------|
| `not_cdr`    | no CDR encapsulation header                       | dropped (no step in lockstep) |
| `truncated`  | shorter than a Twist (52 bytes)                   | dropped                       |
| `wrong_type` | neither a Twist nor a TwistStamped                | dropped                       |
| `non_finite` | NaN or inf in linear.x or angular.z               | replaced by a stop (0, 0)     |
| `clipped`    | beyond the robot's hardware limits                | clipped to the limits         |
"""

from __future__ import annotations

import logging
import math
from collections import Counter

from hddpg.errors import DecodeError
from hddpg.messages import CDR_BE, CDR_LE, TWIST_CDR_SIZE, Velocity, decode_velocity

log = logging.getLogger("sim_bridge")

KINDS = ("not_cdr", "truncated", "wrong_type", "non_finite", "clipped")


class CommandFilter:
    """Turns raw ``cmd_vel`` payloads into safe (v, w) commands, counting what it rejected."""

    def __init__(self, v_limit: float, w_limit: float) -> None:
        self.v_limit = v_limit
        self.w_limit = w_limit
        self.counts: Counter[str] = Counter({k: 0 for k in KINDS})
        self._logged: set[str] = set()

    def _reject(self, kind: str, detail: str) -> None:
        self.counts[kind] += 1
        if kind not in self._logged:
            self._logged.add(kind)
            log.warning("cmd_vel %s: %s (counted; further ones are not logged)", kind, detail)

    def accept(self, payload: bytes) -> Velocity | None:
        """The command a payload asks for, made safe; None when it must be dropped."""
        if len(payload) < 4 or payload[:4] not in (CDR_LE, CDR_BE):
            self._reject("not_cdr", f"encapsulation header {payload[:4].hex() or 'missing'}")
            return None
        if len(payload) < TWIST_CDR_SIZE:
            self._reject("truncated", f"{len(payload)} bytes, a Twist needs {TWIST_CDR_SIZE}")
            return None
        try:
            cmd = decode_velocity(payload)
        except DecodeError as err:
            self._reject("wrong_type", str(err))
            return None
        if not (math.isfinite(cmd.v) and math.isfinite(cmd.w)):
            self._reject("non_finite", f"v={cmd.v}, w={cmd.w}; the robot stops")
            return Velocity(0.0, 0.0)
        v = min(max(cmd.v, -self.v_limit), self.v_limit)
        w = min(max(cmd.w, -self.w_limit), self.w_limit)
        if (v, w) != (cmd.v, cmd.w):
            self._reject("clipped", f"v={cmd.v}, w={cmd.w} beyond limits +-{self.v_limit} m/s, "
                                    f"+-{self.w_limit} rad/s")
        return Velocity(v, w)
