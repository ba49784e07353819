"""What the policy server shows RViz and Foxglove: its current subgoal and goal.

Keys under the server's namespace ``ns`` (beside ``ns/policy/status``):

| key                 | type                               | content                               |
|---------------------|------------------------------------|---------------------------------------|
| `ns/policy/subgoal` | geometry_msgs/msg/PoseStamped      | the high level's current subgoal      |
| `ns/policy/markers` | visualization_msgs/msg/MarkerArray | the goal (a disc of the reach radius) and the subgoal (a sphere) |

Both are published only when the goal or the subgoal changes, stamped with the scan that caused
the change, in the odometry's frame, and latched (a late viewer gets the last sample). A flat
bundle (one level) has no subgoal: only the goal is drawn.
"""

from __future__ import annotations

from typing import Any

import zenoh

from hddpg import keys
from hddpg.messages import (MARKER_ADD, MARKER_CYLINDER, MARKER_DELETE, MARKER_SPHERE, MarkerSpec,
                            encode_goal, encode_markers)
from hddpg.zenoh_link import declare_latched_publisher

GOAL_COLOUR = (0.85, 0.15, 0.15, 0.7)
SUBGOAL_COLOUR = (0.55, 0.2, 0.75, 0.9)
SUBGOAL_SIZE = 0.15


def markers(goal: tuple[float, float] | None, subgoal: tuple[float, float] | None,
            reach_radius: float) -> list[MarkerSpec]:
    """The goal as a flat disc of the reach radius and the subgoal as a sphere; one that is None
    is deleted."""
    def one(ns: str, point: tuple[float, float] | None, kind: int, scale: tuple[float, float, float],
            colour: tuple[float, float, float, float]) -> MarkerSpec:
        if point is None:
            return MarkerSpec(ns, 0, kind, action=MARKER_DELETE)
        return MarkerSpec(ns, 0, kind, point[0], point[1], scale[2] / 2, scale, colour, action=MARKER_ADD)

    d = 2 * reach_radius
    return [one("goal", goal, MARKER_CYLINDER, (d, d, 0.02), GOAL_COLOUR),
            one("subgoal", subgoal, MARKER_SPHERE, (SUBGOAL_SIZE,) * 3, SUBGOAL_COLOUR)]


class PolicyVisuals:
    """Publishes a controller's subgoal and markers when they change."""

    def __init__(self, session: zenoh.Session, namespace: str, *, frame_id: str, reach_radius: float) -> None:
        self.frame_id = frame_id
        self.reach_radius = reach_radius
        self._subgoal = declare_latched_publisher(session, keys.join(namespace, keys.POLICY_SUBGOAL))
        self._markers = declare_latched_publisher(session, keys.join(namespace, keys.POLICY_MARKERS))
        self._shown: tuple[Any, Any, int] | None = None
        self.published = 0

    def update(self, goal: tuple[float, float] | None, subgoal: tuple[float, float] | None, stamp: int,
               choices: int = 0) -> bool:
        """Publish when ``goal`` or ``subgoal`` differs from what was last shown, or a subgoal was
        chosen since (``choices``: how many the controller has chosen; a new episode's first
        subgoal may equal the last one of the episode before, from the same pose); True if it did."""
        if self._shown == (goal, subgoal, choices):
            return False
        self._shown = (goal, subgoal, choices)
        if subgoal is not None:
            self._subgoal.put(encode_goal(stamp, *subgoal, frame_id=self.frame_id))
        self._markers.put(encode_markers(stamp, markers(goal, subgoal, self.reach_radius), self.frame_id))
        self.published += 1
        return True

    def close(self) -> None:
        self._subgoal.undeclare()
        self._markers.undeclare()
