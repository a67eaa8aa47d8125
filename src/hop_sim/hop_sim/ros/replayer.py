"""Replaying MCAP recordings onto ROS 2 topics, and summarising them without ROS.

`summarize(path)` reads a recording (no ROS graph needed) and reports its topics, counts,
duration, take-offs (v_h, theta_h, time) and landings (touchdown / settled distance),
decoding the hop_msgs events with mcap-ros2-support from the schemas stored in the file, so
it works wherever the file goes.

`replay(path, ...)` publishes every recorded message, as the serialized CDR bytes it was
recorded as, on its topic with the recorded spacing divided by `rate`: message i goes out at
wall time t0 + (log_time_i - log_time_0) / rate, scheduled from the start so waiting errors
do not add up. Messages go out in file order (the recorder writes them in log-time order).
The recorded `/clock` is replayed like any topic, so nodes with use_sim_time follow the run.
Publisher QoS comes from `offered_qos_profiles`: reliable unless a recorded publisher was
best effort, transient_local only when every recorded publisher was (as rosbag2 decides),
depth the largest offered (at least 10); deadline, lifespan and liveliness stay at their
defaults. Before the first message the replay waits (at most `wait_s`) until every topic has
a subscriber, since DDS discovery on loopback takes from milliseconds to seconds; at the end
it waits for reliable subscribers to acknowledge the last messages before leaving.

Files are read record by record to the end of their readable part, so a recording whose
recorder was killed replays up to its last complete chunk; a file that ends inside a record
is reported as truncated, with how much was readable.
"""

import json
import math
import os
import pathlib
import signal
import struct
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import yaml
import zstandard
from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.well_known import MessageEncoding
from mcap.writer import MCAP0_MAGIC

from hop_sim.ros.recorder import METADATA_NAME, RecordingError, message_class

TAKEOFF_TYPE = "hop_msgs/msg/TakeoffEvent"
TOUCHDOWN_TYPE = "hop_msgs/msg/TouchdownEvent"
TOUCHDOWN_KINDS = {0: "touchdown", 1: "settled"}
MIN_REPLAY_DEPTH = 10
DEFAULT_WAIT_S = 5.0
# How long the end of a replay waits for reliable subscribers to acknowledge the last messages.
ACK_WAIT_S = 2.0
# How often to look whether DDS discovery has matched the subscribers we wait for.
MATCH_POLL_S = 0.01


class ReplayError(Exception):
    """The recording cannot be read (missing, empty, not an MCAP) or the request is invalid."""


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


def _policy_name(enum_type, value) -> str:
    """A QoS policy from offered_qos_profiles as its lower-case name; rosbag2 before Jazzy
    wrote the rmw enum's integer value instead of the name."""
    if isinstance(value, int):
        try:
            return enum_type(value).name.lower()
        except ValueError:
            return "unknown"
    return str(value).lower()


def replay_qos(offered_qos_profiles: str):
    """The publisher QoS for replaying a channel, from its offered_qos_profiles YAML."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    try:
        offers = yaml.safe_load(offered_qos_profiles) or []
    except yaml.YAMLError:
        offers = []
    offers = [o for o in offers if isinstance(o, dict)] if isinstance(offers, list) else []
    reliability = [_policy_name(ReliabilityPolicy, o.get("reliability")) for o in offers]
    durability = [_policy_name(DurabilityPolicy, o.get("durability")) for o in offers]
    depths = [o.get("depth") for o in offers if isinstance(o.get("depth"), int)]
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max([MIN_REPLAY_DEPTH, *depths]),
        reliability=ReliabilityPolicy.BEST_EFFORT if "best_effort" in reliability
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if durability and all(d == "transient_local" for d in durability)
        else DurabilityPolicy.VOLATILE)


@dataclass
class ReplayResult:
    """Messages published per topic, complete passes over the file, wall time, whether a
    stop request ended it, and the topics not replayed with the reason."""

    published: dict[str, int]
    passes: int
    wall_s: float
    interrupted: bool
    skipped: dict[str, str]


def select_topics(summary: RecordingSummary, topics: Sequence[str] | None) -> list[str]:
    """The recording's topics to replay, sorted; ReplayError names any it does not have."""
    selected = sorted(set(summary.topics if topics is None else topics))
    unknown = [t for t in selected if t not in summary.topics]
    if unknown:
        raise ReplayError(f"{summary.path} has no topic {', '.join(unknown)} "
                          f"(it has {', '.join(sorted(summary.topics)) or 'no messages'})")
    return selected


def _check_pacing(rate: float, wait_s: float) -> None:
    if not 0 < rate < float("inf"):
        raise ReplayError(f"--rate must be a positive number, got {rate}")
    if not 0 <= wait_s < float("inf"):
        raise ReplayError(f"--wait must be a number of seconds >= 0, got {wait_s}")


def _sleep_until(deadline: float, stop: threading.Event) -> bool:
    """Sleep until time.monotonic() reaches deadline; False if `stop` was set meanwhile."""
    while (left := deadline - time.monotonic()) > 0:
        if stop.wait(left):
            return False
    return not stop.is_set()


def _wait_for_subscribers(publishers, wait_s: float, stop: threading.Event) -> bool:
    """Wait until each publisher has a matched subscription or wait_s passed; False if `stop`
    was set meanwhile."""
    deadline = time.monotonic() + wait_s
    while any(p.get_subscription_count() == 0 for p in publishers) and time.monotonic() < deadline:
        if not _sleep_until(min(deadline, time.monotonic() + MATCH_POLL_S), stop):
            return False
    return not stop.is_set()


def replay(path: str | os.PathLike, *, rate: float = 1.0, loop: bool = False,
           topics: Sequence[str] | None = None, wait_s: float = DEFAULT_WAIT_S,
           stop: threading.Event | None = None,
           summary: RecordingSummary | None = None) -> ReplayResult:
    """Publish the recording's messages on their topics (see the module docstring).

    `topics`: replay only these; `wait_s`: before the first message, wait until every
    replayed topic has a subscriber, at most this long (DDS discovery on loopback takes from
    a few ms to a few s); `loop`: start over at the end until `stop` is set. Setting `stop`
    (from a signal handler or another thread) ends the replay within a few ms. It runs in an
    rclpy context of its own, so it works in a process that uses rclpy already.
    Raises ReplayError for bad input, before ROS starts.
    """
    _check_pacing(rate, wait_s)
    summary = summary or summarize(path)
    selected = select_topics(summary, topics)
    stop = stop or threading.Event()

    from hop_sim.ros.env import default_to_localhost

    default_to_localhost()
    import rclpy
    from rclpy.duration import Duration
    from rclpy.signals import SignalHandlerOptions

    publishers, skipped, published = {}, {}, {}
    passes = 0
    started = time.monotonic()
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = rclpy.create_node("replay", context=context)
        for topic in selected:
            info = summary.topics[topic]
            if info.message_encoding != MessageEncoding.CDR:
                skipped[topic] = f"message encoding {info.message_encoding!r} is not cdr"
                continue
            try:
                msg_class = message_class(info.type_name)
            except RecordingError as exc:
                skipped[topic] = str(exc)
                continue
            publishers[topic] = node.create_publisher(msg_class, topic,
                                                      replay_qos(info.offered_qos_profiles))
        for topic, reason in skipped.items():
            node.get_logger().warning(f"not replaying {topic}: {reason}")
        published = dict.fromkeys(publishers, 0)
        with RecordingFile(summary.path) as recording:
            first_log_ns = None
            running = _wait_for_subscribers(publishers.values(), wait_s, stop)
            while running:
                pass_start = time.monotonic()
                for channel, _, message in recording.messages():
                    publisher = publishers.get(channel.topic)
                    if publisher is None:
                        continue
                    first_log_ns = message.log_time if first_log_ns is None else first_log_ns
                    due = pass_start + (message.log_time - first_log_ns) / 1e9 / rate
                    if not _sleep_until(due, stop):
                        break
                    publisher.publish(message.data)
                    published[channel.topic] += 1
                else:
                    passes += 1
                running = loop and bool(publishers) and not stop.is_set()
        # Destroying a publisher drops what its subscribers have not acknowledged yet, which
        # would lose the last messages of the replay.
        ack_deadline = time.monotonic() + ACK_WAIT_S
        for publisher in publishers.values():
            left = max(0.0, ack_deadline - time.monotonic())
            publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.shutdown(context=context)
    return ReplayResult(published, passes, time.monotonic() - started, stop.is_set(), skipped)


def _stop_on_signals() -> threading.Event:
    """An event that SIGINT and SIGTERM set, for the `hop replay` process."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def run(path: str, *, rate: float, loop: bool, topics: Sequence[str] | None, wait_s: float,
        summary_only: bool, as_json: bool) -> int:
    """`hop replay`: 0 when done, 2 (after doing what it could) for a truncated file."""
    _check_pacing(rate, wait_s)
    summary = summarize(path)
    if summary_only:
        print(json.dumps(summary.as_dict()) if as_json else format_summary(summary))
    else:
        if summary.truncated:
            print(f"hop: {summary.truncation_note()}; replaying those", file=sys.stderr, flush=True)
        if not as_json:
            count = sum(summary.topics[t].count for t in select_topics(summary, topics))
            print(f"replaying {count} messages recorded over {summary.duration_s:.3f} s "
                  f"at rate {rate:g}{' (loop)' if loop else ''}", flush=True)
        result = replay(path, rate=rate, loop=loop, topics=topics, wait_s=wait_s,
                        stop=_stop_on_signals(), summary=summary)
        if as_json:
            print(json.dumps({"file": str(summary.path), "published": result.published,
                              "passes": result.passes, "wall_s": result.wall_s,
                              "interrupted": result.interrupted, "skipped": result.skipped,
                              "truncated": summary.truncated}))
        else:
            print(f"published {sum(result.published.values())} messages on "
                  f"{len(result.published)} topics in {result.wall_s:.2f} s"
                  f"{' (interrupted)' if result.interrupted else ''}")
    if summary.truncated:
        if summary_only:
            print(f"hop: {summary.truncation_note()}", file=sys.stderr)
        return 2
    return 0
