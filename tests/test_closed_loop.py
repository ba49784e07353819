"""The point of the project, end to end: the sim in realtime mode (sped up) and the policy server
as separate processes, connected only through Zenoh, with a recorder listening; the shipped
bundle reaches the scenario-1 goal, and the recording, evaluated offline, agrees with what the
live run reported."""

from __future__ import annotations

import json
import queue
import signal
import subprocess
import sys
import time
from typing import Any

import pytest

from conftest import REPO, connect
from sim_bridge.process import BridgeProcess
from waiting import flushed_messages, wait_for_route, wait_until

BUNDLE = REPO / "models" / "hddpg_s1"
SPEED = 2.0


@pytest.fixture(scope="module")
def live_run(tmp_path_factory) -> dict[str, Any]:
    """One live closed-loop episode of scenario 1, recorded."""
    recording = tmp_path_factory.mktemp("live") / "closed_loop.mcap"
    with BridgeProcess(mode="realtime", speed=SPEED, namespace="sim") as sim:
        s = connect(sim.endpoint)
        events: queue.SimpleQueue = queue.SimpleQueue()
        events_sub = s.declare_subscriber("sim/sim/events", lambda smp: events.put(json.loads(smp.payload.to_bytes())))
        status: dict[str, Any] = {}  # the server's latest
        status_sub = s.declare_subscriber("sim/policy/status", lambda smp: status.update(json.loads(smp.payload.to_bytes())))
        wait_for_route(sim.endpoint, "sim/sim/events")
        # one wildcard subscription keeps the order in which the sim published scan and odom
        recorder = subprocess.Popen([sys.executable, "-m", "hddpg", "record", "--keys", "sim/**", "--out",
                                     str(recording), "--connect", sim.endpoint, "--json"],
                                    stdout=subprocess.PIPE, text=True)
        assert json.loads(recorder.stdout.readline())["event"] == "ready"
        wait_for_route(sim.endpoint, "sim/scan")  # only the recorder asks for it
        for r in s.get("sim/sim/reset", payload=b'{"scenario": 1}', timeout=5):
            assert r.ok is not None
        server = subprocess.Popen([sys.executable, "-m", "hddpg", "serve", "--bundle", str(BUNDLE),
                                   "--goal", "-2.5,2.5", "--namespace", "sim", "--connect", sim.endpoint, "--json",
                                   # each command stamped with the scan it answers: offline pairs by it
                                   "--twist-stamped",
                                   # exact odometry: the server's arrival is the sim's l_b, no margin, and
                                   # no localiser (its map, digested beside the loop, comes at a moment
                                   # the recording does not hold)
                                   "--set", "arrival_margin=0.0", "--no-localize"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        outcome = None
        deadline = time.monotonic() + 500 * 0.2 / SPEED + 30  # the scenario's 500 steps, sped up
        try:
            while time.monotonic() < deadline and outcome is None:
                try:
                    e = events.get(timeout=0.5)
                except queue.Empty:
                    continue
                if e["event"] in ("goal", "collision", "timeout"):
                    outcome = e
            if outcome is not None and outcome["event"] == "goal":
                wait_until(lambda: status.get("success"), "the server to see the goal the sim reported")
        finally:
            server.send_signal(signal.SIGTERM)
            out, err = server.communicate(timeout=20)
            final = json.loads(out.strip().splitlines()[-1]) if out.strip() else {}  # its status as it stopped
            if final.get("last_scan_stamp_ns"):  # the recording holds every scan the server used
                wait_until(lambda: any(topic == "/sim/scan" and stamp > final["last_scan_stamp_ns"]
                                       for topic, stamp in flushed_messages(recording)),
                           "the recorder to write a scan newer than the server's last")
            recorder.send_signal(signal.SIGINT)
            recorder.communicate(timeout=20)
            status_sub.undeclare()
            events_sub.undeclare()
            s.close()
    assert final.get("event") == "stopped", err[-2000:]
    return {"outcome": outcome, "status": final, "recording": recording, "stderr": err}


@pytest.mark.slow
def test_sim_and_server_reach_the_scenario_1_goal(live_run):
    outcome = live_run["outcome"]
    assert outcome is not None and outcome["event"] == "goal", (outcome, live_run["stderr"][-2000:])
    assert live_run["status"]["success"] is True, json.dumps([outcome, live_run["status"]])


@pytest.mark.slow
def test_offline_evaluation_of_the_recording_agrees_with_the_live_run(live_run):
    from policy_server.config import LocalizeConfig, ServeConfig
    from policy_server.offline import evaluate_recording

    live = live_run["status"]
    report = evaluate_recording(live_run["recording"], BUNDLE, goal=(-2.5, 2.5),
                                stamps=(live["first_scan_stamp_ns"], live["last_scan_stamp_ns"]),
                                config=ServeConfig(arrival_margin=0.0, localize=LocalizeConfig(mode="never")))
    assert report["success"] is live["success"]
    superseded = live["dropped"].get("scan_superseded", 0)
    if superseded:
        # the machine stalled the live server for more than a scan period: it acted on the newest
        # scan and superseded the others (docs/safety.md, floods), which offline replay handles,
        # those inside the window of the stamps the server handled (one superseded before its
        # first or after its last handled scan lies outside)
        assert live["scans"] <= report["scans_decoded"] <= live["scans"] + superseded
        return
    assert report["score"] == pytest.approx(live["score"], abs=1e-6)
    assert report["scored_steps"] == live["scored_steps"]
    cmp = report["comparison"]
    assert cmp["pairs"] >= 0.9 * report["scans_used"]
    assert cmp["mae_v"] < 1e-6 and cmp["mae_w"] < 1e-6  # offline the policy does what it did live
