"""What the server tells ROS tools: goal outcomes and its status as ROS messages.

- Goals: each accepted goal gets an id (16 bytes, a UUID as ``action_msgs`` has it) and a
  ``action_msgs/msg/GoalStatus``: EXECUTING while driving, then SUCCEEDED (reached), ABORTED
  (given up: refused by the map, no progress after the recoveries; the reason is in the
  diagnostics and the JSON status), or CANCELED (replaced by a newer goal). The array of the
  last few goals is published on ``policy/goal_status`` at every change, as an action server's
  ``_action/status`` topic is, so ``ros2 topic echo`` shows it and a script can wait for it.
- Status: the JSON status (``policy/status``) as a ``diagnostic_msgs/msg/DiagnosticArray`` on
  ``policy/diagnostics``: level OK while running or at the goal, WARN while waiting, stopped or
  recovering, ERROR on e-stop, stale data or an aborted goal; the message says the state and its
  reason; the key-value pairs carry pose, goal, distance remaining and the counters.
"""

from __future__ import annotations

import json
from collections import deque
from dataclasses import dataclass
from typing import Any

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
