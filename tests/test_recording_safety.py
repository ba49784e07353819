"""Recordings that are not what they claim: refused with one clear line, the input never touched
(issue 9 item 7, issue 10 item 7)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest

from cli_run import hddpg, one_line_error
from conftest import REAL_BAG_DIRS, REPO
from hddpg.messages import encode_odom
from policy_server.recording import McapRecorder, open_recording

BUNDLE = REPO / "models" / "hddpg_s1"


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _ros1_bag(path: Path) -> Path:
    """A real ROS 1 bag with one message, written by rosbags."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    String = store.types["std_msgs/msg/String"]
    with Writer(path) as bag:
        conn = bag.add_connection("/chatter", String.__msgtype__, typestore=store)
        bag.write(conn, 42, store.serialize_ros1(String(data="hello"), String.__msgtype__))
    return path


def _killed_mcap(path: Path, messages: int = 20) -> Path:
    """An MCAP file cut short, as a hard-killed recorder leaves it."""
    rec = McapRecorder(path)
    for k in range(messages):
        rec.write("/odom", "nav_msgs/msg/Odometry", encode_odom(k, 0.1 * k, 0.0, 0.0, 0.1, 0.0), k, k)
    rec.close()
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 200])  # the summary and footer are gone
    return path


@pytest.fixture(params=["text", "ros1"])
def not_mcap(request, tmp_path: Path) -> tuple[Path, str]:
    if request.param == "text":
        path = tmp_path / "notes.mcap"
        path.write_text("these are my notes, not a recording\n")
        return path, "not an MCAP file"
    return _ros1_bag(tmp_path / "lab.bag"), "a ROS 1 bag"


def test_recover_refuses_what_is_not_mcap_and_never_touches_it(not_mcap, tmp_path: Path):
    path, expected = not_mcap
    before = _digest(path)
    one_line_error(hddpg("record", "--recover", str(path), "--json"), str(path), expected)
    assert _digest(path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # nothing written beside it


def test_recover_writes_a_new_file_and_refuses_to_overwrite_it(tmp_path: Path):
    killed = _killed_mcap(tmp_path / "run.mcap")
    before = _digest(killed)
    r = hddpg("record", "--recover", str(killed), "--json")
    assert r.returncode == 0, r.stderr
    out = tmp_path / "run.recovered.mcap"
    assert _digest(killed) == before
    assert open_recording(out).topics["/odom"][1] >= 15
    again = out.read_bytes()
    one_line_error(hddpg("record", "--recover", str(killed)), str(out), "--force")
    assert out.read_bytes() == again
    assert hddpg("record", "--recover", str(killed), "--force").returncode == 0
    one_line_error(hddpg("record", "--recover", str(killed), "--out", str(killed), "--force"),
                   "is the input")
    assert _digest(killed) == before


def test_recover_of_a_file_with_nothing_recoverable_writes_nothing(tmp_path: Path):
    path = tmp_path / "cut.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + os.urandom(64))
    one_line_error(hddpg("record", "--recover", str(path)), str(path), "no message could be recovered")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.mcap"]


@pytest.mark.parametrize("content, expected", [
    (b"", "it is empty"),
    (os.urandom(4096), "not an MCAP file"),
    (b"#ROSBAG V2.0\n" + os.urandom(64), "a ROS 1 bag"),
    (b"\x89MCAP0\r\n" + os.urandom(2048), "damaged MCAP"),
], ids=["empty", "random", "ros1", "damaged"])
def test_evaluate_a_bad_mcap_is_one_line_not_a_traceback(tmp_path: Path, content: bytes, expected: str):
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    r = hddpg("evaluate", "--recording", str(path), "--bundle", str(BUNDLE))
    one_line_error(r, str(path), expected)
    assert "Traceback" not in r.stderr and path.read_bytes() == content


def test_a_rosbag2_folder_or_its_database_is_not_recovered(tmp_path: Path):
    bag = REAL_BAG_DIRS[0]
    one_line_error(hddpg("record", "--recover", str(bag)), str(bag), "not a file")
    db3 = next(bag.glob("*.db3"))
    one_line_error(hddpg("record", "--recover", str(db3), "--out", str(tmp_path / "x.mcap")), "an SQLite file")


@pytest.mark.parametrize("command", [("replay",), ("evaluate", "--bundle", str(BUNDLE), "--recording")])
def test_a_missing_recording_is_no_such_file(tmp_path: Path, command: tuple[str, ...]):
    missing = tmp_path / "nowhere.mcap"
    one_line_error(hddpg(*command, str(missing)), str(missing), "no such file")
