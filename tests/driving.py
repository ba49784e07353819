"""A controller driving the real simulator in process, one control period per scan, as the
server drives a lockstep sim over Zenoh (without the Zenoh)."""

from __future__ import annotations

from hddpg.messages import encode_odom, encode_scan
from policy_server.controller import NavigationController
from sim_bridge.simulator import MazeSim, StepResult


def drive_episode(ctl: NavigationController, sim: MazeSim) -> StepResult:
    """Run the episode the sim was just reset to until its event; the last step's result."""
    r, t = sim.observe(), 0.0
    while r.event is None:
        t += 0.2
        ctl.on_odom_payload(encode_odom(r.time_ns, r.pose.x, r.pose.y, r.pose.yaw, r.v, r.w), t)
        cmd = ctl.on_scan_payload(encode_scan(r.time_ns, r.ranges, **r.scan_fields), t)
        r = sim.step(cmd.v, cmd.w)
    return r
