"""The frame the low level reads its coordinates in.

The low-level state carries two points in absolute coordinates, the subgoal (its ``goal`` input)
and the final goal (``goal_x, goal_y``). Every bundle's low level was trained in worlds centred on
their origin (the paper maze within 4.7 m of it, the TurtleBot3 world, the generated worlds within
7 m), and its commands depend on where those points lie: 20 m from the origin it barely moves.
A map_server map puts its origin anywhere (the Nav2 depot spans 0-30 x 0-15 m), so the server
gives the low level the map's coordinates only while the subgoal and the goal lie within
``half_span`` of the origin on both axes. Beyond, it places the frame at each new subgoal: the
robot at the origin and the goal, when farther, brought within the span along its bearing. The
frame holds until the next subgoal, so that within a subgoal's period the low level's points stay
still, as in training. Headings and distances are the same in every frame.
"""

from __future__ import annotations

from dataclasses import replace

from hddpg.messages import Odom

Point = tuple[float, float]


class LowFrame:
    """The shift from the map frame to the low level's frame, placed at each new subgoal."""

    def __init__(self, half_span: float) -> None:
        if not half_span > 0.0:
            raise ValueError(f"low_frame_span must be > 0 m, got {half_span}")
        self.half_span = half_span
        self.offset: Point = (0.0, 0.0)
        self.goal: Point = (0.0, 0.0)
        self.placed_for: tuple[Point, Point] | None = None
        self.shifted = 0

    def view(self, pose: Odom, target: Point, goal: Point) -> tuple[Odom, Point, Point]:
        """The pose, the target and the goal as the low level reads them."""
        if self.placed_for != (target, goal):
            self._place(pose, target, goal)
        ox, oy = self.offset
        return replace(pose, x=pose.x - ox, y=pose.y - oy), (target[0] - ox, target[1] - oy), self.goal

    def _place(self, pose: Odom, target: Point, goal: Point) -> None:
        self.placed_for = (target, goal)
        h = self.half_span
        if all(abs(v) <= h for v in (*target, *goal)):
            self.offset, self.goal = (0.0, 0.0), goal
            return
        self.shifted += 1
        self.offset = (pose.x, pose.y)
        dx, dy = goal[0] - pose.x, goal[1] - pose.y
        far = max(abs(dx), abs(dy))
        scale = 1.0 if far <= h or target == goal else h / far  # a flat bundle's target is its goal
        self.goal = (dx * scale, dy * scale)
