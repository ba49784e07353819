"""The collision guard (task.guard_stop, hddpg/guard.py): the forward speed capped from the scan's
points in the path ahead, in the trainer's environment and in the policy server."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hddpg.errors import ConfigError
from hddpg.guard import Guard
from hddpg.messages import Scan, encode_odom, encode_scan
from hddpg.sim_link import SimLink
from policy_server.bundle import Bundle
from policy_server.config import GuardConfig, MonitorConfig, ServeConfig
from policy_server.controller import NavigationController
from serving import BUNDLE, trained_as
from sim_bridge.maze import load_maze
from trainer.runtime.collect import Collector, Episode
from trainer.config import TrainConfig
from trainer.runtime.env import COLLISION, MazeNavEnv

GUARD = Guard(stop=0.3, slow=0.6, half_width=0.2)


def _scan(ranges: dict[float, float], n: int = 360) -> Scan:
    """A 360-beam scan reading 3.5 m except at the given angles (degrees)."""
    r = np.full(n, 3.5, dtype=np.float32)
    for deg, rng in ranges.items():
        r[int(round(deg)) % n] = rng
    return Scan(stamp_ns=1, angle_min=0.0, angle_increment=2 * math.pi / n, range_min=0.12, range_max=3.5, ranges=r)


def test_only_points_in_the_path_ahead_count():
    far = 3.4                                      # the background's points ahead, 3.5 m off
    assert GUARD.ahead(_scan({})) > far
    assert GUARD.ahead(_scan({0: 0.4})) == pytest.approx(0.4)
    assert GUARD.ahead(_scan({10: 0.5})) == pytest.approx(0.5 * math.cos(math.radians(10)))  # 0.09 m aside
    assert GUARD.ahead(_scan({45: 0.25})) == pytest.approx(0.25 * math.cos(math.radians(45)))  # 0.18 aside
    assert Guard(0.1, 0.5, half_width=0.1).ahead(_scan({45: 0.25})) > far                     # outside 0.1
    assert GUARD.ahead(_scan({60: 0.3, 90: 0.3, 270: 0.3, 180: 0.15})) > far    # 0.26 aside, beside, behind
    assert GUARD.ahead(_scan({0: np.inf, 1: np.nan, 2: 0.0})) > far             # no returns


def test_the_cap_ramps_from_stop_to_slow_and_leaves_a_clear_way_alone():
    assert GUARD.cap(0.22, 0.2, 0.22) == 0.0
    assert GUARD.cap(0.22, 0.45, 0.22) == pytest.approx(0.11)
    assert GUARD.cap(0.05, 0.45, 0.22) == 0.05
    assert GUARD.cap(0.22, math.inf, 0.22) == 0.22
    assert Guard().cap(0.22, 0.0, 0.22) == 0.22 and not Guard().on


def test_a_slow_range_inside_the_stop_range_is_refused_naming_the_option():
    cfg = TrainConfig()
    cfg.task.guard_stop, cfg.task.guard_slow = 0.4, 0.3
    with pytest.raises(ConfigError, match="task.guard: slow"):
        cfg.task.guard()


def _facing_a_wall() -> tuple[float, float, float]:
    """The centre of the paper maze's first cell (from the bottom left) with a wall inside the maze
    0.5 m ahead."""
    maze = load_maze("paper")
    for i in range(1, maze.cols - 1):
        for j in range(1, maze.rows - 1):
            for (di, dj), yaw in (((1, 0), 0.0), ((0, 1), math.pi / 2), ((-1, 0), math.pi), ((0, -1), -math.pi / 2)):
                if (i + di, j + dj) not in maze.open_neighbours(i, j):
                    return (*maze.cell_center(i, j), yaw)
    raise AssertionError("the maze has no inner wall")


@pytest.mark.parametrize("guarded", [False, True])
def test_full_speed_at_a_wall_collides_unless_guarded(session, guarded):
    link = SimLink(session, "sim", timeout=10.0)
    try:
        env = MazeNavEnv(link, guard=GUARD if guarded else None,
                         options={"start": list(_facing_a_wall()), "goal": [4.5, 4.5], "max_steps": 60})
        env.reset_frame()
        events, sent = [], []
        for _ in range(40):
            step = env.receive_step() if env.send(np.array([0.22, 0.0])) is None else None
            events.append(step.frame.event)
            sent.append(step.info["action"][0])
            if step.terminated or step.truncated:
                break
    finally:
        link.close()
    if not guarded:
        assert COLLISION in events
        return
    assert COLLISION not in events and len(events) == 40
    assert 0.0 < sent[0] < 0.22 and sent[-1] < 0.01          # slowed from 0.6 m in, nearly stopped at 0.3
    assert all(a >= b for a, b in zip(sent, sent[1:]))
    assert GUARD.stop - 0.02 < env._ahead < GUARD.stop + 0.05


def test_an_episode_books_what_it_asked_for_and_what_the_guard_sent(session):
    link = SimLink(session, "sim", timeout=10.0)
    try:
        env = MazeNavEnv(link, guard=GUARD, options={"start": list(_facing_a_wall()), "goal": [4.5, 4.5],
                                                     "max_steps": 30})
        collector = Collector([env])
        collector.start(0, seed=0)
        finished: list[Episode] = []
        while not finished:
            collector.book(collector.tick(lambda i, frame: np.array([0.22, 0.0])), lambda *a: 0.0,
                           lambda i, episode: finished.append(episode))
    finally:
        link.close()
    drive = finished[0].drive
    assert drive.steps == drive.commands == 30 and drive.asked == pytest.approx(30 * 0.22)
    assert drive.capped == 30 and drive.sent < drive.asked / 2   # the wall 0.5 m ahead is inside the guard's 0.6
    assert 0.0 < drive.speed == pytest.approx(drive.sent, abs=0.02 * 30)  # it drove what was sent


def _decide(ctl: NavigationController, ahead: float) -> float:
    ctl.on_odom_payload(encode_odom(1, 0.5, 0.5, 0.0, 0.0, 0.0), 0.0)
    ranges = np.full(360, 3.5, dtype=np.float32)
    ranges[0] = ahead
    cmd = ctl.on_scan_payload(encode_scan(1, ranges, angle_min=0.0, angle_increment=2 * math.pi / 360,
                                          range_min=0.12, range_max=3.5, scan_time=0.2), 0.0)
    return cmd.v


def test_the_server_guards_as_its_bundle_was_trained_or_as_configured(tmp_path, monkeypatch):
    def full_speed(bundle: Bundle) -> Bundle:
        monkeypatch.setattr(bundle, "low", lambda obs, target: np.array([[0.22, 0.0]], dtype=np.float32))
        return bundle

    def guarded(mode: str = "auto", **values) -> ServeConfig:  # the guard alone: the collision monitor off
        return ServeConfig(guard=GuardConfig(mode=mode, **values), monitor=MonitorConfig(enabled=False))

    trained = full_speed(Bundle.load(trained_as(tmp_path, "task", guard_stop=0.3, guard_slow=0.6)))
    ctl = NavigationController(trained, guarded(), goal=(4.5, 0.5))
    assert _decide(ctl, 0.2) == 0.0 and ctl.status()["guard"] == {"stop": 0.3, "slow": 0.6, "capped": 1}
    plain = full_speed(Bundle.load(BUNDLE))                                    # trained without a guard
    assert _decide(NavigationController(plain, guarded(), goal=(4.5, 0.5)), 0.2) == pytest.approx(0.22)
    always = guarded("always", stop=0.3, slow=0.6)
    assert _decide(NavigationController(plain, always, goal=(4.5, 0.5)), 0.45) == pytest.approx(0.11)
    never = guarded("never")
    assert _decide(NavigationController(trained, never, goal=(4.5, 0.5)), 0.2) == pytest.approx(0.22)
