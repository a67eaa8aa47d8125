"""Replaying MCAP recordings onto ROS 2 topics: the ROS shell over `hop_sim.bag.reader`.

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

A recording whose recorder was killed replays up to its last complete chunk. Before ROS
starts, one pass over the file checks every chunk (sizes, decompression, CRC32) and decodes
every message, so a damaged file is an error naming the first damaged chunk or message and
nothing of it is published; with `skip_damaged` the rest is replayed. `run` is `hop replay`;
with `summary_only` it prints `bag.reader.summarize` (which decodes only the events) and
starts no ROS. rclpy is imported where ROS starts, so this module loads without it.
"""

import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

from mcap.well_known import MessageEncoding

from hop_sim.bag.errors import DamagedRecordingError, RecordingError, ReplayError
from hop_sim.bag.qos import parse_offers, policy_name
from hop_sim.bag.reader import RecordingFile, RecordingSummary, format_summary, select_topics, summarize
from hop_sim.ros.recorder import message_class

MIN_REPLAY_DEPTH = 10
DEFAULT_WAIT_S = 5.0
# How long the end of a replay waits for reliable subscribers to acknowledge the last messages.
ACK_WAIT_S = 2.0
# How often to look whether DDS discovery has matched the subscribers we wait for.
MATCH_POLL_S = 0.01


def replay_qos(offered_qos_profiles: str, topic: str = "a channel"):
    """The publisher QoS for replaying a channel, from its offered_qos_profiles YAML;
    ReplayError naming `topic` when that is malformed."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    offers = parse_offers(offered_qos_profiles, topic)
    reliability = [policy_name(ReliabilityPolicy, o.get("reliability")) for o in offers]
    durability = [policy_name(DurabilityPolicy, o.get("durability")) for o in offers]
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


def _check_pacing(rate: float, wait_s: float) -> None:
    if not 0 < rate < float("inf"):
        raise ReplayError(f"--rate must be a positive number (a finite speed factor), got {rate}")
    if not 0 <= wait_s < float("inf"):
        raise ReplayError(f"--wait must be a number of seconds >= 0, got {wait_s}")


def _check_span(summary: RecordingSummary, rate: float) -> None:
    """The replay's wall-clock span must be one a wait can last (threading.TIMEOUT_MAX)."""
    span_s = summary.duration_s / rate
    if not span_s <= threading.TIMEOUT_MAX:
        raise ReplayError(f"--rate {rate:g}: the {summary.duration_s:.3f} s of {summary.path} "
                          f"would take {span_s:.3g} s, longer than a replay can wait "
                          f"({threading.TIMEOUT_MAX:.3g} s); give --rate "
                          f"{_round_up(summary.duration_s / threading.TIMEOUT_MAX):.3g} or more")


def _checked_topics(summary: RecordingSummary, topics: Sequence[str] | None) -> list[str]:
    """The topics to replay (`select_topics`), each with readable offered_qos_profiles."""
    selected = select_topics(summary, topics)
    for topic in selected:
        parse_offers(summary.topics[topic].offered_qos_profiles, f"{summary.path}: {topic}")
    return selected


def _round_up(x: float, digits: int = 3) -> float:
    """x rounded up to `digits` significant digits."""
    unit = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return math.ceil(x / unit) * unit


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


def _publishers(node, summary: RecordingSummary, selected: Sequence[str]) -> tuple[dict, dict]:
    """A publisher per replayable topic, and the reason for each topic that is not."""
    publishers, skipped = {}, {}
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
        publishers[topic] = node.create_publisher(
            msg_class, topic, replay_qos(info.offered_qos_profiles, topic))
    for topic, reason in skipped.items():
        node.get_logger().warning(f"not replaying {topic}: {reason}")
    return publishers, skipped


def replay(path: str | os.PathLike, *, rate: float = 1.0, loop: bool = False,
           topics: Sequence[str] | None = None, wait_s: float = DEFAULT_WAIT_S,
           stop: threading.Event | None = None, summary: RecordingSummary | None = None,
           skip_damaged: bool = False) -> ReplayResult:
    """Publish the recording's messages on their topics (see the module docstring).

    `topics`: replay only these; `wait_s`: before the first message, wait until every
    replayed topic has a subscriber, at most this long (DDS discovery on loopback takes from
    a few ms to a few s); `loop`: start over at the end until `stop` is set. Setting `stop`
    (from a signal handler or another thread) ends the replay within a few ms. It runs in an
    rclpy context of its own, so it works in a process that uses rclpy already.
    `skip_damaged`: leave out damaged chunks and messages that do not decode (found by
    `summarize` with ``decode_all``, which without it raises DamagedRecordingError for the
    first one). A `summary` passed in is used as it is: one made without ``decode_all`` (of
    a file the caller trusts, such as one it just recorded) saves that pass.
    Raises ReplayError for bad input, before ROS starts.
    """
    _check_pacing(rate, wait_s)
    summary = summary or summarize(path, skip_damaged=skip_damaged, decode_all=True)
    _check_span(summary, rate)
    selected = _checked_topics(summary, topics)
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
        publishers, skipped = _publishers(node, summary, selected)
        published = dict.fromkeys(publishers, 0)
        with RecordingFile(summary.path, skip_damaged=skip_damaged) as recording:
            first_log_ns = None
            running = _wait_for_subscribers(publishers.values(), wait_s, stop)
            while running:
                pass_start = time.monotonic()
                for place, (channel, _, message) in enumerate(recording.messages()):
                    publisher = publishers.get(channel.topic)
                    if publisher is None or place in summary.undecodable:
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
        summary_only: bool, as_json: bool, skip_damaged: bool = False) -> int:
    """`hop replay`: 0 when done, 2 (after doing what it could) for a truncated file.

    A damaged file is a ReplayError naming the first damaged chunk or message; with
    `skip_damaged` the rest is summarised or replayed and what was skipped said on stderr."""
    _check_pacing(rate, wait_s)
    try:
        summary = summarize(path, skip_damaged=skip_damaged, decode_all=not summary_only)
    except DamagedRecordingError as exc:
        raise ReplayError(f"{exc}; --skip-damaged {'summarises' if summary_only else 'replays'} "
                          "the rest") from None
    damage = summary.damage_note()
    if summary_only:
        print(json.dumps(summary.as_dict()) if as_json else format_summary(summary))
        if damage:
            print(f"hop: {damage}", file=sys.stderr)
    else:
        _check_span(summary, rate)
        selected = _checked_topics(summary, topics)
        if summary.truncated:
            print(f"hop: {summary.truncation_note()}; replaying those", file=sys.stderr, flush=True)
        if damage:
            print(f"hop: {damage}; replaying the rest", file=sys.stderr, flush=True)
        if not as_json:
            count = sum(summary.topics[t].count for t in selected)
            print(f"replaying {count} messages recorded over {summary.duration_s:.3f} s "
                  f"at rate {rate:g}{' (loop)' if loop else ''}", flush=True)
        result = replay(path, rate=rate, loop=loop, topics=topics, wait_s=wait_s,
                        stop=_stop_on_signals(), summary=summary, skip_damaged=skip_damaged)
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
