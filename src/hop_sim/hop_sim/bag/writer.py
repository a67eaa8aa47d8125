"""Writing MCAP recordings of the stack's ROS 2 topics (SPEC §7), readable by standard tools.

The file follows the MCAP `ros2` profile as rosbag2 writes it: one schema per message type,
named `pkg/msg/Type`, encoding `ros2msg` (`definitions.message_definition`); one channel per
topic, message encoding `cdr`, with the publishers' QoS in the `offered_qos_profiles` channel
metadata (rosbag2's YAML, `qos`); messages are the serialized CDR bytes exactly as received.
Unlike rosbag2, whose default is uncompressed, chunks are zstd-compressed.

Times, in nanoseconds:
- log_time is simulation time: the latest `/clock` value when the message arrived, so a
  replay that publishes the recorded `/clock` reproduces the run's timeline. Messages that
  arrive before any `/clock` (latched events from before the recorder started) are held up
  to `clock_wait_s` and take the first `/clock` value; when none comes, they take 0, as ROS
  time reads 0 under use_sim_time before the first `/clock`. Only when no node publishes
  `/clock` does the file use the receive time (wall clock, Unix epoch) instead. One file
  never mixes the two (`LogTimeBase`); the choice is in the `hop_recording` metadata record
  (`log_time`: `simulation` or `receive`).
- publish_time is the receive time (wall clock, Unix epoch): when the recorder got the
  message, which keeps the real pacing of a run visible next to its simulation time.

Crash safety: `McapRecording.flush` closes the current chunk, and after each flush the file on
disk ends with a provisional DataEnd + Footer (no summary section), so it is a valid MCAP that
rosbags, mcap and mcap-ros2-support read without repair. `close` writes the full summary
(statistics, chunk and message indexes).
"""

import os
import pathlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from mcap.data_stream import RecordBuilder
from mcap.records import DataEnd, Footer
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import MCAP0_MAGIC, CompressionType, Writer

import hop_sim
from hop_sim.bag.errors import RecordingError
from hop_sim.bag.qos import qos_profiles_yaml

LOG_TIME_SIMULATION = "simulation"
LOG_TIME_RECEIVE = "receive"
METADATA_NAME = "hop_recording"

# Small enough that a burst of large messages (terrain markers) is written in pieces, large
# enough that a flush period of 50 Hz state still compresses as one chunk.
CHUNK_SIZE_BYTES = 256 * 1024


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
class Held:
    """One received message waiting for its log time: topic, CDR bytes, receive time (ns)."""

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
    _held: list[Held] = field(default_factory=list, init=False, repr=False)

    def clock(self, sim_ns: int) -> list[tuple[Held, int]]:
        self.sim_ns = sim_ns
        if self.mode is None:
            self.mode = LOG_TIME_SIMULATION
        return self._release()

    def stamp(self, topic: str, data: bytes, receive_ns: int) -> list[tuple[Held, int]]:
        self._held.append(Held(topic, data, receive_ns))
        return self._release() if self.mode is not None else []

    def tick(self, now_ns: int, clock_published: bool) -> list[tuple[Held, int]]:
        waited_ns = now_ns - self._held[0].receive_ns if self._held else -1
        if self.mode is None and waited_ns >= self.clock_wait_ns:
            return self.finish(clock_published)
        return self._release() if self.mode is not None else []

    def finish(self, clock_published: bool) -> list[tuple[Held, int]]:
        if self.mode is None:
            self.mode = LOG_TIME_SIMULATION if clock_published else LOG_TIME_RECEIVE
        return self._release()

    def _release(self) -> list[tuple[Held, int]]:
        held, self._held = self._held, []
        if self.mode == LOG_TIME_SIMULATION:
            now = 0 if self.sim_ns is None else self.sim_ns
            return [(h, now) for h in held]
        return [(h, h.receive_ns) for h in held]
