"""Reading and summarising MCAP recordings, without ROS.

`summarize(path)` reads a recording (no ROS graph needed) and reports its topics, counts,
duration, take-offs (v_h, theta_h, time) and landings (touchdown / settled distance),
decoding the hop_msgs events with mcap-ros2-support from the schemas stored in the file, so
it works wherever the file goes.

Files are read record by record to the end of their readable part (`RecordingFile`), so a
recording whose recorder was killed is read up to its last complete chunk; a file that ends
inside a record is reported as truncated, with how much was readable.
"""

import math
import os
import pathlib
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import zstandard
from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC

from hop_sim.bag.errors import ReplayError
from hop_sim.bag.writer import METADATA_NAME

TAKEOFF_TYPE = "hop_msgs/msg/TakeoffEvent"
TOUCHDOWN_TYPE = "hop_msgs/msg/TouchdownEvent"
TOUCHDOWN_KINDS = {0: "touchdown", 1: "settled"}


@dataclass
class TopicSummary:
    topic: str
    type_name: str
    message_encoding: str
    offered_qos_profiles: str
    count: int = 0


@dataclass
class RecordingSummary:
    """What one pass over a recording found. Times are MCAP log times in ns."""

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

    @property
    def duration_s(self) -> float:
        return 0.0 if self.start_ns is None else (self.end_ns - self.start_ns) / 1e9

    def truncation_note(self) -> str:
        last = "" if self.end_ns is None else f", the last at log time {self.end_ns / 1e9:.3f} s"
        return (f"{self.path} is truncated ({self.size_bytes} bytes end inside a record): "
                f"{self.message_count} messages readable{last}")

    def as_dict(self) -> dict:
        return {
            "file": str(self.path), "size_bytes": self.size_bytes,
            "message_count": self.message_count, "duration_s": self.duration_s,
            "start_s": None if self.start_ns is None else self.start_ns / 1e9,
            "log_time": self.log_time, "closed_cleanly": self.closed_cleanly,
            "truncated": self.truncated,
            "topics": {t.topic: {"type": t.type_name, "count": t.count}
                       for t in self.topics.values()},
            "takeoffs": self.takeoffs, "landings": self.landings,
        }


class RecordingFile:
    """An MCAP file opened for reading in file order; raises ReplayError if it is not one.

    `messages()` yields (channel, schema, message) up to the end of the readable part and
    may be called again for another pass; afterwards `truncated`, `closed_cleanly` (a footer
    pointing at a summary section: the recorder stopped cleanly) and `metadata` describe
    what that pass found.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = pathlib.Path(path)
        try:
            self._file = self.path.open("rb")
        except FileNotFoundError:
            raise ReplayError(f"{self.path}: no such file") from None
        except OSError as exc:
            raise ReplayError(f"{self.path}: {exc.strerror}") from None
        self.size_bytes = os.fstat(self._file.fileno()).st_size
        magic = self._file.read(len(MCAP0_MAGIC))
        if not magic:
            self.close()
            raise ReplayError(f"{self.path}: empty file, not an MCAP recording")
        if magic != MCAP0_MAGIC:
            self.close()
            raise ReplayError(f"{self.path}: not an MCAP file (bad magic bytes)")
        self.truncated = False
        self.closed_cleanly = False
        self.metadata: dict[str, dict[str, str]] = {}

    def messages(self) -> Iterator[tuple[Channel, Schema | None, Message]]:
        self._file.seek(0)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        self.truncated = False
        try:
            for record in StreamReader(self._file).records:
                if isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        raise ReplayError(f"{self.path}: a message on channel {record.channel_id} "
                                          "comes before that channel's record")
                    yield channel, schemas.get(channel.schema_id), record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Metadata):
                    self.metadata[record.name] = record.metadata
                elif isinstance(record, Footer):
                    self.closed_cleanly = record.summary_start != 0
        except (McapError, struct.error, zstandard.ZstdError):
            # A file cut short (SIGKILL mid-write, copy interrupted) ends inside a record.
            self.truncated = True

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "RecordingFile":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def _stamp_s(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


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


def summarize(path: str | os.PathLike) -> RecordingSummary:
    """One pass over the recording: counts, time span, take-off and landing events."""
    from mcap_ros2.decoder import DecoderFactory

    decoders = DecoderFactory()
    with RecordingFile(path) as recording:
        summary = RecordingSummary(recording.path, recording.size_bytes)
        for channel, schema, message in recording.messages():
            topic = summary.topics.get(channel.topic)
            if topic is None:
                topic = summary.topics[channel.topic] = TopicSummary(
                    channel.topic, schema.name if schema else "", channel.message_encoding,
                    channel.metadata.get("offered_qos_profiles", ""))
            topic.count += 1
            summary.message_count += 1
            if summary.start_ns is None:
                summary.start_ns = summary.end_ns = message.log_time
            summary.start_ns = min(summary.start_ns, message.log_time)
            summary.end_ns = max(summary.end_ns, message.log_time)
            decode = (decoders.decoder_for(channel.message_encoding, schema)
                      if topic.type_name in (TAKEOFF_TYPE, TOUCHDOWN_TYPE) else None)
            if decode is not None:
                key, event = _event(topic.type_name, decode(message.data), message.log_time)
                getattr(summary, key).append(event)
        summary.truncated = recording.truncated
        summary.closed_cleanly = recording.closed_cleanly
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
        lines.append(f"  {t.topic:<{width}}  {t.count:>7}  {t.type_name}")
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
