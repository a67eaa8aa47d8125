"""Recording the stack's ROS 2 topics to MCAP (SPEC §7), readable by standard tools.

The file follows the MCAP `ros2` profile as rosbag2 writes it: one schema per message type,
named `pkg/msg/Type`, encoding `ros2msg` (the type's .msg text, then each dependency once,
headed by a line of 80 `=` and `MSG: pkg/Type`); one channel per topic, message encoding
`cdr`, with the publishers' QoS in the `offered_qos_profiles` channel metadata (rosbag2's
YAML); messages are the serialized CDR bytes exactly as received (raw subscriptions, no
deserialization). Unlike rosbag2, whose default is uncompressed, chunks are zstd-compressed.

Times, in nanoseconds:
- log_time is simulation time: the latest `/clock` value when the message arrived, so a
  replay that publishes the recorded `/clock` reproduces the run's timeline. Messages that
  arrive before any `/clock` (latched events from before the recorder started) are held up
  to `clock_wait_s` and take the first `/clock` value; when none comes, they take 0, as ROS
  time reads 0 under use_sim_time before the first `/clock`. Only when no node publishes
  `/clock` does the file use the receive time (wall clock, Unix epoch) instead. One file
  never mixes the two; the choice is in the `hop_recording` metadata record (`log_time`:
  `simulation` or `receive`).
- publish_time is the receive time (wall clock, Unix epoch): when the recorder got the
  message, which keeps the real pacing of a run visible next to its simulation time.

Crash safety: the recorder closes the current chunk every `flush_period_s` (0.5 s) and after
each flush the file on disk ends with a provisional DataEnd + Footer (no summary section), so
it is a valid MCAP that rosbags, mcap and mcap-ros2-support read without repair. A SIGKILL
therefore loses at most the last flush period, plus up to `clock_wait_s` for messages held
while the time base is undecided at the start. SIGINT / SIGTERM write the full summary
(statistics, chunk and message indexes).

The MCAP parts (definitions, QoS YAML, the writer) import without rclpy; `Recorder` and
`main` are the ROS shell.
"""

import argparse
import importlib
import os
import pathlib
import signal
import threading
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import yaml
from mcap.data_stream import RecordBuilder
from mcap.records import DataEnd, Footer
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import MCAP0_MAGIC, CompressionType, Writer

import hop_sim

SEPARATOR = "=" * 80
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring"})

PROJECT_TOPICS = ("/clock", "/rover/state", "/rover/odom", "/rover/contacts", "/hop/takeoff",
                  "/hop/touchdown", "/terrain/markers", "/rover/marker")
PROJECT_NAMESPACES = ("/hop/", "/rover/")
CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"

LOG_TIME_SIMULATION = "simulation"
LOG_TIME_RECEIVE = "receive"
METADATA_NAME = "hop_recording"

# Small enough that a burst of large messages (terrain markers) is written in pieces, large
# enough that a flush period of 50 Hz state still compresses as one chunk.
CHUNK_SIZE_BYTES = 256 * 1024
# A keep_last subscription queue this deep absorbs a stall of a couple of seconds at the
# state rate before DDS drops samples; the callbacks only copy bytes, so it rarely fills.
SUBSCRIPTION_DEPTH = 100


class RecordingError(Exception):
    """A recording cannot be started or a definition cannot be found; the message says why."""


def message_class(type_name: str) -> type:
    """The Python class of `pkg/msg/Type` (or `pkg/srv/...`), imported from the package."""
    try:
        package, kind, name = type_name.split("/")
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        raise RecordingError(f"message type {type_name!r} is not installed") from None


def _split_type(type_name: str, package: str) -> tuple[str, str]:
    """(`pkg`, `Type`) for `pkg/msg/Type`, `pkg/Type`, `Header` or a same-package `Type`."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    if len(parts) == 1:
        # .msg files may write the standard header unqualified (a ROS 1 habit rosidl accepts).
        return ("std_msgs", "Header") if type_name == "Header" else (package, type_name)
    raise RecordingError(f"cannot parse message type {type_name!r}")


def message_dependencies(package: str, text: str) -> list[str]:
    """The message types (`pkg/Type`) that the fields of one .msg text refer to, in order.

    Primitive types, arrays (`T[]`, `T[N]`, `T[<=N]`) and bounded strings (`string<=N`) are
    understood; constants need no handling, since rosidl allows them for primitives only.
    """
    found: list[str] = []
    for line in text.splitlines():
        tokens = line.split("#", 1)[0].split()
        if not tokens:
            continue
        base = tokens[0].split("[", 1)[0].split("<=", 1)[0]
        if base in PRIMITIVE_TYPES:
            continue
        dep = "/".join(_split_type(base, package))
        if dep not in found:
            found.append(dep)
    return found


def _msg_text(package: str, name: str) -> str:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        share = pathlib.Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise RecordingError(f"package {package!r} is not on AMENT_PREFIX_PATH "
                             f"(source ros2_ws/install/setup.bash)") from None
    path = share / "msg" / f"{name}.msg"
    try:
        return path.read_text()
    except OSError:
        raise RecordingError(f"no message definition {path}") from None


def message_definition(type_name: str) -> str:
    """The `ros2msg` schema text of `pkg/msg/Type`: its .msg file, then every dependency.

    Dependencies follow depth-first, each once, as `SEPARATOR` + `MSG: pkg/Type` + its .msg
    text; the .msg files come from each package's share directory (ament index).
    """
    package, name = _split_type(type_name, "")
    root = _msg_text(package, name)
    blocks = [root.rstrip("\n")]
    seen = {f"{package}/{name}"}
    stack = list(reversed(message_dependencies(package, root)))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        dep_package, dep_name = dep.split("/")
        text = _msg_text(dep_package, dep_name)
        blocks.append(f"{SEPARATOR}\nMSG: {dep}\n{text.rstrip()}")
        stack.extend(reversed([d for d in message_dependencies(dep_package, text)
                               if d not in seen]))
    return "\n".join(blocks) + "\n"


def offered_qos(profile) -> dict:
    """One rclpy QoSProfile as a rosbag2 `offered_qos_profiles` entry (lower-case policy names)."""
    def duration(value) -> dict:
        return {"sec": value.nanoseconds // 10**9, "nsec": value.nanoseconds % 10**9}

    return {
        "history": profile.history.name.lower(),
        "depth": profile.depth,
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": duration(profile.deadline),
        "lifespan": duration(profile.lifespan),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": duration(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def qos_profiles_yaml(offers: Iterable[Mapping]) -> str:
    """The `offered_qos_profiles` channel metadata: a YAML list, one entry per publisher."""
    return yaml.safe_dump([dict(o) for o in offers], sort_keys=False, default_flow_style=False)


def _provisional_tail() -> bytes:
    builder = RecordBuilder()
    DataEnd(data_section_crc=0).write(builder)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(builder)
    return builder.end() + MCAP0_MAGIC


class _ReadableAfterFlush:
    """The byte sink under mcap's Writer: the file on disk is a valid MCAP after every flush.

    Writes collect in memory; `flush()` writes them where the previous provisional tail began,
    followed by a new DataEnd + Footer (summary_start 0: no summary) + magic, in one pwrite.
    Readers then find a footer at the end of the file at any moment except inside that one
    system call. `close()` writes the rest (the Writer's real summary and footer) without a tail.
    """

    _TAIL = _provisional_tail()

    def __init__(self, path: pathlib.Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._committed = 0
        self._pending = bytearray()

    def write(self, data: bytes) -> int:
        self._pending += data
        return len(data)

    def tell(self) -> int:
        return self._committed + len(self._pending)

    def _write_at_committed(self, data: bytes) -> None:
        view = memoryview(data)
        offset = self._committed
        while view:
            written = os.pwrite(self._fd, view, offset)
            view, offset = view[written:], offset + written

    def flush(self) -> None:
        if not self._pending:
            return
        self._write_at_committed(bytes(self._pending) + self._TAIL)
        self._committed += len(self._pending)
        self._pending.clear()

    def close(self) -> None:
        self._write_at_committed(bytes(self._pending))
        self._pending.clear()
        os.close(self._fd)


@dataclass
class _Channel:
    channel_id: int
    topic: str
    type_name: str
    count: int = 0


class McapRecording:
    """Writes one MCAP file, profile `ros2`, zstd chunks; a context manager.

    `add_topic` registers a channel (and its type's schema once); `write` adds one serialized
    message; `flush` closes the current chunk and leaves a readable file on disk; `close`
    writes the summary. The path must not exist yet.
    """

    def __init__(self, path: str | os.PathLike, *, chunk_size: int = CHUNK_SIZE_BYTES,
                 compression: CompressionType = CompressionType.ZSTD) -> None:
        self.path = pathlib.Path(path)
        try:
            self._sink = _ReadableAfterFlush(self.path)
        except FileExistsError:
            raise RecordingError(f"{self.path} exists; choose a new file name") from None
        except OSError as exc:
            raise RecordingError(f"cannot create {self.path}: {exc.strerror}") from None
        self._writer = Writer(self._sink, chunk_size=chunk_size, compression=compression)
        self._writer.start(profile=Profile.ROS2, library=f"hop_sim {hop_sim.__version__}")
        # A valid, empty MCAP on disk from the start, for readers that look before the first flush.
        self._writer.flush()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, _Channel] = {}
        self.metadata: dict[str, str] = {}
        self._closed = False

    def add_topic(self, topic: str, type_name: str, definition: str,
                  offers: Iterable[Mapping]) -> int:
        if topic in self._channels:
            raise RecordingError(f"topic {topic} is already registered")
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding=SchemaEncoding.ROS2, data=definition.encode())
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding=MessageEncoding.CDR,
            schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": qos_profiles_yaml(offers)})
        self._channels[topic] = _Channel(channel_id, topic, type_name)
        return channel_id

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        channel = self._channels[topic]
        self._writer.add_message(channel.channel_id, log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns, sequence=channel.count)
        channel.count += 1

    def flush(self) -> None:
        self._writer.flush()

    def counts(self) -> dict[str, int]:
        return {c.topic: c.count for c in self._channels.values()}

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.metadata:
            self._writer.add_metadata(METADATA_NAME, dict(self.metadata))
        self._writer.finish()
        self._sink.close()

    def __enter__(self) -> "McapRecording":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


@dataclass
class _Held:
    topic: str
    data: bytes
    receive_ns: int


@dataclass
class LogTimeBase:
    """Chooses each message's MCAP log time; one time base per file (see the module docstring).

    `stamp` returns the messages to write now with their log times: none while the base is
    undecided (they are held), then the held ones in arrival order. The first `/clock` value
    (`clock`) decides simulation time. When `clock_wait_ns` pass after the first held message
    without one (`tick`, or `finish` at the end), it is simulation time if a `/clock`
    publisher exists (held messages at 0, what a ROS node with use_sim_time reads before its
    first /clock), else receive time.
    """

    clock_wait_ns: int
    mode: str | None = None
    sim_ns: int | None = None
    _held: list[_Held] = field(default_factory=list, init=False, repr=False)

    def clock(self, sim_ns: int) -> list[tuple[_Held, int]]:
        self.sim_ns = sim_ns
        if self.mode is None:
            self.mode = LOG_TIME_SIMULATION
        return self._release()

    def stamp(self, topic: str, data: bytes, receive_ns: int) -> list[tuple[_Held, int]]:
        self._held.append(_Held(topic, data, receive_ns))
        return self._release() if self.mode is not None else []

    def tick(self, now_ns: int, clock_published: bool) -> list[tuple[_Held, int]]:
        waited_ns = now_ns - self._held[0].receive_ns if self._held else -1
        if self.mode is None and waited_ns >= self.clock_wait_ns:
            return self.finish(clock_published)
        return self._release() if self.mode is not None else []

    def finish(self, clock_published: bool) -> list[tuple[_Held, int]]:
        if self.mode is None:
            self.mode = LOG_TIME_SIMULATION if clock_published else LOG_TIME_RECEIVE
        return self._release()

    def _release(self) -> list[tuple[_Held, int]]:
        held, self._held = self._held, []
        if self.mode == LOG_TIME_SIMULATION:
            now = 0 if self.sim_ns is None else self.sim_ns
            return [(h, now) for h in held]
        return [(h, h.receive_ns) for h in held]


def default_topic_filter(topic: str) -> bool:
    """The project's topics: the named ones and anything under /hop or /rover, not hidden ones."""
    if any(part.startswith("_") for part in topic.split("/")):
        return False
    return topic in PROJECT_TOPICS or topic.startswith(PROJECT_NAMESPACES)


class Recorder:
    """A ROS node that records topics to an `McapRecording` as their publishers appear.

    `topics`: the topics to record (None: `default_topic_filter`). Every `discovery_period_s`
    the node looks at the graph and subscribes (raw) to each wanted topic that has a
    publisher, requesting reliable / transient_local only when every publisher offers it
    (rosbag2's rule: it then connects to all publishers and receives latched messages).
    `/clock` is always subscribed for the time base, and written only when wanted.
    """

    def __init__(self, recording: McapRecording, topics: Sequence[str] | None = None, *,
                 node_name: str = "recorder", discovery_period_s: float = 0.5,
                 flush_period_s: float = 0.5, clock_wait_s: float = 0.5) -> None:
        import rclpy
        import rclpy.serialization
        from rosgraph_msgs.msg import Clock

        self._deserialize = rclpy.serialization.deserialize_message
        self._clock_type = Clock
        self.node = rclpy.create_node(node_name)
        self.recording = recording
        self._wanted = set(topics) if topics is not None else None
        self._time = LogTimeBase(clock_wait_ns=int(clock_wait_s * 1e9))
        self._subscriptions: dict[str, object] = {}
        self._recorded: set[str] = set()
        self._skipped: set[str] = set()
        self._definitions: dict[str, str] = {}
        self._warned_late_clock = False
        self._clock_subscribed = False
        self.recording.metadata["recorder"] = f"hop_sim {hop_sim.__version__}"
        self.node.create_timer(discovery_period_s, self._discover)
        self.node.create_timer(flush_period_s, self._flush)
        self._discover()

    def _wants(self, topic: str) -> bool:
        return topic in self._wanted if self._wanted is not None else default_topic_filter(topic)

    def _subscription_qos(self, offers):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        reliable = all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
        latched = all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)

    def _discover(self) -> None:
        for topic, types in self.node.get_topic_names_and_types():
            record = self._wants(topic)
            if topic in self._subscriptions or topic in self._skipped:
                continue
            if not (record or (topic == CLOCK_TOPIC and types[0] == CLOCK_TYPE)):
                continue
            offers = [info.qos_profile for info in self.node.get_publishers_info_by_topic(topic)]
            if offers:
                self._subscribe(topic, types, offers, record)

    def _subscribe(self, topic: str, types: list[str], offers, record: bool) -> None:
        logger = self.node.get_logger()
        type_name = types[0]
        if len(types) > 1:
            logger.warning(f"{topic} has several types {types}; recording {type_name}")
        try:
            msg_class = message_class(type_name)
            if record:
                if type_name not in self._definitions:
                    self._definitions[type_name] = message_definition(type_name)
                self.recording.add_topic(topic, type_name, self._definitions[type_name],
                                         [offered_qos(o) for o in offers])
                self._recorded.add(topic)
        except RecordingError as exc:
            logger.error(f"not recording {topic}: {exc}")
            self._skipped.add(topic)
            return
        qos = self._subscription_qos(offers)
        self._clock_subscribed |= (topic, type_name) == (CLOCK_TOPIC, CLOCK_TYPE)
        callback = self._on_clock if (topic, type_name) == (CLOCK_TOPIC, CLOCK_TYPE) else (
            lambda data, topic=topic: self._write(self._time.stamp(topic, data, time.time_ns())))
        self._subscriptions[topic] = self.node.create_subscription(
            msg_class, topic, callback, qos, raw=True)
        if record:
            logger.info(f"recording {topic} ({type_name}, {qos.reliability.name.lower()}, "
                        f"{qos.durability.name.lower()})")

    def _on_clock(self, data: bytes) -> None:
        receive_ns = time.time_ns()
        stamp = self._deserialize(data, self._clock_type).clock
        if self._time.mode == LOG_TIME_RECEIVE and not self._warned_late_clock:
            self._warned_late_clock = True
            self.node.get_logger().warning(
                "/clock appeared after the file's log time was fixed to receive time; it stays so")
        self._write(self._time.clock(stamp.sec * 10**9 + stamp.nanosec))
        if CLOCK_TOPIC in self._recorded:
            self._write(self._time.stamp(CLOCK_TOPIC, data, receive_ns))

    def _write(self, stamped: list[tuple[_Held, int]]) -> None:
        for held, log_ns in stamped:
            self.recording.write(held.topic, held.data, log_ns, held.receive_ns)

    def _flush(self) -> None:
        self._write(self._time.tick(time.time_ns(), self._clock_subscribed))
        self.recording.flush()

    def close(self) -> None:
        """Write what is held, the metadata and the summary; destroy the node."""
        self._write(self._time.finish(self._clock_subscribed))
        self.recording.metadata["log_time"] = self._time.mode
        self.recording.close()
        self.node.destroy_node()


def _drain(executor, recording: McapRecording, quiet_s: float = 0.5, limit_s: float = 10.0) -> None:
    """Keep taking messages until none has arrived for ``quiet_s`` (at most ``limit_s``);
    ``/clock``, which an idle simulator repeats, does not count as arriving."""
    def backlog_written() -> int:
        return sum(n for topic, n in recording.counts().items() if topic != CLOCK_TOPIC)

    written = backlog_written()
    now = time.monotonic()
    quiet_since, deadline = now, now + limit_s
    while now < deadline and now - quiet_since < quiet_s:
        executor.spin_once(timeout_sec=0.05)
        now = time.monotonic()
        total = backlog_written()
        if total != written:
            written, quiet_since = total, now


def record(out: str | os.PathLike, topics: Sequence[str] | None = None,
           ros_args: Sequence[str] | None = None) -> int:
    """Record until SIGINT / SIGTERM; print one line with what was written. Returns 0.

    Raises RecordingError (before ROS starts) when the file cannot be created.
    """
    from hop_sim.ros.env import default_to_localhost

    recording = McapRecording(out)
    default_to_localhost()
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    recorder = None
    stop = threading.Event()
    try:
        # Our own signal handling, so the context outlives the signal and the messages DDS
        # has already delivered (a burst from a simulator running flat out) still get written.
        rclpy.init(args=list(ros_args) if ros_args is not None else None,
                   signal_handler_options=SignalHandlerOptions.NO)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        recorder = Recorder(recording, topics)
        executor = SingleThreadedExecutor()
        executor.add_node(recorder.node)
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        _drain(executor, recording)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # A second signal (Ctrl-C twice, or a signal sent to the process and to its group)
        # must not cut the summary short; writing it takes milliseconds.
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        if recorder is not None:
            recorder.close()
        else:
            recording.close()
        if rclpy.ok():
            rclpy.shutdown()
    counts = recording.counts()
    print(f"recorded {sum(counts.values())} messages on {len(counts)} topics to {recording.path}",
          flush=True)
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The recorder's command-line options, shared by `hop record` and the `recorder` executable."""
    parser.add_argument("--out", required=True, type=pathlib.Path, metavar="FILE.mcap",
                        help="the MCAP file to write (must not exist)")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help="record only these topics (default: /clock and the /hop and "
                             "/rover topics)")


def main(argv: Sequence[str] | None = None) -> int:
    """The `recorder` executable (`ros2 run hop_sim recorder --out FILE.mcap`)."""
    from rclpy.utilities import remove_ros_args

    args_with_ros = list(sys.argv if argv is None else ["recorder", *argv])
    parser = argparse.ArgumentParser(prog="recorder",
                                     description="Record the stack's topics to MCAP.")
    add_arguments(parser)
    args = parser.parse_args(remove_ros_args(args_with_ros)[1:])
    try:
        return record(args.out, args.topics, ros_args=args_with_ros)
    except RecordingError as exc:
        print(f"recorder: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
