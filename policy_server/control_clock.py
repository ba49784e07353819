"""The trained control period, whatever the scan rate.

The policies were trained at one step per ``control_period`` (0.2 s: one LDS-01 scan). A lidar
that publishes faster (an LDS-02 at about 11 Hz, a fast replay) must not make the policy step
faster, nor shrink the high level's 100-step subgoal time-out. The clock runs on the scans' own
stamps (robot time, the same in a sim, on a robot and in a replay): steps fall due every period
on a fixed grid, and the scan nearest each due time (within half a scan interval) takes the step.
Between steps the last command holds, re-sent on every scan through the safety layer.
"""

from __future__ import annotations


class ControlClock:
    """Decides which scans are policy steps."""

    def __init__(self, period: float) -> None:
        self.period = float(period)
        self.due: float | None = None
        self.last: float | None = None
        self.interval = self.period

    def restart(self) -> None:
        """The next scan steps (a new goal, a new odometry origin)."""
        self.due = None

    def tick(self, stamp: float) -> bool:
        """Book a scan stamped ``stamp`` (s); True when the policy steps on it."""
        if self.last is not None and stamp > self.last:
            gap = stamp - self.last
            self.interval = min(self.period, 0.8 * self.interval + 0.2 * gap)
        self.last = stamp
        if self.due is None or stamp >= self.due + self.period or stamp < self.due - 2 * self.period:
            self.due = stamp + self.period  # the first scan, a pause, or time going back: start the grid here
            return True
        if stamp >= self.due - self.interval / 2:
            self.due += self.period
            return True
        return False
