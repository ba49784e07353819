"""MCAP files read record by record, every chunk checked before its messages are trusted.

A chunk is *lost* when it cannot be read, its CRC (of its uncompressed records) fails, or it holds
other messages than its message indexes list; what it held is then said from what survives
beside it (its index in the summary, the message index records that follow it): where it is
(byte offset and length), how many messages of which topics, and their log-time range. The
readers (:mod:`policy_server.recording`) skip lost chunks and say so; none is skipped silently.

A file without chunks (what ``hddpg record`` writes) is read in place, one ``struct`` read a
record (:func:`unchunked_messages`), in the order the mcap library's linear reader gives;
chunked files are read by the library.
"""

from __future__ import annotations

import io
import mmap
import struct
from collections import Counter
from dataclasses import dataclass, field
from operator import itemgetter
from typing import IO, Any, Collection, Iterator

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, ChunkIndex, Message, MessageIndex, Schema
from mcap.stream_reader import breakup_chunk

RECORDS = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.CHUNK: Chunk, Opcode.MESSAGE_INDEX: MessageIndex}
"""The records a walk through the data section parses (messages are parsed with their length)."""
END = (Opcode.DATA_END, Opcode.FOOTER)
MAGIC_SIZE = 8
RECORD_HEAD = struct.Struct("<BQ")
"""A record's opcode and body length."""
MESSAGE_HEAD = struct.Struct("<H4xQ8x")
"""A message's channel id, (sequence), log time, (publish time): its data follows."""

Read = tuple[Any, Channel, int, bytes]
"""One message as the readers give it: (schema or None, channel, log time, data)."""


@dataclass
class LostChunk:
    """A damaged chunk: where it is, why it is lost, and what it held."""

    offset: int
    length: int
    reason: str
    topics: Counter[str] = field(default_factory=Counter)
    """Messages per topic, from its message indexes (empty when none survive)."""
    log_time_ns: tuple[int, int] | None = None

    @property
    def messages(self) -> int | None:
        """How many messages it held, when its message indexes say."""
        return sum(self.topics.values()) if self.topics else None

    def as_dict(self) -> dict[str, Any]:
        return {"offset": self.offset, "bytes": self.length, "reason": self.reason, "messages": self.messages,
                "topics": dict(self.topics), "log_time_ns": list(self.log_time_ns) if self.log_time_ns else None}

    def describe(self) -> str:
        """One line for a warning."""
        held = (f"its {self.messages} messages ({', '.join(f'{t} {n}' for t, n in sorted(self.topics.items()))})"
                if self.topics else "its messages (how many, no index says)")
        span = (f", log time {self.log_time_ns[0] * 1e-9:.3f} .. {self.log_time_ns[1] * 1e-9:.3f} s"
                if self.log_time_ns else "")
        return f"chunk at byte {self.offset} ({self.length} bytes{span}) is damaged ({self.reason}): {held} are lost"


def read_record(f: IO[bytes], offset: int) -> tuple[int, bytes]:
    """The opcode and body of the record at ``offset``; EOFError when the file ends inside it."""
    f.seek(offset)
    head = f.read(9)
    if len(head) < 9:
        raise EOFError(f"the file ends inside the record header at byte {offset}")
    length = int.from_bytes(head[1:], "little")
    body = f.read(length)
    if len(body) < length:
        raise EOFError(f"the file ends inside a {length}-byte record at byte {offset}")
    return head[0], body


def parse(opcode: int, body: bytes) -> Any:
    """The record of ``opcode`` in ``body`` (a message, or one of :data:`RECORDS`), else None."""
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    kind = RECORDS.get(opcode)
    return kind.read(stream) if kind else None


def chunk_records(chunk: Chunk, indexed: Counter[int] | None) -> list[Any]:
    """The records of a chunk whose CRC holds and whose messages are those ``indexed`` counts per
    channel (when its indexes are known); ValueError saying what is wrong otherwise."""
    try:
        records = breakup_chunk(chunk, validate_crc=True)
    except Exception as err:  # the CRC check, decompression and struct errors on garbled bytes
        raise ValueError(str(err) or type(err).__name__) from err
    found = Counter(r.channel_id for r in records if isinstance(r, Message))
    if indexed is not None and found != indexed:
        raise ValueError(f"it holds {sum(found.values())} messages, its indexes list {sum(indexed.values())}")
    return records


def _indexed(f: IO[bytes], index: ChunkIndex) -> Counter[int]:
    """Messages per channel of a chunk, from the message index records its summary entry points to."""
    counts: Counter[int] = Counter()
    for channel_id, offset in index.message_index_offsets.items():
        opcode, body = read_record(f, offset)
        if opcode == Opcode.MESSAGE_INDEX:
            counts[channel_id] = len(parse(opcode, body).records)
    return counts


def lost_chunks(f: IO[bytes], indexes: list[ChunkIndex], channels: dict[int, Channel]) -> list[LostChunk]:
    """The chunks of a summary's ``indexes`` that are lost, each with what it held."""
    lost = []
    for index in indexes:
        try:
            indexed = _indexed(f, index)
        except (EOFError, ValueError):
            indexed = None
        try:
            opcode, body = read_record(f, index.chunk_start_offset)
            if opcode != Opcode.CHUNK:
                raise ValueError(f"no chunk record there (opcode {opcode:#x})")
            chunk_records(parse(opcode, body), indexed)
        except (EOFError, ValueError) as err:
            topics = Counter({_topic(channels, c): n for c, n in (indexed or {}).items()})
            lost.append(LostChunk(index.chunk_start_offset, index.chunk_length, str(err), topics,
                                  (index.message_start_time, index.message_end_time)))
    return lost


@dataclass
class Walk:
    """What a walk through a file's data section found: its schemas, channels and messages in file
    order, the lost chunks, and where it stopped early (a truncated or garbled tail)."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    lost: list[LostChunk] = field(default_factory=list)
    stopped: dict[str, Any] | None = None


def walk(f: IO[bytes]) -> Walk:
    """Read a file's data section record by record (a killed recorder's too); a lost chunk is
    recorded with what its message indexes say it held, and the walk goes on after it. Schemas
    and channels come from the summary too when it can be read (a channel first declared in a
    lost chunk is not lost with it)."""
    out = Walk()
    _from_summary(f, out)
    offset, size = MAGIC_SIZE, f.seek(0, io.SEEK_END)
    held: list[tuple[LostChunk, Counter[int]]] = []  # each lost chunk, its messages per channel
    pending: Counter[int] | None = None  # the counts of the lost chunk whose message indexes follow
    messages: list[Message] = []
    while offset < size:
        try:
            opcode, body = read_record(f, offset)
            if opcode in END:
                break
            record = parse(opcode, body)
        except Exception as err:  # a truncated or garbled tail: mcap and struct raise their own
            out.stopped = {"offset": offset, "bytes": size - offset, "reason": str(err) or type(err).__name__}
            break
        if isinstance(record, Chunk):
            pending = None
            try:
                inner = chunk_records(record, None)
            except ValueError as err:
                pending = Counter()
                held.append((LostChunk(offset, 9 + len(body), str(err),
                                       log_time_ns=(record.message_start_time, record.message_end_time)), pending))
                inner = []
            for r in inner:
                _keep(out, r, messages)
        elif isinstance(record, MessageIndex):
            if pending is not None:
                pending[record.channel_id] += len(record.records)
        else:
            _keep(out, record, messages)
        offset += 9 + len(body)
    for lost, counts in held:
        lost.topics.update({_topic(out.channels, c): n for c, n in counts.items()})
        out.lost.append(lost)
    out.messages = [m for m in messages if m.channel_id in out.channels]
    return out


def _topic(channels: dict[int, Channel], channel_id: int) -> str:
    return channels[channel_id].topic if channel_id in channels else f"channel {channel_id}"


def _from_summary(f: IO[bytes], out: Walk) -> None:
    """Seed ``out``'s schemas and channels with the summary's, if the file has a readable one."""
    from mcap.reader import SeekingReader

    try:
        summary = SeekingReader(f).get_summary()
    except Exception:  # no footer or summary (a killed recorder's file): mcap raises its own
        return
    if summary is not None:
        out.schemas.update(summary.schemas)
        out.channels.update(summary.channels)


def _keep(out: Walk, record: Any, messages: list[Message]) -> None:
    if isinstance(record, Schema):
        out.schemas[record.id] = record
    elif isinstance(record, Channel):
        out.channels[record.id] = record
    elif isinstance(record, Message):
        messages.append(record)


def summary_messages(f: IO[bytes], lost: list[LostChunk], topics: Collection[str] | None = None) -> Iterator[Read]:
    """Every message of a file with a summary in log-time order (of ``topics`` only, when given),
    the ``lost`` chunks left out; a chunk that fails its CRC anyway raises (the reader checks them
    all). A file without chunks (what ``hddpg record`` writes) is read by :func:`unchunked_messages`."""
    from mcap.reader import SeekingReader

    reader = SeekingReader(f, validate_crcs=True)
    summary = reader.get_summary()
    if summary is None or not summary.chunk_indexes:
        found = unchunked_messages(f, topics)
        if found is not None:
            yield from found
            return
    if summary is not None and lost:  # the reader iterates over its (cached) summary's chunk indexes
        skip = {chunk.offset for chunk in lost}
        summary.chunk_indexes[:] = [c for c in summary.chunk_indexes if c.chunk_start_offset not in skip]
    for schema, channel, message in reader.iter_messages(topics, log_time_order=True):
        yield schema, channel, message.log_time, message.data


def unchunked_messages(f: IO[bytes], topics: Collection[str] | None = None) -> list[Read] | None:
    """The messages of a file's data section in log-time order (file order among equal times), of
    ``topics`` only when given, as the mcap library's linear reader gives them but read in place
    (one ``struct`` read a record); None when the data section holds a chunk (the library reads
    those). A message before its channel, a channel before its schema or a record that runs
    past the end raises ValueError."""
    schemas: dict[int, Schema] = {}
    kept: dict[int, tuple[Any, Channel] | None] = {}  # channel id -> (schema, channel), None: not wanted
    found: list[tuple[int, int, bytes]] = []
    with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
        offset, size = MAGIC_SIZE, len(data)
        while True:
            if offset + 9 > size:
                raise ValueError(f"the file ends inside the record header at byte {offset}")
            opcode, length = RECORD_HEAD.unpack_from(data, offset)
            start, end = offset + 9, offset + 9 + length
            if end > size:
                raise ValueError(f"the file ends inside a {length}-byte record at byte {offset}")
            if opcode == Opcode.MESSAGE:
                if length < MESSAGE_HEAD.size:
                    raise ValueError(f"a {length}-byte message record at byte {offset} (at least {MESSAGE_HEAD.size})")
                channel_id, log_time = MESSAGE_HEAD.unpack_from(data, start)
                if channel_id not in kept:
                    raise ValueError(f"the message at byte {offset} is on channel {channel_id}, which no "
                                     "channel record before it declares")
                if kept[channel_id] is not None:
                    found.append((log_time, channel_id, data[start + MESSAGE_HEAD.size:end]))
            elif opcode == Opcode.SCHEMA:
                schema = parse(opcode, data[start:end])
                schemas[schema.id] = schema
            elif opcode == Opcode.CHANNEL:
                channel = parse(opcode, data[start:end])
                if channel.schema_id and channel.schema_id not in schemas:
                    raise ValueError(f"channel {channel.topic} names schema {channel.schema_id}, which no "
                                     "schema record before it declares")
                wanted = topics is None or channel.topic in topics
                kept[channel.id] = (schemas.get(channel.schema_id) if channel.schema_id else None,
                                    channel) if wanted else None
            elif opcode == Opcode.CHUNK:
                return None
            elif opcode in END:
                break
            offset = end
    found.sort(key=itemgetter(0))
    return [(*kept[channel_id], log_time, payload) for log_time, channel_id, payload in found]  # type: ignore[misc]


def damaged_chunks(f: IO[bytes]) -> tuple[list[LostChunk], dict[int, Channel]]:
    """The lost chunks of a file, from its summary's chunk indexes (none without a summary), and its channels."""
    from mcap.reader import SeekingReader

    summary = SeekingReader(f).get_summary()
    if summary is None:
        return [], {}
    return lost_chunks(f, summary.chunk_indexes, summary.channels), summary.channels
