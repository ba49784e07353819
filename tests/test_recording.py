"""Record and replay of sensor streams, and offline evaluation: real Zenoh, the real sim, the
real recordings, and mcap-ros2-support as an independent decoder."""

from __future__ import annotations

import hashlib
import json
import os
import queue
import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import REAL_BAG_DIRS, REAL_BAGS, REPO, SHIPPED_BAGS, connect
from hddpg.sim_link import SimLink
from hddpg.zenoh_link import free_port, loopback, make_config, open_session
from policy_server.recording import (JSON, McapRecorder, RecordingError, open_recording, parse_key_types,
                                     recover, topic_of, type_of)
from policy_server.replay import key_of, parse_remaps, replay
from waiting import flushed_messages, wait_for_route, wait_for_subscriber, wait_until

BUNDLE = REPO / "models" / "hddpg_s1"
BAGS = REAL_BAG_DIRS


def test_the_real_recordings_are_there():
    assert len(BAGS) == 2, (f"expected the two real TurtleBot3 bags (sesasr_*) in {REAL_BAGS}; they ship in "
                            f"{SHIPPED_BAGS} (HDDPG_REAL_TB3 points at another copy)")


def test_the_shipped_recordings_are_complete_and_used_by_default():
    """A fresh clone tests against its own copy of the bags: every file there, byte for byte as
    SHA256SUMS lists it, with the licence and origin beside them."""
    listed = dict(reversed(line.split(maxsplit=1)) for line in (SHIPPED_BAGS / "SHA256SUMS").read_text().splitlines())
    present = {str(f.relative_to(SHIPPED_BAGS)): f for f in SHIPPED_BAGS.glob("sesasr_*/*")}
    assert sorted(listed) == sorted(present) and len(present) == 4
    for name, f in present.items():
        assert hashlib.sha256(f.read_bytes()).hexdigest() == listed[name], f"{f} differs from SHA256SUMS"
    assert "Apache License" in (SHIPPED_BAGS / "LICENSE").read_text()
    assert "yousefh112/SESASR_labs" in (SHIPPED_BAGS / "NOTICE").read_text()
    assert "Apache" in (SHIPPED_BAGS / "PROVENANCE.md").read_text()
    if not os.environ.get("HDDPG_REAL_TB3"):
        assert REAL_BAGS == SHIPPED_BAGS and [b.parent for b in BAGS] == [SHIPPED_BAGS] * 2


def _hddpg(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hddpg", *args], capture_output=True, text=True, timeout=timeout)


def test_message_types_come_from_rmw_keys_arguments_and_standard_names():
    rmw = "0/scan/sensor_msgs::msg::dds_::LaserScan_/RIHS01_" + "a" * 64
    assert type_of(rmw, {}) == "sensor_msgs/msg/LaserScan" and topic_of(rmw) == "/scan"
    assert type_of("tb3_0/odom", {}) == "nav_msgs/msg/Odometry" and topic_of("tb3_0/odom") == "/tb3_0/odom"
    assert type_of("sim/sim/events", {}) == JSON and type_of("x/policy/status", {}) == JSON
    keys_, explicit = parse_key_types(["my/pose:geometry_msgs/msg/PoseStamped", "scan", rmw])
    assert keys_ == ["my/pose", "scan", rmw] and type_of("my/pose", explicit) == "geometry_msgs/msg/PoseStamped"
    assert type_of("something/else", {}) is None
    with pytest.raises(RecordingError, match="unknown message type 'no/msg/Such'"):
        parse_key_types(["a:no/msg/Such"])


def _record(endpoint: str, out: Path, keys: list[str], *extra: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "hddpg", "record", "--keys", *keys, "--out", str(out),
                             "--connect", endpoint, "--json", *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert json.loads(proc.stdout.readline())["event"] == "ready", proc.stderr.read()
    for key in keys:  # what the bridge publishes reaches the recorder
        wait_for_route(endpoint, key)
    return proc


def _drive(endpoint: str, steps: int, recorded: list[str]) -> None:
    """Reset and drive the bridge's robot ``steps`` steps from a session of its own, once that
    session knows the recorder (peers link directly: what it publishes, the recorder records)."""
    s = connect(endpoint)
    for key in recorded:
        wait_for_subscriber(s, key)
    link = SimLink(s, "sim")
    try:
        link.reset({})
        for k in range(steps):
            if link.step(0.15, 0.6 * np.sin(0.2 * k)).event:
                link.reset({})
    finally:
        link.close()
        s.close()


def _wait_flushed(out: Path, at_least: dict[str, int]) -> None:
    """Wait until the running recorder has flushed at least so many messages of each topic."""
    def enough() -> bool:
        topics = [topic for topic, _ in flushed_messages(out)]
        return all(topics.count(topic) >= n for topic, n in at_least.items())
    wait_until(enough, f"{at_least} messages in {out}")


def _replay_to_a_subscriber(recording, namespace: str) -> tuple[dict, list[tuple[str, bytes]]]:
    """Replay ``recording`` as fast as possible under ``namespace`` from one session to a
    subscriber on another: the replay's report and the (key, payload) of each message received."""
    port = free_port()
    pub = open_session(make_config(listen=[loopback(port)]))
    sub = open_session(make_config(connect=[loopback(port)]))
    got: queue.SimpleQueue = queue.SimpleQueue()
    s = sub.declare_subscriber(f"{namespace}/**", lambda smp: got.put((str(smp.key_expr), smp.payload.to_bytes())))
    try:
        wait_for_subscriber(pub, f"{namespace}/**")
        result = replay(pub, recording, namespace=namespace, rate=None)
        wait_until(lambda: got.qsize() >= result["messages"], f"the {result['messages']} replayed messages")
    finally:
        s.undeclare()
        sub.close()
        pub.close()
    return result, [got.get() for _ in range(got.qsize())]


def test_sim_record_replay_gives_the_same_messages_byte_for_byte(bridge, tmp_path: Path):
    out = tmp_path / "sim.mcap"
    keys = ["sim/scan", "sim/odom", "sim/cmd_vel", "sim/sim/events"]
    rec = _record(bridge.endpoint, out, keys)
    _drive(bridge.endpoint, 40, keys)
    _wait_flushed(out, {"/sim/scan": 41, "/sim/cmd_vel": 40})
    rec.send_signal(signal.SIGINT)
    stdout, _ = rec.communicate(timeout=20)
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary["topics"]["/sim/scan"] >= 41 and summary["topics"]["/sim/cmd_vel"] == 40
    recording = open_recording(out)
    original = [(m.topic, m.data) for m in recording.messages()]
    # replay onto a fresh peer and record what comes out: same bytes, same order per topic
    result, replayed = _replay_to_a_subscriber(recording, "again")
    assert result["messages"] == len(original) == len(replayed)
    assert [(key_of(t, "again"), d) for t, d in original] == replayed


def test_mcap_reads_back_with_the_independent_ros2_decoder(tmp_path: Path):
    from mcap_ros2.reader import read_ros2_messages

    from hddpg.messages import encode_odom, encode_scan, encode_twist

    out = tmp_path / "x.mcap"
    rec = McapRecorder(out)
    rec.write("/scan", "sensor_msgs/msg/LaserScan", encode_scan(5, np.array([1.0, np.inf], np.float32),
              angle_min=0.0, angle_increment=0.1, range_min=0.1, range_max=3.5, scan_time=0.2), 10, 5)
    rec.write("/odom", "nav_msgs/msg/Odometry", encode_odom(6, 1.5, -2.0, 0.3, 0.1, 0.2), 11, 6)
    rec.write("/cmd_vel", "geometry_msgs/msg/Twist", encode_twist(0.2, -0.5), 12, 12)
    rec.write("/sim/events", JSON, b'{"event": "goal"}', 13, 13)
    rec.close()
    msgs = {m.channel.topic: m for m in read_ros2_messages(str(out), topics=["/scan", "/odom", "/cmd_vel"])}
    assert list(msgs["/scan"].ros_msg.ranges) == [1.0, float("inf")]
    assert msgs["/odom"].ros_msg.pose.pose.position.x == 1.5 and msgs["/odom"].publish_time_ns == 6
    assert msgs["/cmd_vel"].ros_msg.angular.z == -0.5 and msgs["/cmd_vel"].log_time_ns == 12
    assert msgs["/scan"].schema.encoding == "ros2msg" and msgs["/scan"].channel.message_encoding == "cdr"
    from mcap.reader import make_reader
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 4
        events = [m for _, c, m in reader.iter_messages(topics=["/sim/events"])]
        assert json.loads(events[0].data) == {"event": "goal"}


def test_a_killed_recorder_file_is_readable_and_recovered(bridge, tmp_path: Path):
    out = tmp_path / "killed.mcap"
    keys = ["sim/scan", "sim/odom"]
    rec = _record(bridge.endpoint, out, keys)
    _drive(bridge.endpoint, 30, keys)
    _wait_flushed(out, {"/sim/scan": 30, "/sim/odom": 30})  # on disk, as a hard kill leaves it
    rec.send_signal(signal.SIGKILL)
    rec.wait()
    with pytest.raises(RecordingError, match="damaged MCAP|hddpg record --recover"):
        list(open_recording(out).messages())
    killed = out.read_bytes()
    report = recover(out)
    assert report["recovered"] and report["messages"] >= 60
    assert out.read_bytes() == killed and report["file"] == str(tmp_path / "killed.recovered.mcap")
    recording = open_recording(report["file"])
    assert recording.topics["/sim/scan"][1] >= 30 and recording.topics["/sim/odom"][1] >= 30
    r = _hddpg("record", "--recover", str(out), "--out", str(tmp_path / "again.mcap"), "--json")
    assert r.returncode == 0 and json.loads(r.stdout)["messages"] == report["messages"]


def test_rosbag2_output_opens_with_rosbags(bridge, tmp_path: Path):
    out = tmp_path / "bag"
    keys = ["sim/scan", "sim/odom", "sim/sim/events"]
    rec = _record(bridge.endpoint, out, keys, "--format", "rosbag2")
    _drive(bridge.endpoint, 10, keys)
    # A bag being written shows nothing (one sqlite transaction until close): what the recorder
    # received before the stop is all in it, as its summary counts them (the last step's
    # messages may still be on the way, so no exact count is asserted)
    rec.send_signal(signal.SIGTERM)
    written = json.loads(rec.communicate(timeout=20)[0].strip().splitlines()[-1])["topics"]
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert topics["/sim/scan"]["message_count"] == written["/sim/scan"] >= 5
    assert topics["/sim/sim/events"]["topic_metadata"]["type"] == "std_msgs/msg/String"
    assert open_recording(out).topics["/sim/odom"][1] >= 11


@pytest.mark.parametrize("bag", BAGS, ids=lambda p: p.name[-8:])
def test_real_bags_replay_with_counts_that_match_their_metadata(bag: Path):
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    expected = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    result, received = _replay_to_a_subscriber(open_recording(bag), "real")
    got = Counter(key for key, _ in received)
    assert result["skipped_topics"] == ["/camera/landmarks"]
    for topic in ("/scan", "/odom", "/cmd_vel"):
        assert result["topics"][topic] == expected[topic] == got[key_of(topic, "real")]


def test_replay_keeps_the_original_timing(monkeypatch):
    """At rate 10 each message goes out a tenth of its bag offset after the first, and a late
    wake-up does not delay the messages after it (the schedule is absolute): checked on a clock
    the test drives, where every wait ends 50 ms late, so a busy machine cannot fail it."""
    import types

    import policy_server.replay as replay_module

    late, rate = 0.05, 10.0
    clock = types.SimpleNamespace(now=0.0)
    monkeypatch.setattr(replay_module, "time", types.SimpleNamespace(perf_counter=lambda: clock.now))

    class LateStop:
        def is_set(self) -> bool:
            return False

        def wait(self, delay: float) -> bool:
            clock.now += delay + late
            return False

    sent: list[float] = []

    class Publisher:
        def put(self, data: bytes) -> None:
            sent.append(clock.now)

        def undeclare(self) -> None:
            pass

    session = types.SimpleNamespace(declare_publisher=lambda *a, **k: Publisher())
    rec = open_recording(BAGS[0])
    result = replay(session, rec, rate=rate, stop=LateStop())
    logs = [m.log_time for m in rec.messages() if m.topic in result["topics"]]
    assert result["messages"] == len(logs) == len(sent) > 1000
    due = [(t - logs[0]) * 1e-9 / rate for t in logs]
    assert all(d <= s <= d + late + 1e-9 for d, s in zip(due, sent))  # never early, never more than one wait late


def test_remap_and_cli_errors():
    assert parse_remaps(["/sim/scan:=/scan", "odom:=/tb3/odom"]) == {"/sim/scan": "/scan", "/odom": "/tb3/odom"}
    r = _hddpg("replay", str(BAGS[0]), "--remap", "nonsense", "--max")
    assert r.returncode == 2 and "expected FROM:=TO" in r.stderr
    r = _hddpg("replay", "/nonexistent.mcap", "--max")
    assert r.returncode == 2 and "/nonexistent.mcap: no such file" in r.stderr


@pytest.mark.parametrize("bag", BAGS, ids=lambda p: p.name[-8:])
def test_real_bags_evaluate_offline_without_error(bag: Path, tmp_path: Path):
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    expected = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    r = _hddpg("evaluate", "--recording", str(bag), "--bundle", str(BUNDLE), "--goal", "1.0,-0.5",
               "--plot", str(tmp_path / "p.png"), "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["scans_in_recording"] == expected["/scan"] == report["scans_decoded"]
    assert report["scans_used"] + sum(v for k, v in report["dropped"].items() if k.startswith("scan")) == expected["/scan"]
    # the second bag carries two bogus twists of about 123 rad/s: skipped as spikes
    assert report["dropped"].get("odom_spike", 0) == {"22_58": 0, "29_46": 2}[bag.name[-5:]]
    assert report["filled"]["missing_beams"] > 0                 # inf ranges
    assert report["comparison"]["pairs"] > 0.8 * expected["/scan"]
    # open loop, and it says so: which figures are the recording's, which the policy's
    assert report["loop"] == "open" and "open loop" in report["describes"]["note"]
    assert {"success", "score", "path_length"} <= set(report["describes"]["recording"])
    assert report["policy_steps"] < report["scans_used"]   # ~11 Hz scans, one policy step per 0.2 s
    assert abs(report["path_length"] - {"22_58": 4.7, "29_46": 7.3}[bag.name[-5:]]) < 0.15
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
