"""Scale-out: a router, several bridge processes announcing themselves by liveliness, a trainer
that discovers them, survives one disappearing and takes it back when it returns."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from hddpg.zenoh_link import free_port, loopback
from sim_bridge.process import BridgeProcess
from trainer.runtime.checkpoint import read_episodes
from waiting import wait_for_subscriber, wait_until


def _router(port: int) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "hddpg", "router", "--listen", loopback(port), "--json"],
                            stdout=subprocess.PIPE, text=True)
    assert json.loads(proc.stdout.readline())["event"] == "ready"
    return proc


def _bridge(namespace: str, router: int) -> BridgeProcess:
    return BridgeProcess(namespace=namespace, extra_args=("--connect", loopback(router))).start()


def test_router_joins_sessions():
    from hddpg.zenoh_link import make_config, open_session

    port = free_port()
    router = _router(port)
    try:
        a = open_session(make_config(mode="client", connect=[loopback(port)]))
        b = open_session(make_config(mode="client", connect=[loopback(port)]))
        got = []
        sub = b.declare_subscriber("ping", lambda s: got.append(s.payload.to_bytes()))
        wait_for_subscriber(a, "ping")
        a.put("ping", b"hello")
        a.put("ping", b"end")  # delivered in order: once it is in, nothing more is on its way
        wait_until(lambda: got[-1:] == [b"end"], "the second message through the router")
        assert got == [b"hello", b"end"]
        sub.undeclare()
        a.close()
        b.close()
    finally:
        router.terminate()
        router.wait(10)


# More episodes than the test needs: it stops the trainer (SIGINT) once the returning bridge
# has been used again, however slow the machine is.
EPISODES = 5000


@pytest.mark.slow
def test_trainer_discovers_bridges_survives_one_vanishing_and_takes_it_back(tmp_path: Path):
    port = free_port()
    router = _router(port)
    bridges = [_bridge("farm/a", port), _bridge("farm/b", port)]
    out = tmp_path / "run"
    trainer = subprocess.Popen(
        [sys.executable, "-m", "hddpg", "train", "--algo", "hddpg", "--discover", "--namespace", "farm",
         "--envs", "2", "--connect", loopback(port), "--episodes", str(EPISODES), "--max-steps", "30",
         "--set", "learn.batch_size=32", "--set", "bridge.step_timeout=2", "--set", "bridge.fault_timeout=30",
         "--out", str(out), "--quiet", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = out / "trial_0" / "episodes.jsonl"
    try:
        wait_until(lambda: log.exists() and len(read_episodes(log)) >= 4, "4 episodes logged", timeout=180)
        assert {e["namespace"] for e in read_episodes(log)} == {"farm/a", "farm/b"}
        bridges[1].kill()                      # one bridge vanishes mid-run
        killed_at = len(read_episodes(log))
        wait_until(lambda: len(read_episodes(log)) >= killed_at + 4, "4 more episodes with one bridge", timeout=180)
        during = read_episodes(log)[killed_at + 1:]
        assert during and all(e["namespace"] == "farm/a" for e in during)
        bridges[1] = _bridge("farm/b", port)   # and comes back
        back_from = killed_at + len(during) + 1
        wait_until(lambda: any(e["namespace"] == "farm/b" for e in read_episodes(log)[back_from:]),
                   "the returning bridge to be used again", timeout=180)
        trainer.send_signal(signal.SIGINT)     # stops between two steps and writes its checkpoint
        stdout, stderr = trainer.communicate(timeout=240)
        assert trainer.returncode == 130, stderr[-3000:]
    finally:
        if trainer.poll() is None:
            trainer.kill()
        for b in bridges:
            b.stop()
        router.terminate()
        router.wait(10)
    episodes = read_episodes(log)
    assert [e["episode"] for e in episodes] == list(range(1, len(episodes) + 1))
    assert all(e["steps"] <= 30 for e in episodes)
    assert "stopped by SIGINT" in stderr and (out / "trial_0" / "checkpoint.pt").exists()
