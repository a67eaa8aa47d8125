"""MCAP recording and replay: real DDS between separate processes, files read back with the
standard readers (rosbags and mcap-ros2-support), not the project's own.

The peer (tests/ros/peers/recording_peer.py) streams RoverState + /clock at 50 Hz with simulation
time k * 20 ms and pose.position.x = k, after a latched TakeoffEvent.
"""

import json
import math
import os
import pathlib
import queue
import shutil
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
import yaml
from conftest import INSTALL
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

PEER = pathlib.Path(__file__).parent / "peers" / "recording_peer.py"
RECORDER = INSTALL / "hop_sim" / "lib" / "hop_sim" / "recorder"
HOP = INSTALL / "hop_sim" / "lib" / "hop_sim" / "hop"

STATE_RATE_HZ = 50.0
PERIOD_NS = 20_000_000
TAKEOFF_V_H = 0.0140625
TAKEOFF_THETA_H = math.atan2(1.0, 0.75)
TOUCHDOWN_DISTANCE = 1.875
# The recorder's promise after SIGKILL: everything but the last second; asserted with margin.
SIGKILL_LOSS_BOUND_S = 1.5
# How far the recorder's log time (latest /clock processed) may run ahead of a state's stamp.
LOG_TIME_LAG_BOUND_NS = 10 * PERIOD_NS
# Replay timing: each message within this of its schedule (from the messages' median offset).
REPLAY_TIMING_TOLERANCE_S = 0.030


class Lines:
    """The stdout lines of a process, readable with a timeout."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc = proc
        self._lines: queue.Queue = queue.Queue()
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            self._lines.put(line.rstrip("\n"))
        self._lines.put(None)

    def expect(self, prefix: str, timeout: float = 60.0) -> str:
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = self._lines.get(timeout=left)
            except queue.Empty:
                break
            if line is None:
                pytest.fail(f"process ended before printing {prefix!r}: {self.proc.stderr.read()}")
            if line.startswith(prefix):
                return line[len(prefix):].strip()
        pytest.fail(f"no {prefix!r} line within {timeout} s")


def _rosbags_messages(path: pathlib.Path) -> dict[str, list[tuple[int, object]]]:
    """(log time, message) per topic, decoded by rosbags from the schemas in the file."""
    found: dict[str, list] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for connection in reader.connections:
            found.setdefault(connection.topic, [])
        for connection, log_ns, raw in reader.messages():
            found[connection.topic].append((log_ns, reader.deserialize(raw, connection.msgtype)))
    return found


def _mcap_ros2_messages(path: pathlib.Path) -> dict[str, list[object]]:
    found: dict[str, list] = {}
    with path.open("rb") as f:
        for _, channel, _, decoded in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            found.setdefault(channel.topic, []).append(decoded)
    return found


def _stamp_ns(header) -> int:
    return header.stamp.sec * 10**9 + header.stamp.nanosec


def _start_recorder(processes, ros_env, out: pathlib.Path, *extra: str, via_hop: bool = False):
    args = [str(HOP), "record"] if via_hop else [str(RECORDER)]
    return processes.start([*args, "--out", str(out), *extra], ros_env)


def _stop(proc: subprocess.Popen, sig: signal.Signals) -> str:
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    return out


@pytest.mark.ros
def test_sigint_leaves_a_complete_file_that_standard_readers_read_in_full(
        ros_env, processes, python, tmp_path):
    out = tmp_path / "run.mcap"
    recorder = _start_recorder(processes, ros_env, out)
    publisher = Lines(processes.start([python, str(PEER), "publish", "--count", "100"], ros_env))
    sent = json.loads(publisher.expect("done"))
    time.sleep(0.5)
    assert _stop(recorder, signal.SIGINT).strip().endswith(f"messages on 7 topics to {out}")
    # The recorder draws the scene: a trail segment per state that moved, the wheels once (the
    # take-off brakes the default pair, y), no contacts.
    recorded = {**sent, "/rover/trail": 99, "/rover/wheels": 1, "/rover/contact_markers": 0}

    bag = _rosbags_messages(out)
    assert {topic: len(msgs) for topic, msgs in bag.items()} == recorded
    states = bag["/rover/state"]
    assert [m.pose.position.x for _, m in states] == [float(k) for k in range(1, 101)]
    assert [_stamp_ns(m.header) for _, m in states] == [k * PERIOD_NS for k in range(1, 101)]
    # log time is simulation time: the latest /clock the recorder had processed, from the tick
    # before this state's to a few ticks after (the executor may serve /clock first).
    log_lag_ns = [log_ns - _stamp_ns(m.header) for log_ns, m in states]
    assert -PERIOD_NS <= min(log_lag_ns) and max(log_lag_ns) <= LOG_TIME_LAG_BOUND_NS, log_lag_ns
    assert [log_ns for log_ns, _ in states] == sorted(log_ns for log_ns, _ in states)
    trail = bag["/rover/trail"]
    assert [log_ns for log_ns, _ in trail] == [log_ns for log_ns, _ in states[1:]]
    assert [(m.points[0].x, m.points[1].x) for _, m in trail] == [(float(k), float(k + 1)) for k in range(1, 100)]
    (_, wheels), = bag["/rover/wheels"]
    assert len(wheels.markers) == 6
    (_, takeoff), = bag["/hop/takeoff"]
    assert (takeoff.hop_id, takeoff.v_h, takeoff.theta_h) == (7, TAKEOFF_V_H, TAKEOFF_THETA_H)
    assert takeoff.command.wheel_pair == "y" and takeoff.command.beta == 104.72
    assert bag["/hop/touchdown"][0][1].distance == TOUCHDOWN_DISTANCE

    decoded = _mcap_ros2_messages(out)
    assert {topic: len(msgs) for topic, msgs in decoded.items()} == {t: n for t, n in recorded.items() if n}
    assert [m.pose.position.x for m in decoded["/rover/state"]] == [float(k) for k in range(1, 101)]
    assert decoded["/hop/takeoff"][0].v_h == TAKEOFF_V_H

    with out.open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert summary.statistics.message_count == sum(recorded.values())
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    assert (sum(c.compressed_size for c in summary.chunk_indexes)
            < 0.5 * sum(c.uncompressed_size for c in summary.chunk_indexes))
    schemas = {s.name: s for s in summary.schemas.values()}
    assert {s.encoding for s in schemas.values()} == {"ros2msg"}
    takeoff_text = schemas["hop_msgs/msg/TakeoffEvent"].data.decode()
    blocks = [line for line in takeoff_text.splitlines() if line.startswith("MSG: ")]
    assert sorted(blocks) == ["MSG: builtin_interfaces/Time", "MSG: geometry_msgs/Point",
                              "MSG: geometry_msgs/Vector3", "MSG: hop_msgs/BrakeCommand",
                              "MSG: std_msgs/Header"]
    assert takeoff_text.count("=" * 80 + "\n") == len(blocks)
    qos = {c.topic: yaml.safe_load(c.metadata["offered_qos_profiles"])
           for c in summary.channels.values()}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert [(q["reliability"], q["durability"]) for q in qos["/hop/takeoff"]] == [
        ("reliable", "transient_local")]
    assert [(q["reliability"], q["durability"]) for q in qos["/rover/state"]] == [
        ("reliable", "volatile")]
    assert metadata["hop_recording"]["log_time"] == "simulation"

    listed = subprocess.run([str(HOP), "replay", str(out), "--summary", "--json"], env=ros_env,
                            capture_output=True, text=True, timeout=60)
    assert listed.returncode == 0, listed.stderr
    summary_json = json.loads(listed.stdout)
    assert summary_json["closed_cleanly"] and not summary_json["truncated"]
    assert {t: v["count"] for t, v in summary_json["topics"].items()} == {t: n for t, n in recorded.items() if n}
    assert summary_json["duration_s"] == pytest.approx(2.0, abs=0.05)
    (hop,) = summary_json["takeoffs"]
    assert (hop["hop_id"], hop["v_h_m_s"], hop["theta_h_rad"]) == (7, TAKEOFF_V_H, TAKEOFF_THETA_H)
    (landing,) = summary_json["landings"]
    assert (landing["kind"], landing["distance_m"]) == ("touchdown", TOUCHDOWN_DISTANCE)


@pytest.mark.ros
def test_sigkill_loses_at_most_the_last_second_for_rosbags_and_mcap(
        ros_env, processes, python, tmp_path):
    out = tmp_path / "killed.mcap"
    recorder = _start_recorder(processes, ros_env, out, via_hop=True)
    publisher = processes.start([python, str(PEER), "publish"], ros_env)
    lines = Lines(publisher)
    lines.expect("streaming")
    time.sleep(3.0)
    os.killpg(recorder.pid, signal.SIGKILL)
    recorder.wait(timeout=10)
    publisher.send_signal(signal.SIGINT)
    sent = json.loads(lines.expect("final"))["/rover/state"]

    states = _rosbags_messages(out)["/rover/state"]
    recovered = len(states)
    assert sent - STATE_RATE_HZ * SIGKILL_LOSS_BOUND_S <= recovered <= sent, (sent, recovered)
    assert [m.pose.position.x for _, m in states] == [float(k) for k in range(1, recovered + 1)]
    assert len(_rosbags_messages(out)["/hop/takeoff"]) == 1
    assert len(_mcap_ros2_messages(out)["/rover/state"]) == recovered


@pytest.mark.ros
def test_recorder_started_after_the_takeoff_still_records_it_and_stops_on_sigterm(
        ros_env, processes, python, tmp_path):
    out = tmp_path / "late.mcap"
    publisher = Lines(processes.start([python, str(PEER), "publish", "--count", "25"], ros_env))
    publisher.expect("ready")
    time.sleep(1.0)
    topics = ["/hop/takeoff", "/hop/touchdown", "/rover/state"]
    recorder = _start_recorder(processes, ros_env, out, "--topics", *topics, via_hop=True)
    sent = json.loads(publisher.expect("done"))
    time.sleep(0.5)
    _stop(recorder, signal.SIGTERM)

    bag = _rosbags_messages(out)
    assert sorted(bag) == sorted(topics)
    assert {t: len(m) for t, m in bag.items()} == {t: sent[t] for t in topics}
    (_, takeoff), = bag["/hop/takeoff"]
    assert takeoff.v_h == TAKEOFF_V_H
    with out.open("rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == 25 + 2


def _write_replay_fixture(path: pathlib.Path, count: int, spacing_ns: int,
                          chunk_size: int = 256 * 1024) -> None:
    """A recording written by the project's MCAP writer: a latched take-off at log time 0,
    then `count` states + /clock at `spacing_ns` of simulation time."""
    from hop_msgs.msg import RoverState, TakeoffEvent
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from hop_sim.bag.definitions import message_definition
    from hop_sim.bag.qos import offered_qos
    from hop_sim.bag.writer import McapRecording

    latched = offered_qos(QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                     durability=DurabilityPolicy.TRANSIENT_LOCAL))
    stream = offered_qos(QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    with McapRecording(path, chunk_size=chunk_size) as recording:
        for topic, type_name, offer in (("/hop/takeoff", "hop_msgs/msg/TakeoffEvent", latched),
                                        ("/clock", "rosgraph_msgs/msg/Clock", stream),
                                        ("/rover/state", "hop_msgs/msg/RoverState", stream)):
            recording.add_topic(topic, type_name, message_definition(type_name), [offer])
        recording.write("/hop/takeoff", serialize_message(TakeoffEvent(
            hop_id=7, v_h=TAKEOFF_V_H, theta_h=TAKEOFF_THETA_H)), 0, 0)
        for k in range(1, count + 1):
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(k * spacing_ns, 10**9)
            recording.write("/clock", serialize_message(clock), k * spacing_ns, 0)
            state = RoverState()
            state.header.stamp = clock.clock
            state.pose.position.x = float(k)
            recording.write("/rover/state", serialize_message(state), k * spacing_ns, 0)


@pytest.mark.ros
def test_replay_republishes_contents_with_the_recorded_spacing_over_rate(
        ros_env, processes, python, tmp_path):
    count, spacing_ns, rate = 40, 50_000_000, 2.0
    path = tmp_path / "fixture.mcap"
    _write_replay_fixture(path, count, spacing_ns)
    listener = Lines(processes.start([python, str(PEER), "listen", "--count", str(count)],
                                     ros_env))
    listener.expect("ready")
    replay = processes.start([str(HOP), "replay", str(path), "--rate", str(rate), "--wait", "15",
                              "--json"], ros_env)
    out, err = replay.communicate(timeout=60)
    assert replay.returncode == 0, err
    assert json.loads(out)["published"] == {"/clock": count, "/hop/takeoff": 1,
                                            "/rover/state": count}
    got = json.loads(listener.expect("received"))

    assert [x for _, x, _ in got["/rover/state"]] == [float(k) for k in range(1, count + 1)]
    assert [s for _, _, s in got["/rover/state"]] == [k * spacing_ns for k in range(1, count + 1)]
    assert got["/clock"] == [k * spacing_ns for k in range(1, count + 1)]
    assert got["/hop/takeoff"] == [[7, TAKEOFF_V_H, TAKEOFF_THETA_H, ""]]
    # Each arrival against its schedule, from a common offset: the median one, not the first
    # message's, whose own delivery delay (the first after matching) would shift all the rest.
    offsets = [arrived - k * spacing_ns / 1e9 / rate for k, (arrived, _, _) in enumerate(got["/rover/state"])]
    common = float(np.median(offsets))
    lateness = [x - common for x in offsets]
    assert max(abs(x) for x in lateness) <= REPLAY_TIMING_TOLERANCE_S, lateness


def test_schema_text_lists_every_dependency_once_and_both_standard_parsers_accept_it():
    from mcap_ros2._dynamic import generate_dynamic
    from rosbags.typesys import get_types_from_msg

    from hop_sim.bag.definitions import SEPARATOR, message_definition

    text = message_definition("hop_msgs/msg/ContactArray")
    root, *blocks = text.split(SEPARATOR + "\n")
    assert root == (INSTALL / "hop_msgs" / "share" / "hop_msgs" / "msg" /
                    "ContactArray.msg").read_text().rstrip("\n") + "\n"
    names = [block.splitlines()[0] for block in blocks]
    assert names == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time",
                     "MSG: hop_msgs/ContactElement", "MSG: geometry_msgs/Point",
                     "MSG: geometry_msgs/Vector3"]
    for type_name in ("hop_msgs/msg/RoverState", "hop_msgs/msg/ContactArray",
                      "hop_msgs/msg/TakeoffEvent", "hop_msgs/msg/TouchdownEvent",
                      "nav_msgs/msg/Odometry", "visualization_msgs/msg/MarkerArray",
                      "rosgraph_msgs/msg/Clock"):
        definition = message_definition(type_name)
        assert type_name in generate_dynamic(type_name, definition)
        assert type_name in get_types_from_msg(definition, type_name)


def test_dependencies_skip_primitives_arrays_bounded_strings_and_constants():
    from hop_sim.bag.definitions import message_dependencies

    text = """# a comment naming geometry_msgs/Point
uint8 MODE_A=1        # constant
string<=8 label       # bounded string
string[<=3] names
Header header
geometry_msgs/Point[] points
geometry_msgs/msg/Vector3[4] arrows
BrakeCommand command  # same package, no prefix
float64 gain 0.5      # default value
geometry_msgs/Point origin
"""
    assert message_dependencies("hop_msgs", text) == [
        "std_msgs/Header", "geometry_msgs/Point", "geometry_msgs/Vector3", "hop_msgs/BrakeCommand"]


def test_log_time_is_simulation_time_when_clock_is_published_and_receive_time_without():
    from hop_sim.bag.writer import LogTimeBase

    with_clock = LogTimeBase(clock_wait_ns=500)
    assert with_clock.stamp("/hop/takeoff", b"a", receive_ns=10_000) == []
    released = with_clock.clock(sim_ns=7)
    assert [(h.topic, log) for h, log in released] == [("/hop/takeoff", 7)]
    assert [log for _, log in with_clock.stamp("/rover/state", b"b", receive_ns=10_100)] == [7]
    assert with_clock.mode == "simulation"

    silent_clock = LogTimeBase(clock_wait_ns=500)
    silent_clock.stamp("/rover/state", b"a", receive_ns=10_000)
    assert silent_clock.tick(now_ns=10_400, clock_published=True) == []
    assert [log for _, log in silent_clock.tick(now_ns=10_500, clock_published=True)] == [0]
    silent_clock.clock(sim_ns=3)
    assert [log for _, log in silent_clock.stamp("/rover/state", b"b", receive_ns=11_000)] == [3]

    without = LogTimeBase(clock_wait_ns=500)
    without.stamp("/rover/state", b"a", receive_ns=10_000)
    assert [log for _, log in without.tick(now_ns=10_500, clock_published=False)] == [10_000]
    without.clock(sim_ns=3)
    assert [log for _, log in without.stamp("/rover/state", b"b", receive_ns=11_000)] == [11_000]
    assert without.mode == "receive"


def test_a_copy_taken_after_a_flush_is_a_valid_mcap_holding_every_flushed_message(tmp_path):
    from hop_msgs.msg import TakeoffEvent
    from rclpy.serialization import serialize_message

    from hop_sim.bag.definitions import message_definition
    from hop_sim.bag.writer import McapRecording

    path, snapshot = tmp_path / "live.mcap", tmp_path / "snapshot.mcap"
    with McapRecording(path) as recording:
        recording.add_topic("/hop/takeoff", "hop_msgs/msg/TakeoffEvent",
                            message_definition("hop_msgs/msg/TakeoffEvent"), [])
        for k in range(3):
            recording.write("/hop/takeoff", serialize_message(TakeoffEvent(hop_id=k)), k, k)
        recording.flush()
        recording.write("/hop/takeoff", serialize_message(TakeoffEvent(hop_id=3)), 3, 3)
        shutil.copy(path, snapshot)
    assert [m.hop_id for _, m in _rosbags_messages(snapshot)["/hop/takeoff"]] == [0, 1, 2]
    assert [m.hop_id for m in _mcap_ros2_messages(snapshot)["/hop/takeoff"]] == [0, 1, 2]
    assert [m.hop_id for _, m in _rosbags_messages(path)["/hop/takeoff"]] == [0, 1, 2, 3]


def test_replay_qos_follows_the_recorded_offers_in_both_rosbag2_spellings():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from hop_sim.ros.replayer import replay_qos

    latched = replay_qos("- {history: unknown, depth: 0, reliability: reliable, "
                         "durability: transient_local}\n")
    assert (latched.reliability, latched.durability, latched.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 10)
    mixed = replay_qos("- {history: 1, depth: 50, reliability: 2, durability: 1}\n"
                       "- {history: 1, depth: 5, reliability: 1, durability: 2}\n")
    assert (mixed.reliability, mixed.durability, mixed.depth) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, 50)
    assert replay_qos("").durability == DurabilityPolicy.VOLATILE


def _hop(ros_env, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(HOP), *args], env=ros_env, capture_output=True, text=True,
                          timeout=60)


@pytest.mark.parametrize("content, expected", [
    (None, "no such file"),
    (b"", "empty file"),
    (b"rosbag2 metadata, not an MCAP file\n", "not an MCAP file"),
])
def test_replay_rejects_bad_files_with_one_line_and_exit_code_2(ros_env, tmp_path, content,
                                                               expected):
    path = tmp_path / "input.mcap"
    if content is not None:
        path.write_bytes(content)
    for args in (["--summary"], []):
        result = _hop(ros_env, "replay", str(path), *args)
        assert result.returncode == 2
        assert result.stderr.count("\n") == 1 and expected in result.stderr, result.stderr


def test_truncated_recording_is_summarised_as_far_as_readable_then_exit_code_2(ros_env, tmp_path):
    whole, cut = tmp_path / "whole.mcap", tmp_path / "cut.mcap"
    _write_replay_fixture(whole, count=400, spacing_ns=10_000_000, chunk_size=4096)
    data = whole.read_bytes()
    cut.write_bytes(data[:len(data) * 2 // 3])
    result = _hop(ros_env, "replay", str(cut), "--summary", "--json")
    assert result.returncode == 2
    summary = json.loads(result.stdout)
    assert summary["truncated"] and summary["takeoffs"][0]["v_h_m_s"] == TAKEOFF_V_H
    assert 0 < summary["topics"]["/rover/state"]["count"] < 400
    assert result.stderr == (f"hop: {cut} is truncated ({len(data) * 2 // 3} bytes end inside a "
                             f"record): {summary['message_count']} messages readable, the last "
                             f"at log time {summary['start_s'] + summary['duration_s']:.3f} s\n")


def test_record_refuses_an_existing_file_with_one_line_and_exit_code_2(ros_env, tmp_path):
    existing = tmp_path / "run.mcap"
    existing.write_bytes(b"keep me")
    result = _hop(ros_env, "record", "--out", str(existing))
    assert result.returncode == 2
    assert result.stderr == f"hop: {existing} exists; choose a new file name\n"
    assert existing.read_bytes() == b"keep me"


def test_replay_rejects_a_rate_that_is_not_positive(ros_env, tmp_path):
    path = tmp_path / "fixture.mcap"
    _write_replay_fixture(path, count=2, spacing_ns=10_000_000)
    result = _hop(ros_env, "replay", str(path), "--rate", "0")
    assert result.returncode == 2 and "--rate must be a positive number" in result.stderr


def test_the_mcap_layer_and_the_hop_parser_load_without_rclpy(python):
    code = ("import sys, hop_sim.bag.definitions, hop_sim.bag.qos, hop_sim.bag.reader, "
            "hop_sim.bag.writer, hop_sim.cli; hop_sim.cli.build_parser(); "
            "assert 'rclpy' not in sys.modules, 'rclpy loaded'")
    result = subprocess.run([python, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
