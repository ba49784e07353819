"""Recordings of Zenoh streams: MCAP (``ros2msg`` schemas, CDR messages) or rosbag2 folders,
and one reader for MCAP files and ROS 2 bags (sqlite3 or MCAP storage).

The container formats come from well-kept libraries (``mcap``, ``rosbags``); nothing here
invents a format. MCAP files are written without chunks and flushed at least every second, so
after a hard kill everything up to the last flush is still readable; :func:`recover` writes
such a file's messages into a new, complete one (summary, statistics, footer) and never touches
the input. A file is read as MCAP only when it starts with the MCAP magic bytes.
"""

from __future__ import annotations

import logging
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Iterator

from hddpg import keys
from hddpg.errors import HddpgError
from hddpg.messages import TYPESTORE, encode
from hddpg.overwrite import atomic_output, refuse_existing

log = logging.getLogger("recording")

JSON = "json"
"""The pseudo-type of our own JSON keys (sim events, policy status)."""
JSON_KEYS = (keys.SIM_EVENTS, "policy/status")
STRING = "std_msgs/msg/String"
MCAP_MAGIC = b"\x89MCAP0\r\n"
OTHER_FORMATS = {b"#ROSBAG V2.0": "a ROS 1 bag; convert it to rosbag2 with rosbags-convert",
                 b"SQLite format 3\0": "an SQLite file; give the rosbag2 folder that holds it"}
"""What the first bytes of a file that is not MCAP say it is."""


class RecordingError(HddpgError):
    """A recording cannot be written or read; the message names the file or key."""


def topic_of(key: str) -> str:
    """The ROS topic a key carries: ``sim/scan`` -> ``/sim/scan``; rmw keys -> ``/<topic>``."""
    rmw = keys.parse_rmw_key(key)
    return "/" + (rmw[1] if rmw else key.strip("/"))


def type_of(key: str, explicit: dict[str, str]) -> str | None:
    """The message type of a key: given as KEY:TYPE, named by an rmw key, a standard topic name
    (scan, odom, cmd_vel, goal_pose, clock, tf, tf_static, map), one of our JSON keys or one of
    our ROS-typed keys (sim/goal, policy/subgoal, policy/markers); None if unknown."""
    if key in explicit:
        return explicit[key]
    rmw = keys.parse_rmw_key(key)
    if rmw:
        return rmw[2]
    for suffix in JSON_KEYS:
        if key == suffix or key.endswith("/" + suffix):
            return JSON
    for suffix, typename in keys.OWN_TYPED_KEYS.items():
        if key == suffix or key.endswith("/" + suffix):
            return typename
    return keys.STANDARD_TOPICS.get(key.rstrip("/").rsplit("/", 1)[-1])


def parse_key_types(specs: list[str]) -> tuple[list[str], dict[str, str]]:
    """``KEY`` or ``KEY:TYPE`` arguments -> (keys, explicit types); types must be known ROS types."""
    out_keys, explicit = [], {}
    for spec in specs:
        key = spec
        head, sep, tail = spec.rpartition(":")
        if sep and "/msg/" in tail:  # rmw keys hold '::' too, but never a '/msg/' after the last ':'
            key, typename = head, tail
            if typename not in TYPESTORE.types:
                raise RecordingError(f"--keys {spec}: unknown message type {typename!r} "
                                     "(expected e.g. sensor_msgs/msg/LaserScan)")
            explicit[key] = typename
        out_keys.append(key)
    return out_keys, explicit


def require_mcap(path: Path) -> None:
    """Raise a RecordingError unless ``path`` is a file that starts with the MCAP magic bytes."""
    if not path.exists():
        raise RecordingError(f"{path}: no such file")
    if not path.is_file():
        raise RecordingError(f"{path}: not a file (expected an MCAP file)")
    with open(path, "rb") as f:
        head = f.read(16)
    if head.startswith(MCAP_MAGIC):
        return
    what = next((name for magic, name in OTHER_FORMATS.items() if head.startswith(magic)),
                f"it starts with {head[:8]!r}" if head else "it is empty")
    raise RecordingError(f"{path}: not an MCAP file ({what}); an MCAP file starts with {MCAP_MAGIC!r}")


class McapRecorder:
    """Write messages to an MCAP file: one channel per topic, log and publish times."""

    def __init__(self, path: Path, flush_interval: float = 1.0, *, replace: bool = False) -> None:
        """Write a new MCAP file at ``path``; an existing one is replaced only with ``replace``."""
        from mcap.writer import CompressionType, Writer

        refuse_existing(path, replace, "recording")
        self.path = path
        try:
            self._file: BinaryIO = open(path, "wb")
        except OSError as err:
            raise RecordingError(f"{path}: cannot write the recording ({err.strerror})") from err
        self._writer = Writer(self._file, use_chunking=False, compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library="hddpg-tb3")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self.flush_interval = flush_interval
        self._last_flush = time.monotonic()
        self.counts: dict[str, int] = {}

    def _channel(self, topic: str, typename: str) -> int:
        if topic in self._channels:
            return self._channels[topic]
        if typename == JSON:
            schema, encoding = 0, "json"
        else:
            if typename not in self._schemas:
                msgdef, _ = TYPESTORE.generate_msgdef(typename, ros_version=2)
                self._schemas[typename] = self._writer.register_schema(typename, "ros2msg", msgdef.encode())
            schema, encoding = self._schemas[typename], "cdr"
        cid = self._writer.register_channel(topic, encoding, schema)
        self._channels[topic] = cid
        return cid

    def write(self, topic: str, typename: str, data: bytes, log_time: int, publish_time: int) -> None:
        cid = self._channel(topic, typename)
        seq = self._seq.get(cid, 0)
        self._seq[cid] = seq + 1
        self._writer.add_message(cid, log_time=log_time, data=data, publish_time=publish_time, sequence=seq)
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.maybe_flush()

    def maybe_flush(self) -> None:
        """Flush to disk if the last flush is older than ``flush_interval``."""
        if time.monotonic() - self._last_flush >= self.flush_interval:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._last_flush = time.monotonic()

    def close(self) -> None:
        """Write the summary and footer: a complete file."""
        self._writer.finish()
        self._file.close()


class Rosbag2Recorder:
    """Write messages to a rosbag2 folder (sqlite3 storage); JSON keys as std_msgs/msg/String."""

    def __init__(self, path: Path, *, replace: bool = False) -> None:
        """Write a new bag folder at ``path``; ``replace`` first removes an existing rosbag2 folder
        there (a folder with metadata.yaml; anything else is refused)."""
        from rosbags.rosbag2 import Writer

        refuse_existing(path, replace, "recording")
        if path.exists():
            if not (path / "metadata.yaml").is_file():
                raise RecordingError(f"{path}: exists and is not a rosbag2 folder (no metadata.yaml); "
                                     "not replaced, even with --force")
            shutil.rmtree(path)
        self.path = path
        self._writer = Writer(path, version=9)
        self._writer.open()
        self._conns: dict[str, Any] = {}
        self.counts: dict[str, int] = {}

    def write(self, topic: str, typename: str, data: bytes, log_time: int, publish_time: int) -> None:
        if typename == JSON:
            data = encode(TYPESTORE.types[STRING](data=data.decode(errors="replace")), STRING)
            typename = STRING
        if topic not in self._conns:
            self._conns[topic] = self._writer.add_connection(topic, typename, typestore=TYPESTORE)
        self._writer.write(self._conns[topic], log_time, data)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def maybe_flush(self) -> None:
        """rosbag2's sqlite storage commits as it goes."""

    def close(self) -> None:
        self._writer.close()


@dataclass(frozen=True)
class Recorded:
    """One recorded message."""

    topic: str
    typename: str
    log_time: int
    data: bytes


@dataclass
class Recording:
    """What a recording holds: its topics with types and counts, and a way to read it."""

    path: Path
    kind: str
    topics: dict[str, tuple[str, int]]

    def messages(self) -> Iterator[Recorded]:
        """Every message in log-time order."""
        if self.kind == "mcap":
            yield from _mcap_messages(self.path)
        else:
            yield from _bag_messages(self.path, set(self.topics))


def open_recording(path: str | Path) -> Recording:
    """Open an MCAP file or a rosbag2 folder (sqlite3 or MCAP storage)."""
    p = Path(path)
    if not p.exists():
        raise RecordingError(f"{p}: no such file or folder")
    if p.is_file():
        require_mcap(p)
        topics: dict[str, tuple[str, int]] = {}
        for m in _mcap_messages(p):
            typ, n = topics.get(m.topic, (m.typename, 0))
            topics[m.topic] = (typ, n + 1)
        return Recording(p, "mcap", topics)
    if p.is_dir() and (p / "metadata.yaml").is_file():
        from rosbags.highlevel import AnyReader

        try:
            with AnyReader([p], default_typestore=TYPESTORE) as reader:
                topics = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        except Exception as err:
            raise RecordingError(f"{p}: cannot open the bag ({err})") from err
        return Recording(p, "rosbag2", topics)
    raise RecordingError(f"{p}: expected an .mcap file or a rosbag2 folder with metadata.yaml")


def _mcap_messages(path: Path) -> Iterator[Recorded]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        try:
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                typename = schema.name if schema is not None and schema.id else JSON
                yield Recorded(channel.topic, typename, message.log_time, message.data)
        except Exception as err:  # mcap raises its own and struct errors on damage
            raise RecordingError(f"{path}: damaged MCAP ({err}); try 'hddpg record --recover {path}'") from err


def _bag_messages(path: Path, topics: set[str]) -> Iterator[Recorded]:
    from rosbags.highlevel import AnyReader

    try:
        with AnyReader([path], default_typestore=TYPESTORE) as reader:
            conns = [c for c in reader.connections if c.topic in topics]
            for conn, stamp, raw in reader.messages(connections=conns):
                yield Recorded(conn.topic, conn.msgtype, stamp, bytes(raw))
    except Exception as err:  # rosbags and sqlite raise their own on damage
        raise RecordingError(f"{path}: damaged bag ({err})") from err


def recovered_path(path: Path) -> Path:
    """Where :func:`recover` writes by default: ``run.mcap`` -> ``run.recovered.mcap`` beside it."""
    return path.with_name(f"{path.stem}.recovered{path.suffix or '.mcap'}")


def recover(path: Path, out: Path | None = None, *, force: bool = False) -> dict[str, Any]:
    """Write the messages of a truncated MCAP file (a killed recorder's) into a new, complete one.

    The input is only read. ``out`` defaults to :func:`recovered_path`; an existing output is
    replaced only with ``force``, atomically. Every message up to the damage is kept.
    """
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer

    require_mcap(path)
    out = out or recovered_path(path)
    if out.resolve() == path.resolve():
        raise RecordingError(f"{out}: is the input; recovery writes a new file (choose another --out)")
    refuse_existing(out, force, "recovered recording")
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    damaged = None
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message) and record.channel_id in channels:
                    messages.append(record)
        except Exception as err:  # the truncated tail
            damaged = str(err) or type(err).__name__
    if damaged and not messages:
        raise RecordingError(f"{path}: no message could be recovered ({damaged}); nothing written")
    with atomic_output(out) as tmp, open(tmp, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE, use_chunking=False)
        w.start(profile="ros2", library="hddpg-tb3 (recovered)")
        schema_ids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in schemas.items()}
        channel_ids = {cid: w.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0),
                                               c.metadata) for cid, c in channels.items()}
        for m in messages:
            w.add_message(channel_ids[m.channel_id], log_time=m.log_time, data=m.data,
                          publish_time=m.publish_time, sequence=m.sequence)
        w.finish()
    return {"input": str(path), "file": str(out), "messages": len(messages), "channels": len(channels),
            "damage": damaged, "recovered": True}


def summary(counts: dict[str, int], path: Path) -> dict[str, Any]:
    """What a recorder wrote."""
    return {"file": str(path), "messages": sum(counts.values()), "topics": counts}


__all__ = ["McapRecorder", "Rosbag2Recorder", "open_recording", "recover", "recovered_path", "require_mcap",
           "topic_of", "type_of", "parse_key_types", "Recording", "Recorded", "RecordingError", "JSON"]
