"""The fast readers (issue 37) give what the libraries give: hddpg.cdr_le's decoders what rosbags
decodes, or the same error, on real and simulated payloads and on broken ones; the in-place MCAP
walk the messages of the mcap library's reader; and offline evaluation the same report with
them as without them."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from conftest import REAL_BAG_DIRS, REPO
from hddpg import cdr_le
from hddpg.errors import DecodeError
from hddpg.messages import (LASER_SCAN, ODOMETRY, TF_MESSAGE, TWIST, FrameTransform, decode_odom, decode_scan,
                            decode_tf, decode_velocity, encode_odom, encode_scan, encode_tf, encode_twist,
                            encode_twist_stamped)
from policy_server import mcap_records
from policy_server.offline import evaluate_recording
from policy_server.recording import JSON, McapRecorder, open_recording

BUNDLE = REPO / "models" / "hddpg_s1"
READERS = ("laser_scan", "odometry", "twist", "twist_stamped", "tf_message")
TIMINGS = ("seconds", "scans_per_s", "setup_seconds")


def _without_fast_readers(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in READERS:
        monkeypatch.setattr(cdr_le, name, lambda _payload: None)
    monkeypatch.setattr(mcap_records, "unchunked_messages", lambda _f, _topics=None: None)


def _outcome(decoder: Callable[[bytes], Any], payload: Any) -> Any:
    """What ``decoder`` makes of ``payload``, comparable with ==: its fields, or its error."""
    try:
        out = decoder(payload)
    except DecodeError as err:
        return "error", str(err)
    views = out if isinstance(out, list) else [out]
    return [{k: _comparable(v) for k, v in vars(view).items()} for view in views]


def _comparable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.dtype.str, v.tobytes(), v.flags.writeable
    return (type(v), v.hex()) if isinstance(v, float) else (type(v), v)  # a NaN equals itself


def _same_as_rosbags(decoder: Callable[[bytes], Any], payload: Any, monkeypatch: pytest.MonkeyPatch) -> Any:
    fast = _outcome(decoder, payload)
    with monkeypatch.context() as m:
        _without_fast_readers(m)
        slow = _outcome(decoder, payload)
    assert fast == slow, (decoder.__name__, bytes(payload)[:64])
    return fast


def _scan(frame: str) -> bytes:
    return encode_scan(1_700_000_123_456_789, np.array([0.5, np.inf, np.nan, 3.25], np.float32), angle_min=-0.1,
                       angle_increment=0.017, range_min=0.12, range_max=3.5, scan_time=0.2, frame_id=frame)


def _tf(frames: list[str]) -> bytes:
    return encode_tf(-5, [FrameTransform(f, f[::-1], 1.5, -2.25, 0.1, 0.7 * k) for k, f in enumerate(frames)])


def _well_formed() -> list[tuple[Callable[[bytes], Any], bytes]]:
    """Payloads of every hot type, with frame ids of every length modulo the alignments."""
    out: list[tuple[Callable[[bytes], Any], bytes]] = [(decode_velocity, encode_twist(0.21, -1.3))]
    for n in range(10):
        frame = "bx" * n if n % 3 else "é" * n  # two-byte characters too
        out += [(decode_scan, _scan(frame)),
                (decode_odom, encode_odom(3 * 10**9 + n, 1.0, -2.0, 2.5 - n, 0.1, -0.3, frame_id=frame,
                                          child_frame_id=frame[:n // 2])),
                (decode_velocity, encode_twist_stamped(10**9 + n, 0.15, -0.4, frame_id=frame)),
                (decode_tf, _tf([frame, "map", frame[:3]][:n % 4]))]
    return out


def _ids(cases: list[tuple[Callable[[bytes], Any], bytes]]) -> list[str]:
    return [f"{decoder.__name__}-{len(payload)}B-{k}" for k, (decoder, payload) in enumerate(cases)]


def _real() -> list[tuple[Callable[[bytes], Any], bytes]]:
    decoders = {LASER_SCAN: decode_scan, ODOMETRY: decode_odom, TWIST: decode_velocity}
    rec = open_recording(REAL_BAG_DIRS[0])
    return [(decoders[m.typename], m.data) for m in rec.messages() if m.typename in decoders][::7]


def _broken(payload: bytes) -> list[Any]:
    """Every truncation, trailing bytes, a lost string terminator, bytes that are not UTF-8, the
    big-endian header, and the same bytes as a bytearray."""
    out: list[Any] = [payload[:k] for k in range(len(payload))]
    out += [payload + bytes(k) for k in range(1, 6)]
    out += [payload[:4] + b"\xff" * (len(payload) - 4), b"\x00\x00\x00\x00" + payload[4:], bytearray(payload)]
    for at in (15, 16, 17, 19, 21):
        if at < len(payload):
            out += [payload[:at] + bytes([b]) + payload[at + 1:] for b in (0x00, 0x07, 0xC3, 0xFF)]
    return out


def _reader(decoder: Callable[[bytes], Any], payload: bytes) -> Callable[[bytes], Any]:
    """The fast reader ``decoder`` tries first on ``payload``."""
    names = {decode_scan: "laser_scan", decode_odom: "odometry", decode_tf: "tf_message"}
    return getattr(cdr_le, names.get(decoder) or ("twist" if len(payload) == 52 else "twist_stamped"))


@pytest.mark.parametrize("decoder,payload", _well_formed(), ids=_ids(_well_formed()))
def test_the_fast_readers_decode_what_rosbags_decodes(decoder, payload, monkeypatch):
    assert _reader(decoder, payload)(payload) is not None
    assert isinstance(_same_as_rosbags(decoder, payload, monkeypatch), list)


def test_the_fast_readers_decode_the_real_robots_messages_as_rosbags_does(monkeypatch):
    payloads = _real()
    assert {d.__name__ for d, _ in payloads} == {"decode_scan", "decode_odom", "decode_velocity"}
    for decoder, payload in payloads:
        assert _reader(decoder, payload)(payload) is not None
        _same_as_rosbags(decoder, payload, monkeypatch)


@pytest.mark.parametrize("decoder,payload", _well_formed(), ids=_ids(_well_formed()))
def test_broken_payloads_get_the_rosbags_answer(decoder, payload, monkeypatch):
    outcomes = [_same_as_rosbags(decoder, b, monkeypatch) for b in _broken(payload)]
    assert any(isinstance(o, tuple) for o in outcomes)


def _mixed_recording(path: Path, *, chunked: bool = False) -> None:
    """Scans, odometry, a JSON key and an unused topic, some logged out of order and at equal times."""
    if chunked:
        with open(path, "wb") as f:
            w = Writer(f, chunk_size=4096)
            w.start(profile="ros2", library="test")
            ids = {topic: w.register_channel(topic, "cdr", w.register_schema(topic, "ros2msg", b""))
                   for topic in ("/scan", "/odom", "/other")}
            for k in range(300):
                t = (k // 3) * 1000 + (500 if k % 5 == 0 else 0)
                topic = ("/scan", "/odom", "/other")[k % 3]
                w.add_message(ids[topic], log_time=t, data=bytes([k % 256]) * (k % 7), publish_time=t)
            w.finish()
        return
    rec = McapRecorder(path)
    for k in range(300):
        t = (k // 3) * 1000 + (500 if k % 5 == 0 else 0)
        if k % 3 == 0:
            rec.write("/scan", LASER_SCAN, _scan("base_scan"), t, t)
        elif k % 3 == 1:
            rec.write("/odom", ODOMETRY, encode_odom(t, 0.01 * k, 0.0, 0.0, 0.1, 0.0), t, t)
        else:
            rec.write("policy/status", JSON, b'{"k": %d}' % k, t, t)
    rec.close()


@pytest.mark.parametrize("chunked", [False, True], ids=["unchunked", "chunked"])
def test_the_mcap_walk_gives_the_librarys_messages_in_its_order(tmp_path, chunked):
    path = tmp_path / "mixed.mcap"
    _mixed_recording(path, chunked=chunked)
    with open(path, "rb") as f:
        library = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages(log_time_order=True)]
    rec = open_recording(path)
    assert [(m.topic, m.log_time, m.data) for m in rec.messages()] == library
    wanted = {"/scan", "/odom"}
    assert [(m.topic, m.log_time, m.data) for m in rec.messages(wanted)] == [r for r in library if r[0] in wanted]
    with open(path, "rb") as f:
        assert (mcap_records.unchunked_messages(f) is None) is chunked


def _real_with_tf(bag: Path, path: Path) -> None:
    """The real robot's bag as MCAP, with a map -> odom on tf_static and a drifting one on tf."""
    rec = McapRecorder(path)
    first = None
    for m in open_recording(bag).messages():
        if m.typename.startswith("landmark_msgs/"):
            continue
        first = first or m.log_time
        rec.write(m.topic, m.typename, m.data, m.log_time, m.log_time)
        if m.topic == "/odom":
            drift = 1e-10 * (m.log_time - first)
            rec.write("/tf", TF_MESSAGE, encode_tf(m.log_time, [FrameTransform("odom", "base_footprint", 0.0, 0.0),
                                                                FrameTransform("map", "odom", 0.1 + drift, -0.05,
                                                                               yaw=0.02)]),
                      m.log_time, m.log_time)
        if m.log_time == first:
            rec.write("/tf_static", TF_MESSAGE, encode_tf(m.log_time, [FrameTransform("map", "odom", 0.1, -0.05)]),
                      m.log_time, m.log_time)
    rec.close()


def _report(recording: Path) -> dict[str, Any]:
    report = evaluate_recording(recording, BUNDLE, goal=(1.0, 0.5))
    for key in TIMINGS:
        report.pop(key)
    return report


@pytest.mark.parametrize("as_mcap_with_tf", [False, True], ids=["bag", "mcap+tf"])
def test_offline_evaluation_reports_the_same_with_the_fast_readers_as_without(tmp_path, monkeypatch,
                                                                                as_mcap_with_tf):
    recording = REAL_BAG_DIRS[1]
    if as_mcap_with_tf:
        recording = tmp_path / "real_tf.mcap"
        _real_with_tf(REAL_BAG_DIRS[1], recording)
    fast = _report(recording)
    with monkeypatch.context() as m:
        _without_fast_readers(m)
        slow = _report(recording)
    assert fast == slow
    assert fast["scans_used"] > 700 and fast["comparison"]["pairs"] > 700
    assert math.isfinite(fast["score"]) and fast["subgoals_proposed"] > 0
    if as_mcap_with_tf:
        assert fast["topics"]["tf"] == ["/tf", "/tf_static"]
