"""Recordings of Zenoh streams: MCAP (``ros2msg`` schemas, CDR messages) or rosbag2 folders,
and one reader for MCAP files and ROS 2 bags (sqlite3 or MCAP storage).

The container formats come from well-kept libraries (``mcap``, ``rosbags``); nothing here
invents a format. MCAP files are written without chunks and flushed at least every second, so
after a hard kill everything up to the last flush is still readable; :func:`recover` writes
such a file's messages into a new, complete one (summary, statistics, footer) and never touches
the input. A file is read as MCAP only when it starts with the MCAP magic bytes. Every chunk of
an MCAP file is checked (its CRC, its messages against its indexes) before it is read; a damaged
one is left out and reported, with where it was and what it held
(:mod:`policy_server.mcap_records`), by every reader and by :func:`recover`.
"""

from __future__ import annotations

import logging
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Collection, Iterator, NamedTuple

from hddpg import keys
from hddpg.errors import HddpgError
from hddpg.messages import TYPESTORE, encode
from hddpg.overwrite import atomic_output, refuse_existing
from policy_server.disk_room import RESERVE_BYTES, DiskReserve, ReservedFile, is_full
from policy_server.mcap_records import LostChunk, damaged_chunks, summary_messages, walk

log = logging.getLogger("recording")

JSON = "json"
"""The pseudo-type of our own JSON keys (sim events, policy status)."""
JSON_KEYS = (keys.SIM_EVENTS, "policy/status")
STRING = "std_msgs/msg/String"
MCAP_MAGIC = b"\x89MCAP0\r\n"
OTHER_FORMATS = {b"#ROSBAG V2.0": "a ROS 1 bag; convert it to rosbag2 with rosbags-convert",
                 b"SQLite format 3\0": "an SQLite file; give the rosbag2 folder that holds it"}
"""What the first bytes of a file that is not MCAP say it is."""


COMMIT_EVERY = 256
"""A rosbag2 bag is also committed after this many messages: a disk that fills within a second
keeps what came before."""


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


def _reserve_beside(path: Path) -> DiskReserve:
    try:
        return DiskReserve(path.with_name(f".{path.name}.reserve"))
    except OSError as err:
        raise RecordingError(f"{path}: cannot write the recording ({err.strerror}; it keeps "
                             f"{RESERVE_BYTES // 1024} KiB of room to finish the file if the disk fills)") from err


class McapRecorder:
    """Write messages to an MCAP file: one channel per topic, log and publish times. When the disk
    fills, the room kept for it (:mod:`policy_server.disk_room`) finishes the file and the
    recorder stops with a RecordingError; without that room, the file is cut back to its last
    complete message and the error says where to recover it to."""

    def __init__(self, path: Path, flush_interval: float = 1.0, *, replace: bool = False) -> None:
        """Write a new MCAP file at ``path``; an existing one is replaced only with ``replace``."""
        from mcap.writer import CompressionType, Writer

        refuse_existing(path, replace, "recording")
        self.path = path
        self._reserve = _reserve_beside(path)
        try:
            self._file = ReservedFile(path, self._reserve)
        except OSError as err:
            self._reserve.release()
            raise RecordingError(f"{path}: cannot write the recording ({err.strerror})") from err
        self._writer = Writer(self._file, use_chunking=False, compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library="hddpg-tb3")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self.flush_interval = flush_interval
        self._last_flush = time.monotonic()
        self._closed = False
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
        try:
            cid = self._channel(topic, typename)
            seq = self._seq.get(cid, 0)
            self._writer.add_message(cid, log_time=log_time, data=data, publish_time=publish_time, sequence=seq)
        except OSError as err:
            self._cut(err)
        self._seq[cid] = seq + 1
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if self._file.full is not None:
            self._finish_full(self._file.full)
        self.maybe_flush()

    def _finish_full(self, err: OSError) -> None:
        """The disk filled and the reserve made room for this message: finish the file there and stop."""
        try:
            self.close()
        except OSError as again:
            self._cut(again)
        raise RecordingError(f"{self.path}: the disk is full ({err.strerror}): recording stopped after "
                             f"{sum(self.counts.values())} messages; the file is complete (finished in the "
                             "room kept for it)")

    def _cut(self, err: OSError) -> None:
        """A write failed even after the reserve was released: the file ends at its last complete
        write; say where to recover it to."""
        self._closed = True
        self._file.close()
        self._reserve.release()
        raise RecordingError(f"{self.path}: cannot write ({err.strerror}): recording stopped after "
                             f"{sum(self.counts.values())} messages and the file could not be finished; it ends "
                             f"at its last complete message: recover it onto a disk with room with 'hddpg record "
                             f"--recover {self.path} --out DIR/{recovered_path(self.path).name}'") from err

    def maybe_flush(self) -> None:
        """Put what was written on disk if the last time is older than ``flush_interval``."""
        if time.monotonic() - self._last_flush >= self.flush_interval:
            os.fsync(self._file.fileno())
            self._last_flush = time.monotonic()

    def close(self) -> None:
        """Write the summary and footer: a complete file (once; nothing after a stop)."""
        if self._closed:
            return
        self._closed = True
        self._writer.finish()
        self._file.close()
        self._reserve.release()


class Rosbag2Recorder:
    """Write messages to a rosbag2 folder (sqlite3 storage); JSON keys as std_msgs/msg/String.
    What it wrote is committed every ``flush_interval`` seconds; when the disk fills, the room
    kept for it (:mod:`policy_server.disk_room`) lets it commit what it can and write
    ``metadata.yaml``, and the recorder stops with a RecordingError."""

    def __init__(self, path: Path, flush_interval: float = 1.0, *, replace: bool = False) -> None:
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
        self._reserve = _reserve_beside(path)
        self._conns: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self.flush_interval = flush_interval
        self._last_flush = time.monotonic()
        self._committed: tuple[dict[int, int], dict[str, int]] = ({}, {})
        self._closed = False

    def write(self, topic: str, typename: str, data: bytes, log_time: int, publish_time: int) -> None:
        import sqlite3

        if typename == JSON:
            data = encode(TYPESTORE.types[STRING](data=data.decode(errors="replace")), STRING)
            typename = STRING
        try:
            if topic not in self._conns:
                self._conns[topic] = self._writer.add_connection(topic, typename, typestore=TYPESTORE)
            self._writer.write(self._conns[topic], log_time, data)
        except (sqlite3.Error, OSError) as err:
            if not is_full(err):
                raise
            self._stop_full(err)
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.maybe_flush()

    def _storage(self) -> Any:
        """The sqlite3 connection of rosbags' storage writer (committed here as the bag grows)."""
        return self._writer.storage.conn  # type: ignore[union-attr]

    def maybe_flush(self) -> None:
        """Commit what was written if the last commit is older than ``flush_interval``."""
        import sqlite3

        written = sum(self.counts.values()) - sum(self._committed[1].values())
        if self._closed or (time.monotonic() - self._last_flush < self.flush_interval and written < COMMIT_EVERY):
            return
        try:
            self._storage().commit()
        except (sqlite3.Error, OSError) as err:
            if not is_full(err):
                raise
            self._stop_full(err)
        self._committed = (dict(self._writer.counts), dict(self.counts))
        self._last_flush = time.monotonic()

    def _stop_full(self, err: BaseException) -> None:
        """The disk filled: commit what the released reserve makes room for (else keep the last
        commit), write metadata.yaml, and stop."""
        import sqlite3

        self._reserve.release()
        conn = self._storage()
        rolled_back = not conn.in_transaction  # sqlite may have rolled the whole transaction back itself
        try:
            conn.commit()
        except sqlite3.Error:
            conn.rollback()
            rolled_back = True
        if rolled_back:
            self._writer.counts, self.counts = (dict(c) for c in self._committed)
            for connection in self._writer.connections:  # one added since the last commit has no count yet
                self._writer.counts.setdefault(connection.id, 0)
        try:
            self.close()
        except (sqlite3.Error, OSError) as again:
            raise RecordingError(f"{self.path}: the disk is full ({err}): recording stopped, and the bag could "
                                 f"not be closed ({again})") from again
        raise RecordingError(f"{self.path}: the disk is full ({err}): recording stopped; the bag keeps the "
                             f"{sum(self.counts.values())} messages written before") from err

    def close(self) -> None:
        """Commit, write metadata.yaml and drop the reserve (once)."""
        if self._closed:
            return
        self._closed = True
        self._writer.close()
        self._reserve.release()


class Recorded(NamedTuple):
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
    """Topic -> (type, messages that can be read)."""
    damage: list[LostChunk] = field(default_factory=list)
    """The damaged chunks of an MCAP file, left out of :meth:`messages`."""

    def messages(self, topics: Collection[str] | None = None) -> Iterator[Recorded]:
        """Every message in log-time order, of ``topics`` only when given (those of damaged
        chunks left out)."""
        if self.kind == "mcap":
            yield from _mcap_messages(self.path, self.damage, topics)
        else:
            yield from _bag_messages(self.path, set(self.topics) if topics is None else set(topics))

    def damage_report(self) -> dict[str, Any]:
        """What was lost and where, for a command's report: the damaged chunks and their messages."""
        return {"damaged_chunks": [chunk.as_dict() for chunk in self.damage],
                "lost_messages": sum(chunk.messages or 0 for chunk in self.damage)}


def open_recording(path: str | Path) -> Recording:
    """Open an MCAP file or a rosbag2 folder (sqlite3 or MCAP storage)."""
    p = Path(path)
    if not p.exists():
        raise RecordingError(f"{p}: no such file or folder")
    if p.is_file():
        require_mcap(p)
        lost = _damaged_chunks(p)
        for chunk in lost:
            log.warning("%s: %s; the rest is read", p, chunk.describe())
        topics: dict[str, tuple[str, int]] = {}
        for m in _mcap_messages(p, lost):
            typ, n = topics.get(m.topic, (m.typename, 0))
            topics[m.topic] = (typ, n + 1)
        return Recording(p, "mcap", topics, lost)
    if p.is_dir() and (p / "metadata.yaml").is_file():
        from rosbags.highlevel import AnyReader

        try:
            with AnyReader([p], default_typestore=TYPESTORE) as reader:
                topics = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        except Exception as err:
            raise RecordingError(f"{p}: cannot open the bag ({err})") from err
        return Recording(p, "rosbag2", topics)
    raise RecordingError(f"{p}: expected an .mcap file or a rosbag2 folder with metadata.yaml")


def _damaged_chunks(path: Path) -> list[LostChunk]:
    """The damaged chunks of an MCAP file its summary lists (none when it has no readable summary:
    reading it then says it is damaged)."""
    with open(path, "rb") as f:
        try:
            return damaged_chunks(f)[0]
        except Exception:  # no readable footer or summary: mcap and struct raise their own
            return []


def _mcap_messages(path: Path, lost: list[LostChunk], topics: Collection[str] | None = None) -> Iterator[Recorded]:
    with open(path, "rb") as f:
        try:
            for schema, channel, log_time, data in summary_messages(f, lost, topics):
                yield Recorded(channel.topic, schema.name if schema is not None and schema.id else JSON, log_time, data)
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
    replaced only with ``force``, atomically. Every message up to the damage is kept, and those of
    intact chunks after a damaged one; ``damage`` lists the damaged chunks (where, why, what they
    held) and where a truncated or garbled tail begins.
    """
    from mcap.writer import CompressionType, Writer

    require_mcap(path)
    out = out or recovered_path(path)
    if out.resolve() == path.resolve():
        raise RecordingError(f"{out}: is the input; recovery writes a new file (choose another --out)")
    refuse_existing(out, force, "recovered recording")
    with open(path, "rb") as f:
        found = walk(f)
    damage = [chunk.as_dict() for chunk in found.lost] + ([found.stopped] if found.stopped else [])
    for chunk in found.lost:
        log.warning("%s: %s", path, chunk.describe())
    if not found.messages:
        raise RecordingError(f"{path}: no message could be recovered "
                             f"({'; '.join(d['reason'] for d in damage) or 'none in it'}); nothing written")
    try:
        with atomic_output(out) as tmp, open(tmp, "wb") as f:
            w = Writer(f, compression=CompressionType.NONE, use_chunking=False)
            w.start(profile="ros2", library="hddpg-tb3 (recovered)")
            schema_ids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in found.schemas.items()}
            channel_ids = {cid: w.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0),
                                                   c.metadata) for cid, c in found.channels.items()}
            for m in found.messages:
                w.add_message(channel_ids[m.channel_id], log_time=m.log_time, data=m.data,
                              publish_time=m.publish_time, sequence=m.sequence)
            w.finish()
    except OSError as err:
        raise RecordingError(f"{out}: cannot write the recovered file there ({err.strerror}); nothing was "
                             f"written: give --out a path on a disk with room") from err
    return {"input": str(path), "file": str(out), "messages": len(found.messages), "channels": len(found.channels),
            "damage": damage, "lost_messages": sum(chunk.messages or 0 for chunk in found.lost), "recovered": True}


def summary(counts: dict[str, int], path: Path) -> dict[str, Any]:
    """What a recorder wrote."""
    return {"file": str(path), "messages": sum(counts.values()), "topics": counts}


__all__ = ["McapRecorder", "Rosbag2Recorder", "open_recording", "recover", "recovered_path", "require_mcap",
           "topic_of", "type_of", "parse_key_types", "Recording", "Recorded", "RecordingError", "JSON"]
