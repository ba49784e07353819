"""The sim bridge's bounded inbox (issue 36, item 5), over real Zenoh on loopback against a real
bridge: a command flood is superseded, not queued; queries are answered through it; memory stays
bounded; a reset whose client gave up is not applied later; a well-behaved client loses nothing."""

from __future__ import annotations

import threading
import time
from typing import Iterator

import pytest

from benches.sim_flood import all_handled, publish_flood, rss_mb
from conftest import connect
from hddpg import keys
from hddpg.sim_link import SimLink
from hddpg.zenoh_link import free_port, loopback, make_config, open_session
from sim_bridge.inbox import BridgeInbox
from sim_bridge.process import BridgeProcess
from waiting import wait_until


@pytest.fixture()
def own_bridge() -> Iterator[BridgeProcess]:
    """A lockstep bridge of this test's own (its own port)."""
    with BridgeProcess() as proc:
        yield proc


@pytest.fixture()
def link(own_bridge: BridgeProcess) -> Iterator[SimLink]:
    session = connect(own_bridge.endpoint)
    lk = SimLink(session, "sim", timeout=5.0)
    lk.reset({})
    yield lk
    lk.close()
    session.close()


def test_a_100000_command_flood_is_superseded_and_reset_and_stats_are_answered_through_it(own_bridge, link):
    before = link.query(keys.SIM_STATS)
    rogue = connect(own_bridge.endpoint)
    flood = threading.Thread(target=publish_flood, args=(rogue, "sim", 100_000))
    flood.start()
    answered = []
    try:
        while flood.is_alive():  # each within SimLink's 5 s (they waited 37 s behind the queue before)
            answered.append(link.query(keys.SIM_STATS)["namespace"])
            answered.append(link.query(keys.SIM_RESET, {})["ok"])
        flood.join()
        after = all_handled(link, before, 100_000)  # the rogue stays open until its last command is in
    finally:
        flood.join()
        rogue.close()
    assert answered and set(answered) == {"sim", True}
    assert after["commands"] - before["commands"] == 100_000
    stepped = wait_until(lambda: (st := link.query(keys.SIM_STATS))["steps"] + st["superseded"]
                         - before["steps"] - before["superseded"] == 100_000 and st, "every command stepped or superseded")
    assert stepped["superseded"] - before["superseded"] > 90_000  # not one step per message
    link.reset({})
    link.step(0.0, 0.0)
    assert link.query(keys.SIM_STATS)["episode_step"] == 1  # nothing of the flood runs later


def test_a_well_behaved_client_never_has_a_command_superseded(link):
    before = link.query(keys.SIM_STATS)
    for _ in range(300):
        if link.step(0.05, 0.3).event:
            link.reset({})
    after = link.query(keys.SIM_STATS)
    assert after["steps"] - before["steps"] == after["commands"] - before["commands"] == 300
    assert after["superseded"] == before["superseded"]


def test_a_1000000_command_flood_leaves_the_bridge_memory_bounded(own_bridge, link):
    before = link.query(keys.SIM_STATS)
    rss_before = rss_mb(own_bridge.proc.pid)
    rogue = connect(own_bridge.endpoint)
    try:
        publish_flood(rogue, "sim", 1_000_000)
        all_handled(link, before, 1_000_000)
    finally:
        rogue.close()
    growth = rss_mb(own_bridge.proc.pid) - rss_before
    assert growth < 64, f"the bridge grew by {growth:.0f} MB (it grew by 167 MB with an unbounded queue)"
    assert link.query(keys.SIM_RESET, {})["ok"]


class _FakeQuery:
    parameters: dict[str, str] = {}


def test_queries_beyond_the_capacity_are_refused_not_queued():
    inbox = BridgeInbox(1, query_capacity=2)
    assert [inbox.put_query(0, "stats", _FakeQuery()) for _ in range(3)] == [True, True, False]
    assert inbox.counts(0)["queries_refused"] == 1 and len(inbox.take_queries()) == 2


def test_a_reset_whose_client_gave_up_is_not_applied_later():
    """The bridge in this process, its loop held in one slow step (as a stalled MuJoCo step would)
    while a client's reset times out; once the step ends the reset is refused, not applied."""
    from sim_bridge.bridge import SimBridge
    from sim_bridge.config import SimConfig
    from sim_bridge.maze import load_maze

    port = free_port()
    server = open_session(make_config(listen=[loopback(port)]))
    bridge = SimBridge(server, load_maze("paper"), SimConfig(), namespaces=["sim"], visuals=False)
    sim = bridge.slots[0].sim
    entered, release = threading.Event(), threading.Event()
    real_step = sim.step

    def slow_step(v: float, w: float):
        entered.set()
        release.wait()
        return real_step(v, w)

    sim.step = slow_step
    arrivals: list[float] = []
    real_put = bridge._inbox.put_query

    def put_query(index: int, kind: str, query) -> bool:
        arrivals.append(time.monotonic())
        return real_put(index, kind, query)

    bridge._inbox.put_query = put_query
    stop, ready = threading.Event(), threading.Event()
    loop = threading.Thread(target=bridge.run, args=(stop,), kwargs={"ready": ready.set})
    loop.start()
    client = open_session(make_config(connect=[loopback(port)]))
    link = SimLink(client, "sim", timeout=5.0)
    try:
        assert ready.wait(30)
        link.reset({})
        resets = link.query(keys.SIM_STATS)["resets"]
        link.send(0.1, 0.0)
        assert entered.wait(30)  # the loop is inside the slow step
        timeout = 0.4
        replies = list(client.get(f"sim/{keys.SIM_RESET}?{keys.QUERY_TIMEOUT}={timeout}", payload=b"{}",
                                  timeout=timeout))
        assert all(r.ok is None for r in replies)  # the client gave up: zenoh's own timeout error only
        wait_until(lambda: arrivals and time.monotonic() - arrivals[-1] > timeout / 2, "half the client's timeout")
        release.set()
        stats = link.query(keys.SIM_STATS)
        assert stats["resets"] == resets and stats["late_resets"] == 1  # refused, not applied
        assert link.query(keys.SIM_RESET, {})["ok"]  # a fresh one is
    finally:
        release.set()
        stop.set()
        loop.join(10)
        link.close()
        client.close()
        bridge.close()
        server.close()
