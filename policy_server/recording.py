"""Recordings of Zenoh streams: MCAP (``ros2msg`` schemas, CDR messages) or rosbag2 folders,
and one reader for MCAP files and ROS 2 bags (sqlite3 or MCAP storage).

The container formats come from well-kept libraries (``mcap``, ``rosbags``); nothing here
invents a format. MCAP files are written without chunks and flushed at least every second, so
after a hard kill everything up to the last flush is still readable; :func:`recover` rewrites
such a file into a complete one (summary, statistics, footer).
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Iterator

from hddpg import keys
from hddpg.errors import HddpgError
from hddpg.messages import TYPESTORE, encode

log = logging.getLogger("recording")

JSON = "json"
"""The pseudo-type of our own JSON keys (sim events, policy status)."""
JSON_KEYS = (keys.SIM_EVENTS, "policy/status")
STRING = "std_msgs/msg/String"


class RecordingError(HddpgError):
    """A recording cannot be written or read; the message names the file or key."""


def topic_of(key: str) -> str:
    """The ROS topic a key carries: ``sim/scan`` -> ``/sim/scan``; rmw keys -> ``/<topic>``."""
    rmw = keys.parse_rmw_key(key)
    return "/" + (rmw[1] if rmw else key.strip("/"))


def type_of(key: str, explicit: dict[str, str]) -> str | None:
    """The message type of a key: given as KEY:TYPE, named by an rmw key, a standard topic name
    (scan, odom, cmd_vel, goal_pose, clock), or one of our JSON keys; None if unknown."""
    if key in explicit:
        return explicit[key]
    rmw = keys.parse_rmw_key(key)
    if rmw:
        return rmw[2]
    for suffix in JSON_KEYS:
        if key == suffix or key.endswith("/" + suffix):
            return JSON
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


class McapRecorder:
    """Write messages to an MCAP file: one channel per topic, log and publish times."""

    def __init__(self, path: Path, flush_interval: float = 1.0) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = path
        self._file: BinaryIO = open(path, "wb")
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

    def __init__(self, path: Path) -> None:
        from rosbags.rosbag2 import Writer

        if path.exists():
            raise RecordingError(f"{path}: already exists (rosbag2 writes a new folder)")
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
    if p.is_file() and p.suffix == ".mcap":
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
        reader = make_reader(f)
        try:
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                typename = schema.name if schema is not None and schema.id else JSON
                yield Recorded(channel.topic, typename, message.log_time, message.data)
        except Exception as err:  # mcap raises its own and struct errors on damage
            raise RecordingError(f"{path}: damaged MCAP ({err}); try 'hddpg record --recover {path}'") from err


def _bag_messages(path: Path, topics: set[str]) -> Iterator[Recorded]:
    from rosbags.highlevel import AnyReader

    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        for conn, stamp, raw in reader.messages(connections=conns):
            yield Recorded(conn.topic, conn.msgtype, stamp, bytes(raw))


def recover(path: Path) -> dict[str, Any]:
    """Rewrite a truncated MCAP file (a killed recorder's) into a complete one, in place.

    Every message up to the damage is kept; the file is replaced atomically.
    """
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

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
                elif isinstance(record, Message):
                    messages.append(record)
        except Exception as err:  # the truncated tail
            damaged = str(err) or type(err).__name__
    tmp = path.with_name(f".{path.name}.recovering")
    from mcap.writer import CompressionType, Writer

    with open(tmp, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE, use_chunking=False)
        w.start(profile="ros2", library="hddpg-tb3 (recovered)")
        schema_ids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in schemas.items()}
        channel_ids = {cid: w.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0),
                                               c.metadata) for cid, c in channels.items()}
        for m in messages:
            w.add_message(channel_ids[m.channel_id], log_time=m.log_time, data=m.data,
                          publish_time=m.publish_time, sequence=m.sequence)
        w.finish()
    os.replace(tmp, path)
    return {"file": str(path), "messages": len(messages), "channels": len(channels),
            "damage": damaged, "recovered": True}


def summary(counts: dict[str, int], path: Path) -> dict[str, Any]:
    """What a recorder wrote."""
    return {"file": str(path), "messages": sum(counts.values()), "topics": counts}


__all__ = ["McapRecorder", "Rosbag2Recorder", "open_recording", "recover", "topic_of", "type_of",
           "parse_key_types", "Recording", "Recorded", "RecordingError", "JSON"]
