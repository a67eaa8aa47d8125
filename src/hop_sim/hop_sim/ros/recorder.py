"""Recording the stack's ROS 2 topics to MCAP (SPEC §7): the ROS shell over `hop_sim.bag`.

`Recorder` is a node that subscribes (raw: the CDR bytes as received, no deserialization) to
the project's topics as their publishers appear and writes them to a `bag.writer.McapRecording`
(file format, log times and crash safety: see `hop_sim.bag.writer`). The node closes the
current chunk every `flush_period_s` (0.5 s), so a SIGKILL loses at most the last flush period,
plus up to `clock_wait_s` for messages held while the time base is undecided at the start.
SIGINT / SIGTERM write the full summary.

The scene: when the recording wants the topics `scene_markers.Scene` draws (`/rover/trail`,
`/rover/contact_markers`, `/rover/wheels`: the default topics do), the recorder draws them
itself from the messages it receives, each written at the log time of the message it came
from, so a file opened in Foxglove shows what `hop view` shows whether or not a view ran. It
then records those topics from no other publisher (a running view publishes the same).

rclpy, and `names` which loads it, are imported where ROS starts: `hop` builds its parser from
`add_arguments` without rclpy, so `hop doctor` can still report an rclpy that does not load.
"""

import argparse
import importlib
import os
import pathlib
import re
import reprlib
import sys
import time
from collections.abc import Sequence

import hop_sim
from hop_sim.bag.definitions import message_definition
from hop_sim.bag.errors import RecordingError
from hop_sim.bag.qos import offered_qos
from hop_sim.bag.writer import LOG_TIME_RECEIVE, Held, LogTimeBase, McapRecording

CLOCK_TYPE = "rosgraph_msgs/msg/Clock"

# A keep_last subscription queue this deep absorbs a stall of a couple of seconds at the
# state rate before DDS drops samples; the callbacks only copy bytes, so it rarely fills.
SUBSCRIPTION_DEPTH = 1000


# The ROS naming rules for an interface type `package/kind/Type`: a package name (REP 144:
# lower case, digits and single underscores, starting with a letter) and a type name starting
# with a capital letter; `_` inside a type name joins the generated parts of a service or an
# action (`PlanHop_Event`, `ExecuteHop_FeedbackMessage`).
_PACKAGE_NAME = re.compile(r"[a-z](?:_?[a-z0-9])*")
_TYPE_NAME = re.compile(r"[A-Z][A-Za-z0-9]*(?:_[A-Z][A-Za-z0-9]*)*")
_INTERFACE_KINDS = ("msg", "srv", "action")


def message_class(type_name: str) -> type:
    """The Python class of `pkg/msg/Type` (or `pkg/srv/...`, `pkg/action/...`), imported from
    the package. The name comes from whichever process advertises the topic, so only a name
    that follows the ROS naming rules, of a package the ament index lists as a ROS interface
    package (resource type ``rosidl_interfaces``), is imported; RecordingError otherwise."""
    from ament_index_python.resources import has_resource

    parts = type_name.split("/")
    if not (len(parts) == 3 and _PACKAGE_NAME.fullmatch(parts[0]) and parts[1] in _INTERFACE_KINDS
            and _TYPE_NAME.fullmatch(parts[2])):
        raise RecordingError(f"message type {reprlib.repr(type_name)} is not a ROS interface type name "
                             "(package/msg/Type, package/srv/Type or package/action/Type)")
    package, kind, name = parts
    try:
        listed = has_resource("rosidl_interfaces", package)
    except OSError:              # no AMENT_PREFIX_PATH at all
        listed = False
    if not listed:
        raise RecordingError(f"message type {type_name!r} is not installed: the ament index lists no "
                             f"ROS interface package {package!r}")
    try:
        msg_class = getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError):
        msg_class = None
    if not isinstance(msg_class, type):
        raise RecordingError(f"message type {type_name!r} is not installed")
    return msg_class


def default_topic_filter(topic: str) -> bool:
    """The project's topics: the named ones and anything under /hop or /rover, not hidden ones."""
    from hop_sim.ros.names import PROJECT_NAMESPACES, PROJECT_TOPICS

    if any(part.startswith("_") for part in topic.split("/")):
        return False
    return topic in PROJECT_TOPICS or topic.startswith(PROJECT_NAMESPACES)


def subscription_qos(offers):
    """The QoS to subscribe with to a topic whose publishers offer ``offers`` (rclpy QoSProfiles):
    reliable / transient_local only when every publisher offers it (rosbag2's rule: it then
    connects to all publishers and receives latched messages), keep_last SUBSCRIPTION_DEPTH."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class Recorder:
    """A ROS node that records topics to an `McapRecording` as their publishers appear.

    `topics`: the topics to record (None: `default_topic_filter`). Every `discovery_period_s`
    the node looks at the graph and subscribes (raw) to each wanted topic that has a
    publisher, requesting reliable / transient_local only when every publisher offers it
    (rosbag2's rule: it then connects to all publishers and receives latched messages).
    `/clock` is always subscribed for the time base, and written only when wanted; so are
    the scene's inputs when its drawings are wanted (module docstring).
    """

    def __init__(self, recording: McapRecording, topics: Sequence[str] | None = None, *,
                 node_name: str = "recorder", discovery_period_s: float = 0.5,
                 flush_period_s: float = 0.5, clock_wait_s: float = 0.5) -> None:
        import rclpy
        import rclpy.serialization
        from rosgraph_msgs.msg import Clock

        from hop_sim.ros.names import CLOCK
        from hop_sim.ros.scene_markers import SCENE_INPUTS, SCENE_OUTPUTS

        self._deserialize = rclpy.serialization.deserialize_message
        self._serialize = rclpy.serialization.serialize_message
        self._clock_type = Clock
        self._clock_topic = CLOCK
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
        self._classes: dict[str, type] = {}
        self.recording.metadata["recorder"] = f"hop_sim {hop_sim.__version__}"
        self._scene_inputs, self._scene_outputs = SCENE_INPUTS, SCENE_OUTPUTS
        self._scene = self._scene_parameters = None
        if any(self._wants(topic) for topic in SCENE_OUTPUTS):
            self._start_scene()
        self.node.create_timer(discovery_period_s, self._discover)
        self.node.create_timer(flush_period_s, self._flush)
        self._discover()

    def _wants(self, topic: str) -> bool:
        return topic in self._wanted if self._wanted is not None else default_topic_filter(topic)

    def _is_clock(self, topic: str, type_name: str) -> bool:
        return (topic, type_name) == (self._clock_topic, CLOCK_TYPE)

    def _start_scene(self) -> None:
        from rclpy.qos import QoSProfile

        from hop_sim.ros import names
        from hop_sim.ros.scene_markers import ParameterQuery, Scene

        self._scene = Scene()
        offers = {names.ROVER_TRAIL: names.TRAIL_QOS, names.ROVER_WHEELS: names.WHEELS_QOS,
                  names.ROVER_CONTACT_MARKERS: QoSProfile(depth=names.CONTACT_MARKERS_DEPTH)}
        for topic, type_name in self._scene_outputs.items():
            if self._wants(topic):
                self._definitions.setdefault(type_name, message_definition(type_name))
                self.recording.add_topic(topic, type_name, self._definitions[type_name], [offered_qos(offers[topic])])
                self._recorded.add(topic)
                self._classes[topic] = message_class(type_name)
        # Drawn before the first message; written with it.
        self._scene_pending = self._scene.wheels()
        self._scene_parameters = ParameterQuery(
            self.node, lambda diameter, pair: self._scene_pending.extend(self._scene.simulator_parameters(diameter,
                                                                                                          pair)))

    def _discover(self) -> None:
        if self._scene_parameters is not None:
            self._scene_parameters.poll()
        for topic, types in self.node.get_topic_names_and_types():
            record = self._wants(topic)
            if topic in self._subscriptions or topic in self._skipped:
                continue
            if self._scene is not None and topic in self._scene_outputs:
                continue                    # drawn here
            drawn_from = self._scene is not None and self._scene_inputs.get(topic) == types[0]
            if not (record or drawn_from or self._is_clock(topic, types[0])):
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
            msg_class = self._classes[topic] = message_class(type_name)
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
        qos = subscription_qos(offers)
        self._clock_subscribed |= self._is_clock(topic, type_name)
        callback = self._on_clock if self._is_clock(topic, type_name) else (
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
                f"{self._clock_topic} appeared after the file's log time was fixed to receive "
                "time; it stays so")
        self._write(self._time.clock(stamp.sec * 10**9 + stamp.nanosec))
        if self._clock_topic in self._recorded:
            self._write(self._time.stamp(self._clock_topic, data, receive_ns))

    def _write(self, stamped: list[tuple[Held, int]]) -> None:
        for held, log_ns in stamped:
            if held.topic in self._recorded:
                self.recording.write(held.topic, held.data, log_ns, held.receive_ns)
            if self._scene is not None and held.topic in self._scene_inputs:
                self._draw(held, log_ns)

    def _draw(self, held: Held, log_ns: int) -> None:
        msg = self._deserialize(held.data, self._classes[held.topic])
        drawn, self._scene_pending = self._scene_pending + self._scene.feed(held.topic, msg), []
        for topic, drawing in drawn:
            if topic in self._recorded:
                self.recording.write(topic, self._serialize(drawing), log_ns, held.receive_ns)

    def _flush(self) -> None:
        self._write(self._time.tick(time.time_ns(), self._clock_subscribed))
        self.recording.flush()

    def drain(self, executor, quiet_s: float = 0.5, limit_s: float = 10.0) -> None:
        """Keep taking messages until none has arrived for ``quiet_s`` (at most ``limit_s``);
        ``/clock``, which an idle simulator repeats, does not count as arriving."""
        def backlog_written() -> int:
            return sum(n for topic, n in self.recording.counts().items()
                       if topic != self._clock_topic)

        written = backlog_written()
        now = time.monotonic()
        quiet_since, deadline = now, now + limit_s
        while now < deadline and now - quiet_since < quiet_s:
            executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            total = backlog_written()
            if total != written:
                written, quiet_since = total, now

    def close(self) -> None:
        """Write what is held, the metadata and the summary; destroy the node."""
        self._write(self._time.finish(self._clock_subscribed))
        self.recording.metadata["log_time"] = self._time.mode
        self.recording.close()
        self.node.destroy_node()


def record(out: str | os.PathLike, topics: Sequence[str] | None = None,
           ros_args: Sequence[str] | None = None) -> int:
    """Record until SIGINT / SIGTERM; print one line with what was written. Returns 0.

    Raises RecordingError (before ROS starts) when the file cannot be created.
    """
    from hop_sim.ros.node import spin_until_signal

    recording = McapRecording(out)
    try:
        spin_until_signal(lambda: Recorder(recording, topics), ros_args,
                          finish=lambda executor, recorder: recorder.drain(executor),
                          close=lambda recorder: recorder.close())
    finally:
        recording.close()        # if the recorder never started (closing twice does nothing)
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
