"""Nothing is overwritten silently, and a recorder that hears nothing says so (issue 10 item 2)."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from cli_run import hddpg, one_line_error
from hddpg.errors import ConfigError
from hddpg.messages import encode_odom
from hddpg.overwrite import atomic_output, refuse_existing
from hddpg.zenoh_link import free_port, loopback
from policy_server.recording import McapRecorder, open_recording


def _recording(path: Path, messages: int = 50) -> bytes:
    rec = McapRecorder(path)
    for k in range(messages):
        rec.write("/odom", "nav_msgs/msg/Odometry", encode_odom(k, 0.01 * k, 0.0, 0.0, 0.1, 0.0), k, k)
    rec.close()
    return path.read_bytes()


def _nowhere() -> str:
    """An endpoint nothing listens on."""
    return loopback(free_port())


def test_record_refuses_an_existing_mcap_and_replaces_it_only_with_force(tmp_path: Path):
    out = tmp_path / "lab.mcap"
    before = _recording(out)
    one_line_error(hddpg("record", "--keys", "scan", "--out", str(out), "--connect", _nowhere()),
                   str(out), "already exists", "--force")
    assert out.read_bytes() == before
    r = hddpg("record", "--keys", "scan", "--out", str(out), "--connect", _nowhere(), "--duration", "0.2",
              "--force", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.splitlines()[-1])["messages"] == 0 and open_recording(out).topics == {}


def test_record_refuses_an_existing_rosbag2_folder(tmp_path: Path):
    bag = tmp_path / "bag"
    r = hddpg("record", "--keys", "scan", "--format", "rosbag2", "--out", str(bag), "--connect", _nowhere(),
              "--duration", "0.2")
    assert r.returncode == 0 and (bag / "metadata.yaml").is_file(), r.stderr
    first = (bag / "metadata.yaml").read_bytes()
    one_line_error(hddpg("record", "--keys", "scan", "--format", "rosbag2", "--out", str(bag)),
                   str(bag), "already exists", "--force")
    assert (bag / "metadata.yaml").read_bytes() == first
    r = hddpg("record", "--keys", "scan", "--format", "rosbag2", "--out", str(bag), "--connect", _nowhere(),
              "--duration", "0.2", "--force")
    assert r.returncode == 0 and (bag / "metadata.yaml").is_file(), r.stderr


def test_force_never_removes_a_folder_that_is_not_a_bag(tmp_path: Path):
    mine = tmp_path / "thesis"
    mine.mkdir()
    (mine / "chapter1.tex").write_text("precious")
    one_line_error(hddpg("record", "--keys", "scan", "--format", "rosbag2", "--out", str(mine), "--force"),
                   str(mine), "not a rosbag2 folder")
    assert (mine / "chapter1.tex").read_text() == "precious"


def _run_folder(tmp_path: Path) -> Path:
    run = tmp_path / "run"
    (run / "trial_0").mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({"run": {"algo": "hddpg", "scenario": 1}}))
    lines = [json.dumps({"episode": k + 1, "score": float(k), "success": k % 2 == 0}) for k in range(30)]
    (run / "trial_0" / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    return run


def test_plot_refuses_to_overwrite_its_default_curves_png(tmp_path: Path):
    run = _run_folder(tmp_path)
    picture = tmp_path / "curves.png"
    picture.write_bytes(b"my own figure")
    one_line_error(hddpg("plot", str(run), cwd=tmp_path, timeout=60), "curves.png", "already exists", "--force")
    assert picture.read_bytes() == b"my own figure"
    r = hddpg("plot", str(run), "--force", cwd=tmp_path, timeout=60)
    assert r.returncode == 0, r.stderr
    assert picture.read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curves.png", "run"]  # no temporary left


def test_refuse_existing_and_atomic_output(tmp_path: Path):
    out = tmp_path / "model"
    refuse_existing(out, False, "bundle")
    out.mkdir()
    with pytest.raises(ConfigError, match=f"{out}: bundle folder already exists; pass --force"):
        refuse_existing(out, False, "bundle")
    refuse_existing(out, True, "bundle")
    target = tmp_path / "a.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_output(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "model"]
    with atomic_output(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new"


def test_a_recorder_that_hears_nothing_says_so(tmp_path: Path):
    endpoint = _nowhere()
    out = tmp_path / "quiet.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "hddpg", "record", "--keys", "scan", "odom",
                             "--namespace", "tb3", "--out", str(out), "--connect", endpoint],
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    warning = ""
    deadline = time.monotonic() + 60
    try:
        while "nothing received" not in warning and time.monotonic() < deadline:
            if select.select([proc.stderr], [], [], 0.5)[0]:
                warning = proc.stderr.readline()
                assert warning or proc.poll() is None, "the recorder exited"
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)
    assert "nothing received on tb3/scan, tb3/odom" in warning and endpoint in warning
    assert "--namespace" in warning and "endpoint" in warning
    assert proc.returncode == 0 and open_recording(out).topics == {}
