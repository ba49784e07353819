"""The point of the project, end to end: the sim in realtime mode (sped up) and the policy server
as separate processes, connected only through Zenoh, reach the scenario-1 goal with the shipped
bundle; a recording of that run, evaluated offline, agrees with what the live run reported."""

from __future__ import annotations

import json
import queue
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import REPO, connect
from sim_bridge.process import BridgeProcess

BUNDLE = REPO / "models" / "hddpg_s1"
SPEED = 4.0


@pytest.mark.slow
def test_sim_and_server_reach_the_scenario_1_goal_and_offline_evaluation_agrees(tmp_path: Path):
    with BridgeProcess(mode="realtime", speed=SPEED, namespace="sim") as sim:
        s = connect(sim.endpoint)
        events: queue.SimpleQueue = queue.SimpleQueue()
        statuses: queue.SimpleQueue = queue.SimpleQueue()
        subs = [s.declare_subscriber("sim/sim/events", lambda smp: events.put(json.loads(smp.payload.to_bytes()))),
                s.declare_subscriber("sim/policy/status", lambda smp: statuses.put(json.loads(smp.payload.to_bytes())))]
        recording = tmp_path / "closed_loop.mcap"
        # one wildcard subscription keeps the order in which the sim published scan and odom
        recorder = subprocess.Popen([sys.executable, "-m", "hddpg", "record", "--keys", "sim/**", "--out",
                                     str(recording), "--connect", sim.endpoint, "--json"],
                                    stdout=subprocess.PIPE, text=True)
        assert json.loads(recorder.stdout.readline())["event"] == "ready"
        time.sleep(0.5)
        from hddpg.sim_link import SimLink
        link = SimLink(s, "sim")
        link.query("sim/reset", {"scenario": 1})  # a fresh episode at the maze start
        server = subprocess.Popen([sys.executable, "-m", "hddpg", "serve", "--bundle", str(BUNDLE),
                                   "--goal", "-2.5,2.5", "--namespace", "sim", "--connect", sim.endpoint, "--json"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        outcome = None
        deadline = time.monotonic() + 500 * 0.2 / SPEED + 30  # the scenario's 500 steps, sped up, plus start-up
        try:
            while time.monotonic() < deadline and outcome is None:
                try:
                    e = events.get(timeout=0.5)
                except queue.Empty:
                    continue
                if e["event"] in ("goal", "collision", "timeout"):
                    outcome = e
            time.sleep(1.0)
        finally:
            server.send_signal(signal.SIGTERM)
            out, err = server.communicate(timeout=20)
            time.sleep(0.5)
            recorder.send_signal(signal.SIGINT)
            recorder.communicate(timeout=20)
            link.close()
            for sub in subs:
                sub.undeclare()
            s.close()
    assert outcome is not None and outcome["event"] == "goal", (outcome, err[-2000:])
    live = [st for st in iter_queue(statuses) if st.get("success")]
    assert live, "the server never reported success"
    live_final = live[-1]

    from policy_server.offline import evaluate_recording
    report = evaluate_recording(recording, BUNDLE, goal=(-2.5, 2.5))
    assert report["success"] is True
    assert report["score"] == pytest.approx(live_final["score"], abs=1e-6)
    assert report["scored_steps"] == live_final["scored_steps"]
    cmp = report["comparison"]
    assert cmp["pairs"] >= 0.9 * report["scans_used"]
    assert cmp["mae_v"] < 1e-6 and cmp["mae_w"] < 1e-6  # offline the policy does what it did live


def iter_queue(q: queue.SimpleQueue):
    while not q.empty():
        yield q.get()
