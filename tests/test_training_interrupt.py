"""A training interrupted is not lost: SIGINT or SIGTERM writes a checkpoint (and says where),
``--resume`` says what it continues from and continues from there."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import torch

from trainer.runtime.checkpoint import read_episodes

EPISODES = 30


def train(*args: str) -> subprocess.Popen:
    """``hddpg train ARGS`` in a child process (torch on one thread)."""
    return subprocess.Popen([sys.executable, "-m", "hddpg", "train", "--quiet", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ, OMP_NUM_THREADS="1"))


def wait_for_episodes(proc: subprocess.Popen, log: Path, count: int, timeout: float = 120) -> None:
    """Wait until the episode log holds ``count`` episodes (the run is then well under way)."""
    deadline = time.monotonic() + timeout
    while not (log.is_file() and len(read_episodes(log)) >= count):
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline, f"{log}: fewer than {count} episodes after {timeout} s"
        time.sleep(0.05)


def stop(proc: subprocess.Popen, sig: int) -> tuple[int, str]:
    """Send ``sig``; the exit code and stderr (killed if it does not exit in time)."""
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        raise AssertionError(f"train did not exit after {signal.Signals(sig).name}: {err}") from None
    return proc.returncode, err


def checkpoint_progress(path: Path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=False)["progress"]


def test_sigint_and_sigterm_leave_a_checkpoint_that_resume_continues(tmp_path: Path):
    run = tmp_path / "run"
    trial = run / "trial_0"
    ckpt, log = trial / "checkpoint.pt", trial / "episodes.jsonl"
    first = train("--algo", "ddpg", "--episodes", str(EPISODES), "--max-steps", "20", "--set", "run.torch_threads=1",
                  "--set", "run.checkpoint_every=1000", "--out", str(run))
    try:
        wait_for_episodes(first, log, 2)
        code, err = stop(first, signal.SIGINT)
    finally:
        first.kill()
    assert code == 130, err
    done = checkpoint_progress(ckpt)  # only the interruption writes one (checkpoint_every is 1000)
    assert 2 <= done["episodes"] < EPISODES and len(read_episodes(log)) == done["episodes"]
    assert f"stopped by SIGINT: checkpoint {ckpt} (episode {done['episodes']}, {done['steps']} steps)" in err
    assert f"hddpg train --resume {run}" in err and not (trial / "summary.json").exists()

    second = train("--resume", str(run))
    try:
        wait_for_episodes(second, log, done["episodes"] + 2)
        code, err = stop(second, signal.SIGTERM)
    finally:
        second.kill()
    assert code == 130, err
    assert f"resumed from {ckpt}: episode {done['episodes']}, {done['steps']} steps" in err
    again = checkpoint_progress(ckpt)
    assert again["episodes"] >= done["episodes"] + 2 and again["steps"] > done["steps"]
    assert "stopped by SIGTERM" in err

    third = subprocess.run([sys.executable, "-m", "hddpg", "train", "--quiet", "--resume", str(run)],
                           capture_output=True, text=True, timeout=600, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert third.returncode == 0, third.stderr
    assert f"resumed from {ckpt}: episode {again['episodes']}" in third.stderr
    episodes = read_episodes(log)
    assert [e["episode"] for e in episodes] == list(range(1, EPISODES + 1))
    assert checkpoint_progress(ckpt)["episodes"] == EPISODES and (trial / "summary.json").is_file()


def test_summary_json_is_json(tmp_path: Path):
    run = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "hddpg", "train", "--quiet", "--algo", "ddpg", "--episodes", "1",
                        "--max-steps", "3", "--set", "run.torch_threads=1", "--out", str(run)],
                       capture_output=True, text=True, timeout=300, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert r.returncode == 0, r.stderr
    summary = json.loads((run / "trial_0" / "summary.json").read_text())
    assert summary["episodes"] == 1 and summary["algo"] == "ddpg"
