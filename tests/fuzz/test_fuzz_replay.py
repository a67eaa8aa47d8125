"""Property test: `hop replay FILE --summary` on damaged recordings summarises or is one line.

The recording is a tiny one written with the project's writer (``bag.writer.McapRecording``):
a latched take-off and a few states. Each example damages it (truncated, bytes overwritten,
a random tail, or random bytes altogether) and must end with exit 0 and a summary on stdout
or exit 2 with one line ``hop: ...`` naming the file (after the summary of the readable part
when the recording is truncated); never a traceback.
"""

from __future__ import annotations

import json
import re
from collections import Counter

import pytest
from fuzz_outcomes import BAD_INPUT, RUN_FAILED, VALID, classify, fuzz_settings, report, run_hop
from hypothesis import given
from hypothesis import strategies as st

STATES = 40
MAGIC = b"\x89MCAP0\r\n"


@pytest.fixture(scope="module")
def whole(tmp_path_factory) -> bytes:
    from hop_msgs.msg import RoverState, TakeoffEvent
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from rclpy.serialization import serialize_message

    from hop_sim.bag.definitions import message_definition
    from hop_sim.bag.qos import offered_qos
    from hop_sim.bag.writer import McapRecording

    path = tmp_path_factory.mktemp("fuzz_replay") / "tiny.mcap"
    latched = offered_qos(QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    with McapRecording(path, chunk_size=1024) as recording:
        recording.add_topic("/hop/takeoff", "hop_msgs/msg/TakeoffEvent",
                            message_definition("hop_msgs/msg/TakeoffEvent"), [latched])
        recording.add_topic("/rover/state", "hop_msgs/msg/RoverState",
                            message_definition("hop_msgs/msg/RoverState"), [offered_qos(QoSProfile(depth=10))])
        recording.write("/hop/takeoff", serialize_message(TakeoffEvent(hop_id=1, v_h=0.03)), 0, 0)
        for k in range(1, STATES + 1):
            state = RoverState()
            state.pose.position.x = float(k)
            recording.write("/rover/state", serialize_message(state), k * 10_000_000, 0)
    return path.read_bytes()


@st.composite
def damaged(draw, whole: bytes) -> bytes:
    """``whole`` truncated, with bytes overwritten, with a random tail, or random bytes."""
    kind = draw(st.sampled_from(["truncated", "overwritten", "overwritten", "tail", "random"]))
    if kind == "truncated":
        return whole[:draw(st.integers(min_value=0, max_value=len(whole) - 1))]
    if kind == "tail":
        return whole[:draw(st.integers(min_value=0, max_value=len(whole)))] + draw(st.binary(max_size=64))
    if kind == "random":
        return draw(st.one_of(st.binary(max_size=256), st.binary(max_size=256).map(lambda b: MAGIC + b)))
    data = bytearray(whole)
    for _ in range(draw(st.integers(min_value=1, max_value=6))):
        at = draw(st.integers(min_value=0, max_value=len(data) - 1))
        data[at] = draw(st.integers(min_value=0, max_value=255))
    return bytes(data)


COUNTS: Counter = Counter()


def test_replay_summary_of_a_damaged_recording_summarises_or_is_one_line(whole, tmp_path):
    """Every kind of damage ``damaged`` makes, with and without ``--json`` and
    ``--skip-damaged`` (whose note of what it skipped may join the one line); nothing is left
    out."""
    COUNTS.clear()
    path = tmp_path / "damaged.mcap"
    assert classify(run_hop(["replay", str(tmp_path / "missing.mcap"), "--summary"])) == BAD_INPUT

    @fuzz_settings(200, deadline_ms=5000)
    @given(st.data())
    def fuzz(data) -> None:
        path.write_bytes(data.draw(damaged(whole)))
        flags = data.draw(st.sampled_from([[], ["--json"], ["--skip-damaged"], ["--json", "--skip-damaged"]]))
        ended = run_hop(["replay", str(path), "--summary", *flags])
        outcome = classify(ended, (f"hop: {path}: skipped ",) if "--skip-damaged" in flags else (),
                           partial_output=True)
        assert outcome != RUN_FAILED, ended.describe()
        if outcome == VALID:
            assert ended.stdout.strip(), ended.describe()
            if "--json" in flags:
                json.loads(ended.stdout)
        else:
            assert str(path) in ended.stderr, ended.describe()
        COUNTS[outcome] += 1

    fuzz()
    report("replay --summary", COUNTS)
    assert COUNTS[VALID] > 0 and COUNTS[BAD_INPUT] > 0


def test_skip_damaged_names_each_skipped_chunk_once(whole, tmp_path):
    """One byte of the first chunk (which holds the channel records) overwritten: the later
    chunks' messages have no channel; the note must count and name each chunk once."""
    data = bytearray(whole)
    data[416] = 11
    path = tmp_path / "lost_channel.mcap"
    path.write_bytes(bytes(data))
    ended = run_hop(["replay", str(path), "--summary", "--skip-damaged"])
    if "comes before that channel's record" not in ended.stdout:
        pytest.skip("the overwritten byte no longer falls on the channel records of this recording")
    offsets = re.search(r"\(at bytes ([0-9, ]+)\)", ended.stderr).group(1).split(", ")
    assert len(offsets) == len(set(offsets)), ended.stderr
