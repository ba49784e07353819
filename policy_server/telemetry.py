"""What the server tells ROS tools: goal outcomes and its status as ROS messages.

- Goals: each accepted goal gets an id (16 bytes, a UUID as ``action_msgs`` has it) and a
  ``action_msgs/msg/GoalStatus``: EXECUTING while driving, then SUCCEEDED (reached), ABORTED
  (given up: refused by the map, no progress after the recoveries; the reason is in the
  diagnostics and the JSON status), or CANCELED (replaced by a newer goal). The array of the
  last few goals is published on ``policy/goal_status`` at every change, as an action server's
  ``_action/status`` topic is, so ``ros2 topic echo`` shows it and a script can wait for it.
- Status: :func:`controller_status`, the controller's state as JSON (``policy/status``), and as a ``diagnostic_msgs/msg/DiagnosticArray`` on
  ``policy/diagnostics``: level OK while running or at the goal, WARN while waiting, stopped or
  recovering, ERROR on e-stop, stale data or an aborted goal; the message says the state and its
  reason; the key-value pairs carry pose, goal, distance remaining and the counters.
"""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from hddpg.messages import (DIAGNOSTIC_ERROR, DIAGNOSTIC_OK, DIAGNOSTIC_WARN, GOAL_ABORTED, GOAL_CANCELED,
                            GOAL_EXECUTING, GOAL_SUCCEEDED, Diagnostic, GoalState)

OUTCOMES = {GOAL_EXECUTING: "executing", GOAL_SUCCEEDED: "succeeded", GOAL_CANCELED: "canceled",
            GOAL_ABORTED: "aborted"}
LEVELS = {"running": DIAGNOSTIC_OK, "goal_reached": DIAGNOSTIC_OK, "estop": DIAGNOSTIC_ERROR,
          "stale": DIAGNOSTIC_ERROR, "aborted": DIAGNOSTIC_ERROR, "map_mismatch": DIAGNOSTIC_ERROR}
KEPT = 8
"""Goals listed in the goal status array (the newest last)."""


@dataclass
class GoalRecord:
    """One goal and what became of it."""

    number: int
    x: float
    y: float
    frame: str
    stamp_ns: int
    status: int = GOAL_EXECUTING
    reason: str = ""

    @property
    def goal_id(self) -> bytes:
        return b"hddpg-goal" + self.number.to_bytes(6, "big")

    def as_dict(self) -> dict[str, Any]:
        return {"number": self.number, "goal": [round(self.x, 3), round(self.y, 3)], "frame": self.frame,
                "outcome": OUTCOMES[self.status], "reason": self.reason or None}


class GoalBook:
    """The goals the server took and their outcomes."""

    def __init__(self) -> None:
        self.goals: deque[GoalRecord] = deque(maxlen=KEPT)
        self.count = 0
        self.changed = False

    @property
    def current(self) -> GoalRecord | None:
        return self.goals[-1] if self.goals and self.goals[-1].status == GOAL_EXECUTING else None

    def accept(self, x: float, y: float, frame: str, stamp_ns: int) -> GoalRecord:
        """A new goal; the one executing, if any, is cancelled by it."""
        self.finish(GOAL_CANCELED, "replaced by a new goal")
        self.count += 1
        record = GoalRecord(self.count, x, y, frame, stamp_ns)
        self.goals.append(record)
        self.changed = True
        return record

    def finish(self, status: int, reason: str = "") -> GoalRecord | None:
        """End the executing goal with ``status`` (nothing when none executes)."""
        record = self.current
        if record is not None:
            record.status, record.reason = status, reason
            self.changed = True
        return record

    def states(self) -> list[GoalState]:
        return [GoalState(g.goal_id, g.stamp_ns, g.status) for g in self.goals]


def diagnostics(status: dict[str, Any], name: str) -> Diagnostic:
    """The JSON status as one DiagnosticStatus: level from the state, message the state and its
    reason, every top-level entry a key-value pair (nested ones as JSON)."""
    state = status.get("state", "")
    reason = status.get("reason") or ""
    level = LEVELS.get(state, DIAGNOSTIC_WARN)
    values = tuple((k, v if isinstance(v, str) else json.dumps(v)) for k, v in status.items())
    return Diagnostic(level, f"hddpg_policy: {name}", f"{state}: {reason}" if reason else state, values, name)


def controller_status(ctl: Any) -> dict[str, Any]:
    """A controller's state as JSON-able values (what the server publishes on ``policy/status``
    and, as key-value pairs, in its diagnostics)."""
    lat = np.array(ctl.latencies) if ctl.latencies else np.zeros(0)
    here = ctl.pose if ctl.pose is not None else ctl.odom
    t, source = ctl.map_odom()
    return {
        "state": ctl.state, "reason": ctl.reason or None,
        "goal": list(ctl.goal) if ctl.goal else None, "goal_frame": "map",
        "subgoal": list(ctl.subgoal) if ctl.subgoal else None,
        "pose": None if here is None else [here.x, here.y, here.yaw],
        "distance_remaining": (round(ctl.goal_distance(here), 3) if here is not None and ctl.goal else None),
        "success": ctl.arrived, "estop": ctl.estop,
        "scans": ctl.scans, "steps": ctl.steps, "high_runs": ctl.high_runs,
        "min_range": None if math.isinf(ctl.min_range) else round(ctl.min_range, 3),
        "score": round(ctl.score, 3), "scored_steps": ctl.scored_steps,
        "lidar_collisions": ctl.lidar_collisions,
        "holding": ctl.holding, "cancels": ctl.cancels, "repeated_scans": ctl.repeated_scans,
        "first_scan_stamp_ns": ctl.first_scan_stamp, "last_scan_stamp_ns": ctl.last_scan_stamp,
        "last_latency_ms": round(lat[-1] * 1e3, 3) if lat.size else None,
        "latency_p50_ms": round(float(np.percentile(lat, 50)) * 1e3, 3) if lat.size else None,
        "latency_p99_ms": round(float(np.percentile(lat, 99)) * 1e3, 3) if lat.size else None,
        "dropped": dict(ctl.dropped), "filled": dict(ctl.filled),
        "reacquisitions": ctl.reacquisitions, "last_reacquisition": ctl.last_reacquisition,
        "limits": {"v": ctl.safety.v_max, "w": ctl.safety.w_max},
        "last_refusal": ctl.last_refusal or None,
        "map_odom": {"source": source, "transform": None if t is None else [round(v, 4) for v in t]},
        "localization": _localization(ctl),
        "map": None if ctl.map is None else {"cells": list(ctl.map.shape[::-1]), "resolution": ctl.map.resolution,
                                              **(ctl.agreement.status() if ctl.agreement else {})},
        "low_frame": _low_frame(ctl),
        "subgoal_filter": ({"map": ctl.sight is not None, "cut": ctl.planner.cut} if ctl.sight_on else None),
        "guard": ({"stop": ctl.safety.guard.stop, "slow": ctl.safety.guard.slow, "capped": ctl.safety.guard_caps}
                  if ctl.safety.guard.on else None),
        "monitor": ctl.safety.monitor.status() if ctl.safety.monitor.on else None,
        "recovery": ctl.recoveries.status() if ctl.config.recovery.enabled else None,
        "goals": [g.as_dict() for g in ctl.goals.goals],
    }


def _low_frame(ctl: Any) -> dict[str, Any] | None:
    """Where the low level's frame lies and how often it was placed on the robot (None for a local
    controller without one, such as the benchmarks' classical reference)."""
    frame = getattr(ctl.local, "frame", None)
    return None if frame is None else {"offset": [round(v, 3) for v in frame.offset], "shifted": frame.shifted}


def _localization(ctl: Any) -> dict[str, Any] | None:
    """The localiser's part of the status (None while it is off)."""
    if ctl.config.localize.mode == "never":
        return None
    if ctl.localizer is None:
        return {"map": False, "active": False}
    return {"map": True, "active": ctl.localizing, **ctl.localizer.status()}
