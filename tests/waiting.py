"""Waiting for what a test needs instead of sleeping a fixed time.

A fixed ``time.sleep`` is either too long (a slow suite) or, on a busy machine, too short (a flaky
one). These helpers wait for the thing itself, up to a deadline, and fail naming what never came:

- :func:`wait_until`: any condition;
- :func:`wait_for_subscriber`: the session that will publish on a key knows a subscriber of
  another session on it;
- :func:`wait_for_route`: the process listening at an endpoint (a sim bridge, a policy server)
  knows a subscriber on a key, so what it publishes there reaches that subscriber;
- :func:`flushed_messages`: what a running recorder has written so far, to wait on.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, TypeVar

import zenoh

from hddpg.zenoh_link import make_config, open_session

T = TypeVar("T")

# Long enough for a loaded machine; a healthy route takes milliseconds.
TIMEOUT = 20.0


def wait_until(condition: Callable[[], T], what: str, timeout: float = TIMEOUT, poll: float = 0.01) -> T:
    """Call ``condition`` until it returns something true and return that; fail after ``timeout``
    seconds with ``what`` (what was awaited) in the message."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"waited {timeout:g} s for {what}; it never came")
        time.sleep(poll)


def wait_for_subscriber(session: zenoh.Session, key: str, timeout: float = TIMEOUT) -> None:
    """Wait until ``session`` knows a subscriber matching ``key`` in another session, so that what
    it publishes there is delivered (its own subscribers do not count)."""
    probe = session.declare_publisher(key, allowed_destination=zenoh.Locality.REMOTE)
    try:
        wait_until(lambda: probe.matching_status.matching, f"a subscriber on '{key}'", timeout)
    finally:
        probe.undeclare()


def wait_for_route(endpoint: str, key: str, timeout: float = TIMEOUT) -> None:
    """Wait until the process listening at ``endpoint`` knows a subscriber matching ``key`` (its
    own, or one of a session connected to it), so that what it publishes there is delivered.

    A client session connected only to that endpoint sees exactly the subscribers that process
    has learnt of: when its probe matches, the process has the route."""
    client = open_session(make_config(mode="client", connect=[endpoint]))
    try:
        wait_for_subscriber(client, key, timeout)
    finally:
        client.close()


def flushed_messages(path: Path) -> list[tuple[str, int]]:
    """(topic, publish time) of each message a running ``hddpg record`` has flushed to its MCAP
    file so far, in file order (the recorder flushes at least every second)."""
    from mcap.exceptions import EndOfFile
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    topics: dict[int, str] = {}
    found = []
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message):
                    found.append((topics[record.channel_id], record.publish_time))
        except EndOfFile:  # the file ends inside the record being written
            pass
    return found
