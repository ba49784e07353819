"""Recordings that are damaged or meet a full disk (issue 36, item 6): damaged MCAP chunks are
reported (where, what they held) by replay, evaluate --recording and record --recover, never
skipped silently; a recorder on a full disk stops with one line and leaves what it wrote
readable. The chunked MCAP files are made from the real TurtleBot3 bags."""

from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest

from cli_run import hddpg, one_line_error
from conftest import REAL_BAG_DIRS, REPO
from hddpg.messages import TYPESTORE, encode_scan
from hddpg.zenoh_link import free_port, loopback, make_config, open_session
from policy_server.recording import open_recording
from waiting import wait_until

BUNDLE = REPO / "models" / "hddpg_s1"
SCANS = 100


def chunked_mcap(out: Path, scans: int = SCANS) -> Path:
    """The first ``scans`` scans of a real bag with their odometry and commands, as an MCAP file
    of 32 KiB uncompressed chunks (as ``ros2 bag`` writes them, with CRCs and message indexes)."""
    from mcap.writer import CompressionType, Writer

    channels: dict[str, int] = {}
    seen = 0
    with open(out, "wb") as f:
        w = Writer(f, chunk_size=32 * 1024, compression=CompressionType.NONE)
        w.start(profile="ros2", library="test")
        for m in open_recording(REAL_BAG_DIRS[0]).messages():
            if m.topic not in ("/scan", "/odom", "/cmd_vel"):
                continue
            if m.topic not in channels:
                msgdef, _ = TYPESTORE.generate_msgdef(m.typename, ros_version=2)
                channels[m.topic] = w.register_channel(m.topic, "cdr", w.register_schema(m.typename, "ros2msg",
                                                                                         msgdef.encode()))
            w.add_message(channels[m.topic], log_time=m.log_time, data=m.data, publish_time=m.log_time)
            seen += m.topic == "/scan"
            if seen == scans:
                break
        w.finish()
    return out


def second_chunk(path: Path):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return summary.chunk_indexes[1], summary.statistics.message_count


def bad_crc(path: Path, at: int) -> None:
    """Flip the CRC field of the chunk at byte ``at`` (opcode, length, two times, the size, then the CRC)."""
    data = bytearray(path.read_bytes())
    data[at + 9 + 24] ^= 0xFF
    path.write_bytes(data)


def corrupt_400_bytes(path: Path, at: int) -> None:
    data = bytearray(path.read_bytes())
    data[at + 100: at + 500] = bytes(range(200)) * 2
    path.write_bytes(data)


@pytest.fixture(params=["bad_crc", "400_corrupted_bytes"])
def damaged(request, tmp_path: Path) -> tuple[Path, dict]:
    """A chunked recording with its second chunk damaged, and what that chunk held."""
    path = chunked_mcap(tmp_path / "run.mcap")
    chunk, total = second_chunk(path)
    (bad_crc if request.param == "bad_crc" else corrupt_400_bytes)(path, chunk.chunk_start_offset)
    return path, {"offset": chunk.chunk_start_offset, "bytes": chunk.chunk_length, "total": total,
                  "log_time_ns": [chunk.message_start_time, chunk.message_end_time]}


def check_report(report: dict, lost: dict) -> int:
    """The report names the damaged chunk, where it was and its time range; the count it lost."""
    [chunk] = report["damaged_chunks"] if "damaged_chunks" in report else report["damage"]
    assert (chunk["offset"], chunk["bytes"], chunk["log_time_ns"]) == (lost["offset"], lost["bytes"], lost["log_time_ns"])
    assert chunk["messages"] == sum(chunk["topics"].values()) > 0 and set(chunk["topics"]) <= {"/scan", "/odom",
                                                                                                "/cmd_vel"}
    assert "crc validation failed" in chunk["reason"]
    return chunk["messages"]


def test_replay_reports_a_damaged_chunk_and_replays_the_rest(damaged):
    path, lost = damaged
    r = hddpg("replay", str(path), "--max", "--json", "--listen", loopback(free_port()))
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    n = check_report(result, lost)
    assert result["lost_messages"] == n and result["messages"] == lost["total"] - n
    assert f"chunk at byte {lost['offset']}" in r.stderr and "are lost" in r.stderr


def test_evaluate_recording_reports_a_damaged_chunk(damaged):
    path, lost = damaged
    r = hddpg("evaluate", "--recording", str(path), "--bundle", str(BUNDLE), "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    n = check_report(report, lost)
    scans_lost = report["damaged_chunks"][0]["topics"].get("/scan", 0)
    assert report["scans_in_recording"] == SCANS - scans_lost and report["lost_messages"] == n


def test_recover_reports_the_damage_and_keeps_the_chunks_after_it(damaged, tmp_path: Path):
    path, lost = damaged
    r = hddpg("record", "--recover", str(path), "--out", str(tmp_path / "saved.mcap"), "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    n = check_report(report, lost)
    assert report["messages"] == lost["total"] - n
    saved = open_recording(tmp_path / "saved.mcap")
    assert saved.damage == [] and sum(c for _, c in saved.topics.values()) == lost["total"] - n


# ------------------------------------------------------------------ full disks

@pytest.fixture()
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 2 MB tmpfs (needs root: skipped, saying so, where mounting is not allowed)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(disk)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a 2 MB tmpfs here ({r.stderr.strip() or r.returncode}); the RLIMIT_FSIZE "
                    "test below covers the path where no room can be made")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def record_until_it_stops(out: Path, *extra: str, limit_bytes: int | None = None) -> subprocess.CompletedProcess:
    """``hddpg record`` of a scan stream published until the recorder exits (a full disk)."""
    port = free_port()
    session = open_session(make_config(listen=[loopback(port)]))

    def limited() -> None:  # a file size limit, with SIGXFSZ ignored: writes beyond it fail with EFBIG
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    proc = subprocess.Popen([sys.executable, "-m", "hddpg", "record", "--keys", "rec/scan", "--out", str(out),
                             "--connect", loopback(port), "--json", *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=limited if limit_bytes else None)
    pub = session.declare_publisher("rec/scan")
    try:
        wait_until(lambda: pub.matching_status.matching, "the recorder's subscription")
        k = 0
        while proc.poll() is None:
            k += 1
            pub.put(encode_scan(k * 1000, np.full(360, 1.5 + (k % 7) * 0.1, np.float32), angle_min=0.0,
                                angle_increment=0.0174533, range_min=0.12, range_max=3.5, scan_time=0.2))
            time.sleep(0.0005)
        out_text, err_text = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        pub.undeclare()
        session.close()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out_text, err_text)


def stopped(r: subprocess.CompletedProcess, *expected: str) -> str:
    """The recorder exited 2 with no traceback, its last line an ``error:`` holding each of ``expected``
    (the line before it is its 'recording ... to ...' start)."""
    line = r.stderr.strip().splitlines()[-1]
    assert r.returncode == 2 and "Traceback" not in r.stderr and "error:" in line, r.stderr
    for text in expected:
        assert text in line, line
    return line


def messages_said(line: str) -> int:
    """The message count the recorder's last line gives."""
    words = line.split()
    return int(next(words[k + 1] for k, w in enumerate(words) if w == "after" and words[k + 1].isdigit()))


def test_record_on_a_full_disk_stops_in_one_line_with_a_complete_mcap(small_disk: Path):
    out = small_disk / "run.mcap"
    r = record_until_it_stops(out)
    line = stopped(r, str(out), "the disk is full", "the file is complete")
    recording = open_recording(out)  # no --recover needed: summary and footer are in
    assert recording.topics["/rec/scan"][1] == messages_said(line) > 300
    assert sorted(p.name for p in small_disk.iterdir()) == ["run.mcap"]  # the reserve is gone
    recover = hddpg("record", "--recover", str(out))  # beside it, on the full disk
    one_line_error(recover, "cannot write the recovered file there", "give --out a path on a disk with room")
    assert sorted(p.name for p in small_disk.iterdir()) == ["run.mcap"]


def test_record_beyond_a_file_size_limit_says_where_to_recover_to(tmp_path: Path):
    """EFBIG: releasing the reserve makes no room; the file is cut back to its last complete message."""
    out = tmp_path / "run.mcap"
    r = record_until_it_stops(out, limit_bytes=1 << 20)
    line = stopped(r, str(out), "File too large", "hddpg record --recover", "--out DIR/run.recovered.mcap")
    assert out.stat().st_size <= 1 << 20
    report = hddpg("record", "--recover", str(out), "--out", str(tmp_path / "saved.mcap"), "--json")
    assert report.returncode == 0, report.stderr
    assert json.loads(report.stdout)["messages"] == messages_said(line) > 200


def test_a_rosbag2_bag_on_a_full_disk_keeps_the_messages_written_before(small_disk: Path):
    out = small_disk / "bag"
    r = record_until_it_stops(out, "--format", "rosbag2")
    line = stopped(r, str(out), "the disk is full", "the bag keeps the")
    kept = int(line.split("the bag keeps the ")[1].split()[0])
    assert kept > 100 and open_recording(out).topics["/rec/scan"][1] == kept
