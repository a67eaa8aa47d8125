"""Damaged recordings: flipped bytes in a chunk, message payloads that are not CDR, damaged
record lengths, crafted QoS metadata, truncation anywhere and rates no replay can keep.
Each is one line on stderr and exit code 2, never a traceback; with --skip-damaged the intact
rest is summarised and replayed, and what was skipped is counted.

Files are written here with the project's writer (McapRecording) and damaged byte by byte; the
chunks' places and contents are read back with the mcap library, not the project's reader.
"""

import json
import pathlib
import struct
import subprocess
import zlib

import pytest
from conftest import INSTALL
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from hop_sim import cli
from hop_sim.bag import plot as recording_plot
from hop_sim.bag.errors import ReplayError
from hop_sim.bag.qos import parse_offers
from hop_sim.bag.reader import MAX_CHUNK_BYTES

HOP = INSTALL / "hop_sim" / "lib" / "hop_sim" / "hop"
PEER = pathlib.Path(__file__).parent / "ros" / "peers" / "recording_peer.py"
SPACING_NS = 10_000_000
STATES = 200
# A CDR encapsulation header (little endian) and bytes that no hop_msgs type decodes from.
GARBAGE = bytes([0, 1, 0, 0]) + b"\xff" * 3
CHUNK_HEAD_BYTES = 9 + 8 + 8 + 8 + 4 + 4      # record head, times, size, CRC, compression length


def _write(path: pathlib.Path, *, garbage_states: frozenset[int] = frozenset(),
           garbage_takeoff: bool = False,
           compression: CompressionType = CompressionType.ZSTD) -> None:
    """A latched take-off at log time 0 (GARBAGE with `garbage_takeoff`), then STATES states
    + /clock, state k at k * SPACING_NS with pose.position.x = k (GARBAGE for the k in
    `garbage_states`), in chunks of ~4 KiB."""
    from hop_msgs.msg import RoverState, TakeoffEvent
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from hop_sim.bag.definitions import message_definition
    from hop_sim.bag.qos import offered_qos
    from hop_sim.bag.writer import McapRecording

    stream = offered_qos(QoSProfile(depth=10))
    latched = offered_qos(QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    with McapRecording(path, chunk_size=4096, compression=compression) as recording:
        for topic, type_name, offer in (("/hop/takeoff", "hop_msgs/msg/TakeoffEvent", latched),
                                        ("/clock", "rosgraph_msgs/msg/Clock", stream),
                                        ("/rover/state", "hop_msgs/msg/RoverState", stream)):
            recording.add_topic(topic, type_name, message_definition(type_name), [offer])
        takeoff = serialize_message(TakeoffEvent(hop_id=7, v_h=0.01))
        recording.write("/hop/takeoff", GARBAGE if garbage_takeoff else takeoff, 0, 0)
        for k in range(1, STATES + 1):
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(k * SPACING_NS, 10**9)
            recording.write("/clock", serialize_message(clock), k * SPACING_NS, 0)
            state = RoverState()
            state.header.stamp = clock.clock
            state.pose.position.x = float(k)
            data = GARBAGE if k in garbage_states else serialize_message(state)
            recording.write("/rover/state", data, k * SPACING_NS, 0)
        recording.metadata["log_time"] = "simulation"


def _chunks(path: pathlib.Path) -> list[tuple[int, Chunk, list[Message]]]:
    """(byte offset, chunk, its messages) for each chunk, read with the mcap library."""
    data = path.read_bytes()
    offsets, offset = [], 8
    while offset < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, offset)
        if opcode == 0x06:
            offsets.append(offset)
        offset += 9 + length
    with path.open("rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    return [(o, c, [r for r in breakup_chunk(c) if isinstance(r, Message)])
            for o, c in zip(offsets, chunks, strict=True)]


def _flip(path: pathlib.Path, out: pathlib.Path, at: int, count: int = 16) -> None:
    data = bytearray(path.read_bytes())
    for i in range(at, at + count):
        data[i] ^= 0xFF
    out.write_bytes(bytes(data))


def _hop(capsys, *args) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def _one_line(err: str) -> str:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> pathlib.Path:
    path = tmp_path_factory.mktemp("damaged") / "whole.mcap"
    _write(path)
    return path


def test_flipped_bytes_in_a_chunk_are_one_line_naming_its_offset(recording, tmp_path, capsys):
    offset, chunk, _ = _chunks(recording)[3]
    damaged = tmp_path / "flipped.mcap"
    _flip(recording, damaged, offset + CHUNK_HEAD_BYTES + 4 + 8 + len(chunk.data) // 2)
    prefix = f"hop: {damaged}: the chunk at byte {offset} is damaged ("
    for args, hint in ((["--summary"], "summarises"), (["--summary", "--json"], "summarises"),
                       (["--wait", "0"], "replays")):
        code, out, err = _hop(capsys, "replay", damaged, *args)
        assert (code, out) == (2, "")
        assert _one_line(err).startswith(prefix), err
        assert err.endswith(f"); --skip-damaged {hint} the rest\n"), err
    code, _, err = _hop(capsys, "plot", damaged, "--out", tmp_path / "flipped.png")
    assert code == 2 and _one_line(err).startswith(prefix), err
    assert not (tmp_path / "flipped.png").exists()


def test_an_uncompressed_chunk_with_flipped_records_fails_its_crc(tmp_path, capsys):
    whole, damaged = tmp_path / "plain.mcap", tmp_path / "flipped.mcap"
    _write(whole, compression=CompressionType.NONE)
    offset, chunk, _ = _chunks(whole)[2]
    start = offset + CHUNK_HEAD_BYTES + len(chunk.compression) + 8
    _flip(whole, damaged, start + 100)
    flipped = bytearray(chunk.data)
    for i in range(100, 116):
        flipped[i] ^= 0xFF
    code, _, err = _hop(capsys, "replay", damaged, "--summary")
    assert code == 2
    assert err == (f"hop: {damaged}: the chunk at byte {offset} is damaged (its records' CRC32 is "
                   f"{zlib.crc32(flipped):#010x}, the chunk says {chunk.uncompressed_crc:#010x}); "
                   "--skip-damaged summarises the rest\n")


def test_skip_damaged_summarises_the_intact_rest_and_counts_what_it_skipped(
        recording, tmp_path, capsys):
    chunks = _chunks(recording)
    (first, _, lost1), (second, c2, lost2) = chunks[2], chunks[5]
    damaged = tmp_path / "flipped.mcap"
    _flip(recording, damaged, first + CHUNK_HEAD_BYTES + 4 + 8 + 20)
    _flip(damaged, damaged, second + CHUNK_HEAD_BYTES + 4 + 8 + len(c2.data) - 20)
    code, out, err = _hop(capsys, "replay", damaged, "--summary", "--json", "--skip-damaged")
    assert code == 0
    summary = json.loads(out)
    total = 1 + 2 * STATES
    assert summary["message_count"] == total - len(lost1) - len(lost2)
    assert (summary["start_s"], summary["duration_s"]) == (0.0, STATES * SPACING_NS / 1e9)
    assert summary["closed_cleanly"] and not summary["truncated"]
    assert [(d["offset"], d["kind"], d["messages"]) for d in summary["damaged"]] == [
        (first, "chunk", len(lost1)), (second, "chunk", len(lost2))]
    lost_states = sum(1 for m in lost1 + lost2 if m.channel_id == 3)
    assert summary["topics"]["/rover/state"]["count"] == STATES - lost_states
    assert err == (f"hop: {damaged}: skipped 2 damaged chunks (at bytes {first}, {second}) "
                   f"holding {len(lost1) + len(lost2)} messages\n")
    code, out, err = _hop(capsys, "replay", damaged, "--summary", "--skip-damaged")
    assert code == 0 and f"skipped chunk at byte {first}: " in out
    assert out.startswith(f"{damaged}: {total - len(lost1) - len(lost2)} messages on 3 topics "
                          "over 2.000 s (closed cleanly")


def test_messages_that_do_not_decode_are_one_line_naming_topic_and_log_time(tmp_path, capsys):
    path = tmp_path / "garbage.mcap"
    _write(path, garbage_states=frozenset({5, 120}))
    line = (f"hop: {path}: the /rover/state message at log time 0.050000000 s does not decode "
            "as hop_msgs/msg/RoverState (")
    for args in (["--wait", "0"], ["--json", "--wait", "0"]):
        code, out, err = _hop(capsys, "replay", path, *args)
        assert (code, out) == (2, "")
        assert _one_line(err).startswith(line) and err.endswith("; --skip-damaged replays the rest\n")
    code, _, err = _hop(capsys, "plot", path, "--out", tmp_path / "garbage.png")
    assert code == 2 and _one_line(err).startswith(line), err
    # The summary decodes the events only: it counts the states and says nothing of them.
    code, out, err = _hop(capsys, "replay", path, "--summary", "--json")
    assert (code, err, json.loads(out)["topics"]["/rover/state"]["count"]) == (0, "", STATES)


def test_events_that_do_not_decode_are_one_line_for_the_summary_and_skipped_with_the_flag(
        tmp_path, capsys):
    path = tmp_path / "garbage.mcap"
    _write(path, garbage_takeoff=True)
    code, out, err = _hop(capsys, "replay", path, "--summary")
    assert (code, out) == (2, "")
    assert _one_line(err).startswith(
        f"hop: {path}: the /hop/takeoff message at log time 0.000000000 s does not decode as "
        "hop_msgs/msg/TakeoffEvent ("), err
    code, out, err = _hop(capsys, "replay", path, "--summary", "--json", "--skip-damaged")
    summary = json.loads(out)
    assert code == 0 and summary["undecodable_messages"] == 1 and summary["takeoffs"] == []
    assert summary["topics"]["/hop/takeoff"] == {"type": "hop_msgs/msg/TakeoffEvent",
                                                 "count": 0, "undecodable": 1}
    assert summary["message_count"] == 2 * STATES
    assert err == f"hop: {path}: skipped 1 message that does not decode (1 on /hop/takeoff)\n"


@pytest.mark.ros
def test_skip_damaged_replays_the_intact_rest_and_nothing_else(
        ros_env, processes, python, tmp_path):
    whole, damaged = tmp_path / "whole.mcap", tmp_path / "damaged.mcap"
    _write(whole, garbage_states=frozenset({150}))
    offset, chunk, lost = _chunks(whole)[4]
    _flip(whole, damaged, offset + CHUNK_HEAD_BYTES + 4 + 8 + len(chunk.data) // 2)
    lost_clock = {m.log_time // SPACING_NS for m in lost if m.channel_id == 2}
    lost_states = {m.log_time // SPACING_NS for m in lost if m.channel_id == 3} | {150}
    expected = [float(k) for k in range(1, STATES + 1) if k not in lost_states]
    listener = processes.start([python, str(PEER), "listen", "--count", str(len(expected)),
                                "--timeout", "30"], ros_env)
    assert listener.stdout.readline().strip() == "ready"
    replay = processes.start([str(HOP), "replay", str(damaged), "--rate", "4", "--wait", "15",
                              "--json", "--skip-damaged"], ros_env)
    out, err = replay.communicate(timeout=120)
    assert replay.returncode == 0, err
    assert json.loads(out)["published"] == {"/clock": STATES - len(lost_clock), "/hop/takeoff": 1,
                                            "/rover/state": len(expected)}
    assert err.splitlines() == [
        f"hop: {damaged}: skipped 1 damaged chunk (at byte {offset}) holding {len(lost)} messages "
        "and 1 message that does not decode (1 on /rover/state); replaying the rest"]
    line = next(line for line in listener.stdout if line.startswith("received "))
    got = json.loads(line.removeprefix("received "))
    assert [x for _, x, _ in got["/rover/state"]] == expected


@pytest.mark.parametrize("rate, message", [
    ("inf", "--rate must be a positive number (a finite speed factor), got inf"),
    ("nan", "--rate must be a positive number (a finite speed factor), got nan"),
    ("0", "--rate must be a positive number (a finite speed factor), got 0.0"),
    ("-2", "--rate must be a positive number (a finite speed factor), got -2.0"),
    ("1e-300", "--rate 1e-300: the 2.000 s of {path} would take 2e+300 s, longer than a replay "
               "can wait (9.22e+09 s); give --rate 2.17e-10 or more"),
])
def test_a_rate_must_be_finite_positive_and_keep_the_span_waitable(
        recording, capsys, rate, message):
    for args in (["--wait", "0"], ["--json", "--wait", "0"]):
        code, out, err = _hop(capsys, "replay", recording, "--rate", rate, *args)
        assert (code, out, err) == (2, "", f"hop: {message.format(path=recording)}\n")


def _crafted_qos(path: pathlib.Path, offered_qos_profiles: str) -> None:
    """A file with one RoverState on /rover/state whose channel carries this QoS metadata."""
    from hop_msgs.msg import RoverState
    from rclpy.serialization import serialize_message

    from hop_sim.bag.definitions import message_definition

    with path.open("wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2")
        schema = writer.register_schema("hop_msgs/msg/RoverState", "ros2msg",
                                        message_definition("hop_msgs/msg/RoverState").encode())
        channel = writer.register_channel("/rover/state", "cdr", schema,
                                          {"offered_qos_profiles": offered_qos_profiles})
        writer.add_message(channel, log_time=0, data=serialize_message(RoverState()),
                           publish_time=0)
        writer.finish()


BOMB = "".join(f"- &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]\n" for i in range(1, 12))


@pytest.mark.parametrize("text, problem", [
    ("- &a {reliability: reliable, depth: 10}\n- *a\n", "is not valid YAML (aliases (*name) are not allowed)"),
    ("- &l0 [lol]\n" + BOMB, "is not valid YAML (aliases (*name) are not allowed)"),
    ("- {reliability: [reliable\n", "is not valid YAML (expected ',' or ']', but got '<stream end>')"),
    ("reliability: reliable\n", "is not a list of QoS mappings (got 'reliability: reliable\\n')"),
    ("[" * 1000 + "]" * 1000, "is nested too deeply"),
])
def test_malformed_qos_metadata_is_one_line_naming_the_topic(tmp_path, capsys, text, problem):
    path = tmp_path / "crafted.mcap"
    _crafted_qos(path, text)
    code, out, err = _hop(capsys, "replay", path, "--wait", "0")
    assert (code, out) == (2, "")
    assert err == f"hop: {path}: /rover/state: offered_qos_profiles {problem}\n"
    with pytest.raises(ReplayError, match="^/rover/state: offered_qos_profiles"):
        parse_offers(text, "/rover/state")


def test_well_formed_qos_metadata_still_parses():
    assert parse_offers("") == []
    assert parse_offers("- {reliability: reliable, depth: 10}\n- {durability: 1}\n") == [
        {"reliability": "reliable", "depth": 10}, {"durability": 1}]


def _record_starts(data: bytes) -> list[tuple[int, int]]:
    """(offset, opcode) of every top-level record, from the magic to the footer."""
    starts, offset = [], 8
    while offset < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, offset)
        starts.append((offset, opcode))
        offset += 9 + length
    return starts


def _truncation_note(path: pathlib.Path, size: int, summary: dict) -> str:
    last = ("" if summary["start_s"] is None else
            f", the last at log time {summary['start_s'] + summary['duration_s']:.3f} s")
    return (f"{path} is truncated ({size} bytes end inside a record): "
            f"{summary['message_count']} messages readable{last}")


def test_a_file_cut_anywhere_is_a_partial_summary_or_one_line(recording, tmp_path, capsys):
    """Cuts inside the magic, the header, the first 24 records (chunks, message indexes) at
    three depths each, and the summary section; each summary says truncated and plot reads
    the same states."""
    data = recording.read_bytes()
    records = _record_starts(data)
    summary_start = next(o for o, op in records if op == 0x0F)      # DataEnd
    cuts = {3, 8, 12, 20, 30, len(data) - 1, len(data) - 8, len(data) - 30}
    cuts |= {o + d for o, _ in records[:24] for d in (1, 9, 40)}
    cuts |= set(range(summary_start, len(data), max(1, (len(data) - summary_start) // 8)))
    assert len(cuts) >= 40
    cut, figure = tmp_path / "cut.mcap", tmp_path / "cut.png"
    for n, size in enumerate(sorted(cuts)):
        cut.write_bytes(data[:size])
        code, out, err = _hop(capsys, "replay", cut, "--summary", "--json")
        if size < 8:
            assert (code, out) == (2, "")
            assert err == f"hop: {cut}: truncated inside the MCAP magic bytes ({size} bytes), no records\n"
            continue
        summary = json.loads(out)
        assert code == 2 and summary["truncated"] and not summary["closed_cleanly"], size
        assert err == f"hop: {_truncation_note(cut, size, summary)}\n"
        try:
            states = len(recording_plot.read(cut).t)
        except ReplayError as exc:
            assert str(exc) == f"{cut}: no /rover/state messages to plot"
            states = 0
        assert states == summary["topics"].get("/rover/state", {"count": 0})["count"], size
        if n % 12 == 0:
            code, out, err = _hop(capsys, "plot", cut, "--out", figure)
            assert (code, out) == (0, f"plot: {figure}\n") if states else (
                (code, err) == (2, f"hop: {cut}: no /rover/state messages to plot\n"))


def _set_length(data: bytes, offset: int, length: int) -> bytes:
    return data[:offset + 1] + struct.pack("<Q", length) + data[offset + 9:]


def test_a_huge_record_length_is_damage_in_a_closed_file_and_truncation_in_a_cut_one(
        recording, tmp_path, capsys):
    data = recording.read_bytes()
    chunks = _chunks(recording)
    offset, _, lost = chunks[3]
    damaged = tmp_path / "length.mcap"
    damaged.write_bytes(_set_length(data, offset, 2**63))
    code, _, err = _hop(capsys, "replay", damaged, "--summary")
    assert code == 2
    assert err == (f"hop: {damaged}: the chunk at byte {offset} is damaged (it declares {2**63} "
                   "bytes, past the end of the file); --skip-damaged summarises the rest\n")
    code, out, err = _hop(capsys, "replay", damaged, "--summary", "--json", "--skip-damaged")
    summary = json.loads(out)
    # Reading goes on at the next chunk of the summary's chunk index.
    assert code == 0 and summary["message_count"] == 1 + 2 * STATES - len(lost)
    assert err == (f"hop: {damaged}: skipped 1 damaged chunk (at byte {offset}) holding an "
                   "unknown number of messages\n")
    cut = tmp_path / "length_cut.mcap"
    cut.write_bytes(_set_length(data, offset, 2**40)[:len(data) // 2])
    code, out, err = _hop(capsys, "replay", cut, "--summary", "--json")
    summary = json.loads(out)
    assert code == 2 and summary["truncated"]
    assert summary["message_count"] == sum(len(m) for _, _, m in chunks[:3])


@pytest.mark.parametrize("opcode, kind, reason", [
    (0x55, "chunk", "reading the file in order does not reach it (the summary's chunk index "
                    "lists it)"),
    (0x0F, "data end", "the footer puts the end of the data section elsewhere"),
])
def test_a_chunk_whose_opcode_is_damaged_is_found_through_the_chunk_index(
        recording, tmp_path, capsys, opcode, kind, reason):
    data = recording.read_bytes()
    chunks = _chunks(recording)
    offset, _, lost = chunks[4]
    damaged = tmp_path / "opcode.mcap"
    damaged.write_bytes(data[:offset] + bytes([opcode]) + data[offset + 1:])
    code, _, err = _hop(capsys, "replay", damaged, "--summary")
    assert code == 2
    assert err == (f"hop: {damaged}: the {kind} at byte {offset} is damaged ({reason}); "
                   "--skip-damaged summarises the rest\n")
    code, out, err = _hop(capsys, "replay", damaged, "--summary", "--json", "--skip-damaged")
    summary = json.loads(out)
    assert code == 0 and summary["message_count"] == 1 + 2 * STATES - len(lost)
    assert summary["closed_cleanly"] and [d["offset"] for d in summary["damaged"]] == [offset]


def _chunk_with(chunk: Chunk, *, size: int, data: bytes) -> bytes:
    name = chunk.compression.encode()
    body = (struct.pack("<QQQII", chunk.message_start_time, chunk.message_end_time, size,
                        chunk.uncompressed_crc, len(name)) + name + struct.pack("<Q", len(data))
            + data)
    return struct.pack("<BQ", 0x06, len(body)) + body


@pytest.mark.parametrize("kind", ["declared", "zstd frame", "compression"])
def test_a_chunk_that_declares_a_huge_size_is_refused_without_allocating_it(
        recording, tmp_path, capsys, kind):
    import zstandard

    data = recording.read_bytes()
    offset, chunk, _ = _chunks(recording)[1]
    end = offset + 9 + struct.unpack_from("<Q", data, offset + 1)[0]
    records = zstandard.decompress(chunk.data)
    if kind == "declared":
        replaced, reason = _chunk_with(chunk, size=2**62, data=chunk.data), (
            f"it declares {2**62} bytes of records, more than the {MAX_CHUNK_BYTES} a chunk may hold")
    elif kind == "zstd frame":
        # A frame without a content size (so a window descriptor follows the frame header
        # descriptor), given an 8-byte one: descriptor bits 7-6 = 3.
        plain = zstandard.ZstdCompressor(write_content_size=False).compress(records)
        frame = plain[:4] + bytes([plain[4] | 0xC0]) + plain[5:6] + struct.pack("<Q", 2**50) + plain[6:]
        assert zstandard.frame_content_size(frame) == 2**50
        replaced, reason = _chunk_with(chunk, size=len(records), data=frame), (
            f"its zstd frame holds {2**50} bytes, the chunk declares {len(records)}")
    else:
        body = bytearray(data[offset:end])
        body[9 + 28 + 4:9 + 28 + 8] = b"zzzz"
        replaced, reason = bytes(body), "compression 'zzzz' is none of zstd, lz4 or none"
    damaged = tmp_path / "huge.mcap"
    damaged.write_bytes(data[:offset] + replaced + data[end:])
    code, _, err = _hop(capsys, "replay", damaged, "--summary")
    assert code == 2
    assert err == (f"hop: {damaged}: the chunk at byte {offset} is damaged ({reason}); "
                   "--skip-damaged summarises the rest\n")


@pytest.mark.parametrize("content, message", [
    (b"", "{path}: empty file, not an MCAP recording"),
    (b"\x89MCA", "{path}: truncated inside the MCAP magic bytes (4 bytes), no records"),
    (b"PK\x03\x04 a zip archive, not a recording", "{path}: not an MCAP file (bad magic bytes)"),
    (None, "{path}: Is a directory"),
])
def test_files_that_are_no_recording_are_one_line_for_summary_replay_and_plot(
        tmp_path, capsys, content, message):
    path = tmp_path / "input.mcap"
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    for args in (["replay", path, "--summary"], ["replay", path, "--wait", "0"],
                 ["plot", path, "--out", tmp_path / "input.png"]):
        code, out, err = _hop(capsys, *args)
        assert (code, out, err) == (2, "", f"hop: {message.format(path=path)}\n")


def test_the_hop_command_itself_prints_one_line_for_a_damaged_file(recording, tmp_path):
    offset, chunk, _ = _chunks(recording)[3]
    damaged = tmp_path / "flipped.mcap"
    _flip(recording, damaged, offset + CHUNK_HEAD_BYTES + 4 + 8 + len(chunk.data) // 2)
    result = subprocess.run([str(HOP), "replay", str(damaged), "--summary"], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2 and result.stdout == ""
    assert _one_line(result.stderr).startswith(f"hop: {damaged}: the chunk at byte {offset} ")
