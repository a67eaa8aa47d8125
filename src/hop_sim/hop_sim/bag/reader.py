"""Reading and summarising MCAP recordings, without ROS.

`summarize(path)` reads a recording (no ROS graph needed) and reports its topics, counts,
duration, take-offs (v_h, theta_h, time) and landings (touchdown / settled distance),
decoding the hop_msgs events with mcap-ros2-support from the schemas stored in the file, so
it works wherever the file goes; with ``decode_all`` (before a replay) it decodes every
message, so one that does not decode as its type is found before anything is published.

Files are read record by record to the end of their readable part (`RecordingFile`), so a
recording whose recorder was killed is read up to its last complete chunk; a file that ends
inside a record is reported as truncated, with how much was readable. Every chunk is checked
before its messages are used: its declared sizes, its decompression and the CRC32 of its
records. A chunk or record that fails (bytes flipped on a disk or in a copy) raises
`DamagedRecordingError` naming its byte offset, or with ``skip_damaged`` is left out and
listed in `RecordingFile.damaged`, with the count of messages it held when the file's message
indexes tell it. In a file that still ends with its footer, a record whose length runs past
the end of the file, or a DataEnd where the footer does not put it, is damage, not
truncation (reading goes on at the next chunk of the summary's chunk index), and so is an
indexed chunk that reading in order did not reach.
"""

import io
import math
import os
import pathlib
import struct
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Message, Metadata, Schema
from mcap.writer import MCAP0_MAGIC

from hop_sim.bag.errors import DamagedRecordingError, ReplayError
from hop_sim.bag.writer import METADATA_NAME

TAKEOFF_TYPE = "hop_msgs/msg/TakeoffEvent"
TOUCHDOWN_TYPE = "hop_msgs/msg/TouchdownEvent"
TOUCHDOWN_KINDS = {0: "touchdown", 1: "settled"}

RECORD_HEAD = struct.Struct("<BQ")          # opcode, body length
CHUNK_HEAD = struct.Struct("<QQQII")        # start and end time, records' size, CRC32, compression length
MESSAGE_HEAD = struct.Struct("<HIQQ")       # channel id, sequence, log time, publish time
FOOTER_BODY = struct.Struct("<QQI")         # summary start, summary offset start, summary CRC32
FOOTER_BYTES = RECORD_HEAD.size + FOOTER_BODY.size + len(MCAP0_MAGIC)
# The largest chunk (uncompressed records) read into memory. The recorder's chunks are 256 KiB
# and a message larger than that makes a chunk of its own; a damaged size field must not make
# the reader allocate whatever it says.
MAX_CHUNK_BYTES = 2**30
_PARSED = {Opcode.CHANNEL: Channel, Opcode.SCHEMA: Schema, Opcode.METADATA: Metadata}


@dataclass
class TopicSummary:
    topic: str
    type_name: str
    message_encoding: str
    offered_qos_profiles: str
    count: int = 0
    undecodable: int = 0


@dataclass
class DamagedRecord:
    """A record of the file left out: its byte offset, its kind (``chunk``, ``channel``, ...),
    why, and how many messages it held (from the message indexes; None when unknown)."""

    offset: int
    kind: str
    reason: str
    messages: int | None = None

    def describe(self) -> str:
        return f"the {self.kind} at byte {self.offset} is damaged ({self.reason})"


@dataclass
class RecordingSummary:
    """What one pass over a recording found. Times are MCAP log times in ns; `damaged` and
    `undecodable` (the messages' places in the pass) are what was skipped, with ``skip_damaged``."""

    path: pathlib.Path
    size_bytes: int
    topics: dict[str, TopicSummary] = field(default_factory=dict)
    message_count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    log_time: str | None = None
    closed_cleanly: bool = False
    truncated: bool = False
    takeoffs: list[dict] = field(default_factory=list)
    landings: list[dict] = field(default_factory=list)
    damaged: list[DamagedRecord] = field(default_factory=list)
    undecodable: set[int] = field(default_factory=set)

    @property
    def duration_s(self) -> float:
        return 0.0 if self.start_ns is None else (self.end_ns - self.start_ns) / 1e9

    def truncation_note(self) -> str:
        last = "" if self.end_ns is None else f", the last at log time {self.end_ns / 1e9:.3f} s"
        return (f"{self.path} is truncated ({self.size_bytes} bytes end inside a record): "
                f"{self.message_count} messages readable{last}")

    def damage_note(self) -> str | None:
        """One line on what was skipped as damaged; None when nothing was."""
        parts = []
        if self.damaged:
            kinds = {d.kind for d in self.damaged}
            kind = kinds.pop() if len(kinds) == 1 else "record"
            held = [d.messages for d in self.damaged]
            known = sum(n for n in held if n is not None)
            count = (_messages(known) if None not in held else
                     f"at least {_messages(known)}" if known else "an unknown number of messages")
            # Several skips in one record (each message of a chunk whose channel was lost) name it once.
            offsets = list(dict.fromkeys(d.offset for d in self.damaged))
            many = len(offsets) != 1
            parts.append(f"{len(offsets)} damaged {kind}{'s' if many else ''} (at byte"
                         f"{'s' if many else ''} {', '.join(str(o) for o in offsets)}) "
                         f"holding {count}")
        if self.undecodable:
            topics = ", ".join(f"{t.undecodable} on {t.topic}" for t in sorted(
                self.topics.values(), key=lambda t: t.topic) if t.undecodable)
            many = len(self.undecodable) != 1
            parts.append(f"{_messages(len(self.undecodable))} that do{'' if many else 'es'} not "
                         f"decode ({topics})")
        return f"{self.path}: skipped {' and '.join(parts)}" if parts else None

    def as_dict(self) -> dict:
        return {
            "file": str(self.path), "size_bytes": self.size_bytes,
            "message_count": self.message_count, "duration_s": self.duration_s,
            "start_s": None if self.start_ns is None else self.start_ns / 1e9,
            "log_time": self.log_time, "closed_cleanly": self.closed_cleanly,
            "truncated": self.truncated,
            "topics": {t.topic: {"type": t.type_name, "count": t.count,
                                 "undecodable": t.undecodable}
                       for t in self.topics.values()},
            "takeoffs": self.takeoffs, "landings": self.landings,
            "damaged": [asdict(d) for d in self.damaged],
            "undecodable_messages": len(self.undecodable),
        }


def _messages(count: int) -> str:
    return f"{count} message{'' if count == 1 else 's'}"


class _Damage(Exception):
    """A record fails a check; the message says which."""


def _record_kind(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"record with opcode {opcode:#04x}"


def _parse(opcode: int, body: bytes) -> Channel | Schema | Message | Metadata:
    """A Channel, Schema, Message or Metadata record from its body."""
    try:
        if opcode == Opcode.MESSAGE:
            channel_id, sequence, log_time, publish_time = MESSAGE_HEAD.unpack_from(body)
            return Message(channel_id=channel_id, sequence=sequence, log_time=log_time,
                           publish_time=publish_time, data=body[MESSAGE_HEAD.size:])
        return _PARSED[opcode].read(ReadDataStream(io.BytesIO(body)))
    except (struct.error, McapError, UnicodeDecodeError) as exc:
        raise _Damage(f"a {_record_kind(opcode)} record does not parse: {exc}") from None


def _decompressed(compression: str, data: bytes, size: int) -> bytes:
    """A chunk's records, `size` bytes as its header declares, never more."""
    if size > MAX_CHUNK_BYTES:
        raise _Damage(f"it declares {size} bytes of records, more than the {MAX_CHUNK_BYTES} "
                      "a chunk may hold")
    try:
        if compression == "zstd":
            framed = zstandard.frame_content_size(data)
            if framed not in (-1, size):
                raise _Damage(f"its zstd frame holds {framed} bytes, the chunk declares {size}")
            records = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        elif compression == "lz4":
            records = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size)
        elif compression == "":
            records = data
        else:
            raise _Damage(f"compression {compression!r} is none of zstd, lz4 or none")
    except (zstandard.ZstdError, RuntimeError) as exc:
        raise _Damage(f"its data does not decompress as {compression}: {exc}") from None
    if len(records) != size:
        raise _Damage(f"its data holds {len(records)} bytes of records, the chunk declares {size}")
    return records


def _chunk_records(body: bytes) -> list[Channel | Schema | Message]:
    """A chunk's Channel, Schema and Message records, each check passed first (its sizes, its
    compression, the CRC32 of its records when it has one)."""
    try:
        _start, _end, size, crc, name_length = CHUNK_HEAD.unpack_from(body)
        compression = body[CHUNK_HEAD.size:CHUNK_HEAD.size + name_length].decode()
        (data_length,) = struct.unpack_from("<Q", body, CHUNK_HEAD.size + name_length)
    except (struct.error, UnicodeDecodeError):
        raise _Damage("its header does not parse") from None
    begin = CHUNK_HEAD.size + name_length + 8
    data = body[begin:begin + data_length]
    if len(data) != data_length:
        raise _Damage(f"its data of {data_length} bytes runs past the record's end")
    records = _decompressed(compression, data, size)
    if crc and (actual := zlib.crc32(records)) != crc:
        raise _Damage(f"its records' CRC32 is {actual:#010x}, the chunk says {crc:#010x}")
    out, pos = [], 0
    while pos < len(records):
        if pos + RECORD_HEAD.size > len(records):
            raise _Damage("its records end inside a record header")
        opcode, length = RECORD_HEAD.unpack_from(records, pos)
        pos += RECORD_HEAD.size
        if pos + length > len(records):
            raise _Damage(f"a {_record_kind(opcode)} record runs past the end of its records")
        if opcode in (Opcode.CHANNEL, Opcode.SCHEMA, Opcode.MESSAGE):
            out.append(_parse(opcode, records[pos:pos + length]))
        pos += length
    return out


class RecordingFile:
    """An MCAP file opened for reading in file order; raises ReplayError if it is not one.

    `messages()` yields (channel, schema, message) up to the end of the readable part and
    may be called again for another pass; afterwards `truncated`, `closed_cleanly` (a footer
    pointing at a summary section: the recorder stopped cleanly), `metadata` and `damaged`
    (the records skipped, with ``skip_damaged``; without it the first one raises
    DamagedRecordingError) describe what that pass found.
    """

    def __init__(self, path: str | os.PathLike, *, skip_damaged: bool = False) -> None:
        self.path = pathlib.Path(path)
        self.skip_damaged = skip_damaged
        try:
            self._file = self.path.open("rb")
        except FileNotFoundError:
            raise ReplayError(f"{self.path}: no such file") from None
        except OSError as exc:
            raise ReplayError(f"{self.path}: {exc.strerror}") from None
        self.size_bytes = os.fstat(self._file.fileno()).st_size
        magic = self._file.read(len(MCAP0_MAGIC))
        if magic != MCAP0_MAGIC:
            self.close()
            if not magic:
                raise ReplayError(f"{self.path}: empty file, not an MCAP recording")
            if len(magic) < len(MCAP0_MAGIC) and MCAP0_MAGIC.startswith(magic):
                raise ReplayError(f"{self.path}: truncated inside the MCAP magic bytes "
                                  f"({len(magic)} bytes), no records")
            raise ReplayError(f"{self.path}: not an MCAP file (bad magic bytes)")
        self.truncated = False
        self.closed_cleanly = False
        self.metadata: dict[str, dict[str, str]] = {}
        self.damaged: list[DamagedRecord] = []
        self._gaps: list[tuple[int, int]] = []

    def messages(self) -> Iterator[tuple[Channel, Schema | None, Message]]:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        self.truncated = self.closed_cleanly = False
        self.damaged = []
        self.size_bytes = os.fstat(self._file.fileno()).st_size
        self._gaps = []
        seen_chunks: set[int] = set()
        last_chunk_damaged = False
        for offset, opcode, body in self._data_records():
            if opcode == Opcode.MESSAGE_INDEX and last_chunk_damaged:
                # The message index after a chunk lists its messages on one channel (16 bytes each).
                entries = struct.unpack_from("<I", body, 2)[0] // 16 if len(body) >= 6 else 0
                self.damaged[-1].messages = (self.damaged[-1].messages or 0) + entries
                continue
            if opcode not in (Opcode.CHUNK, *_PARSED, Opcode.MESSAGE):
                continue
            last_chunk_damaged = False
            if opcode == Opcode.CHUNK:
                seen_chunks.add(offset)
            try:
                records = _chunk_records(body) if opcode == Opcode.CHUNK else [_parse(opcode, body)]
            except _Damage as exc:
                self._damaged(DamagedRecord(offset, _record_kind(opcode), str(exc)))
                last_chunk_damaged = opcode == Opcode.CHUNK
                continue
            for record in records:
                if isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        self._damaged(DamagedRecord(
                            offset, _record_kind(opcode), f"a message on channel "
                            f"{record.channel_id} comes before that channel's record", 1))
                        continue
                    yield channel, schemas.get(channel.schema_id), record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Metadata):
                    self.metadata[record.name] = record.metadata
        self._check_index(seen_chunks)

    def _damaged(self, record: DamagedRecord) -> None:
        if not self.skip_damaged:
            raise DamagedRecordingError(f"{self.path}: {record.describe()}")
        self.damaged.append(record)

    def _read_at(self, offset: int, length: int) -> bytes:
        self._file.seek(offset)
        return self._file.read(length)

    def _data_records(self) -> Iterator[tuple[int, int, bytes]]:
        """(byte offset, opcode, body) of each record before the DataEnd, in file order; then
        looks at the footer (`_tail`)."""
        offset = len(MCAP0_MAGIC)
        while offset is not None:
            head = self._read_at(offset, RECORD_HEAD.size)
            if len(head) < RECORD_HEAD.size:
                self.truncated = True
                return
            opcode, length = RECORD_HEAD.unpack(head)
            end = offset + RECORD_HEAD.size + length
            if end > self.size_bytes:
                offset = self._resync(offset, opcode, f"it declares {length} bytes, past the end "
                                                      "of the file")
            elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
                if self._ends_data_section(offset, opcode, end):
                    self._tail()
                    return
                offset = self._resync(offset, opcode, "the footer puts the end of the data "
                                                      "section elsewhere")
            else:
                yield offset, opcode, self._file.read(length)
                offset = end

    def _ends_data_section(self, offset: int, opcode: int, end: int) -> bool:
        """Whether a DataEnd (ending at `end`) or Footer record at `offset` is where the footer
        says the data section ends; anywhere in a file that has no footer."""
        footer = self._footer()
        if footer is None:
            return True
        footer_at = self.size_bytes - FOOTER_BYTES
        return offset == footer_at if opcode == Opcode.FOOTER else end == (footer[0] or footer_at)

    def _resync(self, offset: int, opcode: int, reason: str) -> int | None:
        """Where to go on after a record that breaks the file's framing: nowhere when the file
        is truncated (it has no footer), else the next chunk of the summary's chunk index."""
        footer = self._footer()
        if footer is None:
            self.truncated = True
            return None
        self._damaged(DamagedRecord(offset, _record_kind(opcode), reason))
        resume = next((start for start in self._chunk_starts(footer) if offset < start < footer[0]),
                      None)
        if resume is None:
            self.closed_cleanly = footer[0] != 0
        self._gaps.append((offset, footer[0] if resume is None else resume))
        return resume

    def _check_index(self, seen: set[int]) -> None:
        """Every chunk the summary's chunk index lists was read (good or damaged) or lies in a
        part skipped for damage: a chunk whose record head was damaged (its opcode) is read
        past as an unknown record, and only the index tells it was there."""
        footer = self._footer()
        if footer is None or not footer[0]:
            return
        for start in self._chunk_starts(footer):
            if start not in seen and not any(a <= start < b for a, b in self._gaps):
                self._damaged(DamagedRecord(start, "chunk", "reading the file in order does not "
                                            "reach it (the summary's chunk index lists it)"))

    def _tail(self) -> None:
        """After the DataEnd: the summary section is not needed for reading, so only the
        footer at the end of the file counts; without one the file was cut short."""
        footer = self._footer()
        self.truncated = footer is None
        self.closed_cleanly = footer is not None and footer[0] != 0

    def _footer(self) -> tuple[int, int, int] | None:
        """The footer's fields when the file ends with a footer and the magic bytes, else None."""
        if self.size_bytes < len(MCAP0_MAGIC) + FOOTER_BYTES:
            return None
        tail = self._read_at(self.size_bytes - FOOTER_BYTES, FOOTER_BYTES)
        opcode, length = RECORD_HEAD.unpack_from(tail)
        if (opcode, length) != (Opcode.FOOTER, FOOTER_BODY.size) or not tail.endswith(MCAP0_MAGIC):
            return None
        return FOOTER_BODY.unpack_from(tail, RECORD_HEAD.size)

    def _chunk_starts(self, footer: tuple[int, int, int]) -> list[int]:
        """The byte offsets of the chunks in the summary section's chunk indexes ([] if none)."""
        offset, end, starts = footer[0], self.size_bytes - FOOTER_BYTES, []
        while 0 < offset and offset + RECORD_HEAD.size <= end:
            opcode, length = RECORD_HEAD.unpack(self._read_at(offset, RECORD_HEAD.size))
            if offset + RECORD_HEAD.size + length > end:
                break
            if opcode == Opcode.CHUNK_INDEX and length >= 24:
                starts.append(struct.unpack_from("<Q", self._file.read(24), 16)[0])
            offset += RECORD_HEAD.size + length
        return sorted(starts)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "RecordingFile":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def _stamp_s(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def undecodable(path: pathlib.Path, topic: str, type_name: str, log_ns: int,
                exc: BaseException) -> DamagedRecordingError:
    """The error for a message whose bytes do not decode as its type."""
    reason = (str(exc).splitlines() or [""])[0][:160] or type(exc).__name__
    return DamagedRecordingError(f"{path}: the {topic} message at log time {log_ns / 1e9:.9f} s "
                                 f"does not decode as {type_name or 'its type'} ({reason})")


class Decoders:
    """Decodes a recording's messages with mcap-ros2-support from the schemas stored in it."""

    def __init__(self, path: str | os.PathLike) -> None:
        from mcap_ros2.decoder import DecoderFactory

        self.path = pathlib.Path(path)
        self._factory = DecoderFactory()

    def decode(self, channel: Channel, schema: Schema | None, message: Message):
        """The message as an object, None for an encoding without a decoder; a message that
        does not decode raises DamagedRecordingError naming its topic and log time."""
        try:
            decoder = self._factory.decoder_for(channel.message_encoding, schema)
            return None if decoder is None else decoder(message.data)
        except Exception as exc:  # damaged bytes fail wherever the decoder trips on them
            raise undecodable(self.path, channel.topic, schema.name if schema else "",
                              message.log_time, exc) from None


def _event(type_name: str, msg, log_ns: int) -> tuple[str, dict]:
    if type_name == TAKEOFF_TYPE:
        return "takeoffs", {"hop_id": msg.hop_id, "time_s": _stamp_s(msg.header),
                            "log_time_s": log_ns / 1e9, "v_h_m_s": msg.v_h,
                            "theta_h_rad": msg.theta_h, "micro_contacts": msg.micro_contacts,
                            "beta_rad_s2": msg.command.beta}
    return "landings", {"hop_id": msg.hop_id, "time_s": _stamp_s(msg.header),
                        "log_time_s": log_ns / 1e9,
                        "kind": TOUCHDOWN_KINDS.get(msg.kind, str(msg.kind)),
                        "distance_m": msg.distance, "flight_time_s": msg.flight_time,
                        "bounces": msg.bounces}


def summarize(path: str | os.PathLike, *, skip_damaged: bool = False,
              decode_all: bool = False) -> RecordingSummary:
    """One pass over the recording: counts, time span, take-off and landing events.

    The events are decoded, and with ``decode_all`` every message. A damaged chunk or a
    message that does not decode raises DamagedRecordingError; with ``skip_damaged`` they are
    left out of the counts and listed in `damaged` and `undecodable`."""
    decoders = Decoders(path)
    with RecordingFile(path, skip_damaged=skip_damaged) as recording:
        summary = RecordingSummary(recording.path, recording.size_bytes)
        for place, (channel, schema, message) in enumerate(recording.messages()):
            topic = summary.topics.get(channel.topic)
            if topic is None:
                topic = summary.topics[channel.topic] = TopicSummary(
                    channel.topic, schema.name if schema else "", channel.message_encoding,
                    channel.metadata.get("offered_qos_profiles", ""))
            try:
                msg = (decoders.decode(channel, schema, message)
                       if decode_all or topic.type_name in (TAKEOFF_TYPE, TOUCHDOWN_TYPE) else None)
            except DamagedRecordingError:
                if not skip_damaged:
                    raise
                topic.undecodable += 1
                summary.undecodable.add(place)
                continue
            topic.count += 1
            summary.message_count += 1
            if summary.start_ns is None:
                summary.start_ns = summary.end_ns = message.log_time
            summary.start_ns = min(summary.start_ns, message.log_time)
            summary.end_ns = max(summary.end_ns, message.log_time)
            if topic.type_name in (TAKEOFF_TYPE, TOUCHDOWN_TYPE) and msg is not None:
                key, event = _event(topic.type_name, msg, message.log_time)
                getattr(summary, key).append(event)
        summary.truncated = recording.truncated
        summary.closed_cleanly = recording.closed_cleanly
        summary.damaged = recording.damaged
        summary.log_time = recording.metadata.get(METADATA_NAME, {}).get("log_time")
    return summary


def format_summary(summary: RecordingSummary) -> str:
    state = ("closed cleanly" if summary.closed_cleanly else
             "truncated" if summary.truncated else "not closed (no summary section)")
    time_base = f", log time: {summary.log_time}" if summary.log_time else ""
    lines = [f"{summary.path}: {summary.message_count} messages on {len(summary.topics)} topics "
             f"over {summary.duration_s:.3f} s ({state}{time_base})"]
    width = max((len(t) for t in summary.topics), default=0)
    for t in sorted(summary.topics.values(), key=lambda t: t.topic):
        skipped = f"  ({t.undecodable} that do not decode, skipped)" if t.undecodable else ""
        lines.append(f"  {t.topic:<{width}}  {t.count:>7}  {t.type_name}{skipped}")
    for d in summary.damaged:
        held = "" if d.messages is None else f", {_messages(d.messages)}"
        lines.append(f"skipped {d.kind} at byte {d.offset}: {d.reason}{held}")
    lines.append(f"take-offs: {len(summary.takeoffs)}")
    for e in summary.takeoffs:
        lines.append(f"  hop {e['hop_id']}: t = {e['time_s']:.4f} s, v_h = {e['v_h_m_s']:.6f} m/s, "
                     f"theta_h = {math.degrees(e['theta_h_rad']):.2f} deg, "
                     f"beta = {e['beta_rad_s2']:g} rad/s^2, micro-contacts = {e['micro_contacts']}")
    lines.append(f"landings: {len(summary.landings)}")
    for e in summary.landings:
        lines.append(f"  hop {e['hop_id']}: {e['kind']} at t = {e['time_s']:.4f} s, distance = "
                     f"{e['distance_m']:.4f} m, flight time = {e['flight_time_s']:.3f} s, "
                     f"bounces = {e['bounces']}")
    return "\n".join(lines)


def select_topics(summary: RecordingSummary, topics: Sequence[str] | None) -> list[str]:
    """The recording's topics to replay, sorted; ReplayError names any it does not have."""
    selected = sorted(set(summary.topics if topics is None else topics))
    unknown = [t for t in selected if t not in summary.topics]
    if unknown:
        raise ReplayError(f"{summary.path} has no topic {', '.join(unknown)} "
                          f"(it has {', '.join(sorted(summary.topics)) or 'no messages'})")
    return selected
