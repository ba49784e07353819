"""Hostile and careless requests to a real bridge process over Zenoh: each gets a JSON error naming
the field, and the bridge keeps serving (issue 9 item 6)."""

from __future__ import annotations

import json
import time

import pytest
import zenoh

from hddpg import keys
from sim_bridge.maze import load_maze

RESET = keys.join("sim", keys.SIM_RESET)


def _ask(session: zenoh.Session, key: str, payload: bytes | None, timeout: float = 20.0) -> list[zenoh.Reply]:
    """The replies to one query, asked again until some arrive (the route may not be up yet)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        replies = list(session.get(key, payload=payload, timeout=5))
        if replies:
            return replies
        time.sleep(0.05)  # no queryable routed yet: ask again
    raise AssertionError(f"{key}: no reply within {timeout} s")


def _error(session: zenoh.Session, payload: bytes) -> str:
    """The error of the one reply a reset request gets; fails if it was accepted."""
    [reply] = _ask(session, RESET, payload)
    assert reply.err is not None, f"accepted: {reply.ok.payload.to_bytes()[:200]!r}"
    body = json.loads(reply.err.payload.to_bytes())
    assert body["ok"] is False
    return body["error"]


def _reset_ok(session: zenoh.Session, request: dict) -> dict:
    [reply] = _ask(session, RESET, json.dumps(request).encode())
    assert reply.ok is not None, reply.err.payload.to_bytes()
    return json.loads(reply.ok.payload.to_bytes())


def _assert_serving(bridge, session: zenoh.Session) -> None:
    """The bridge process is alive and answers a valid reset and its stats."""
    assert bridge.alive, bridge.log_tail()
    assert _reset_ok(session, {"scenario": 1, "seed": 2})["ok"] is True
    [stats] = _ask(session, keys.join("sim", keys.SIM_STATS), None)
    assert json.loads(stats.ok.payload.to_bytes())["namespace"] == "sim"


@pytest.mark.parametrize("payload, field", [
    (json.dumps({"jitter_yaw": 1e308}).encode(), "'jitter_yaw'"),
    (b'{"seed": ' + b"7" * 5000 + b"}", "'seed'"),
    (b"[" * 100_000, "request"),
    (b"[" * 10_000, "request nests too deeply"),
    (json.dumps({"jitter_xy": 100}).encode(), "'jitter_xy'"),
    (json.dumps({"seed": 2**63}).encode(), "'seed'"),
    (json.dumps({"max_steps": 10**12}).encode(), "'max_steps'"),
    (b'{"goal": [1e400, 0]}', "'goal x'"),
    (b'{"scenario": ' + b"1" * 4400 + b"}", "'scenario'"),
    (b'{"jitter_yaw": NaN}', "'jitter_yaw'"),
])
def test_a_bad_reset_gets_an_error_naming_the_field_and_the_bridge_keeps_serving(bridge, session, payload,
                                                                                 field):
    assert field in _error(session, payload)
    _assert_serving(bridge, session)


def test_jitter_xy_is_bounded_by_half_a_cell(bridge, session):
    error = _error(session, json.dumps({"jitter_xy": 0.51}).encode())
    assert "'jitter_xy'" in error and "0.5" in error
    assert _reset_ok(session, {"jitter_xy": 0.5, "seed": 1})["ok"] is True


def test_a_jittered_start_stays_inside_the_maze(bridge, session):
    """From 0.3 m before the east wall, a 0.5 m jitter draws some starts beyond it: those are refused
    (naming jitter_xy), every accepted one lies inside the maze."""
    maze = load_maze("paper")
    refused, accepted = [], []
    for seed in range(60):
        [reply] = _ask(session, RESET, json.dumps({"start": [4.7, 0.5, 0.0], "jitter_xy": 0.5,
                                                   "seed": seed}).encode())
        if reply.err is not None:
            refused.append(json.loads(reply.err.payload.to_bytes())["error"])
        else:
            accepted.append(json.loads(reply.ok.payload.to_bytes())["start"])
    assert accepted and all(maze.inside(x, y) for x, y, _ in accepted)
    assert any("'jitter_xy'" in e and "outside the maze" in e for e in refused)
    _assert_serving(bridge, session)


def test_the_wall_crossing_check_of_a_jittered_start():
    maze = load_maze("paper")
    assert maze.crosses_wall((4.7, 0.5), (5.1, 0.5))          # the outer wall
    assert maze.crosses_wall((1.7, 0.5), (2.2, 0.6))          # the wall on x = 2 beside the start room
    assert not maze.crosses_wall((1.7, 0.5), (1.9, 0.1))
    assert not maze.crosses_wall((0.5, 0.5), (0.5, -0.4))     # an open boundary


def test_a_wildcard_query_never_resets(bridge, session):
    before = json.loads(_ask(session, keys.join("sim", keys.SIM_STATS), None)[0].ok.payload.to_bytes())
    replies = _ask(session, "sim/**", None)
    errors = [json.loads(r.err.payload.to_bytes())["error"] for r in replies if r.err is not None]
    assert any("exact key sim/sim/reset" in e for e in errors)
    after = json.loads(_ask(session, keys.join("sim", keys.SIM_STATS), None)[0].ok.payload.to_bytes())
    assert after["resets"] == before["resets"]
    _assert_serving(bridge, session)


def test_garbage_on_every_key_does_not_end_the_bridge(bridge, session):
    """Random bytes and oversized payloads on cmd_vel and the maze and stats queryables."""
    junk = [b"", b"\x00\x01\x00\x00" + b"\xff" * 200, b"[" * 100_000, bytes(range(256)) * 64]
    pub = session.declare_publisher(keys.join("sim", "cmd_vel"))
    for payload in junk:
        pub.put(payload)
        for name in (keys.SIM_MAZE, keys.SIM_STATS):
            assert _ask(session, keys.join("sim", name), payload)[0].ok is not None
    pub.undeclare()
    _assert_serving(bridge, session)
