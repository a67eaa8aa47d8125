"""The live view (`hop view`): the stack's topics in Foxglove over a WebSocket, as
foxglove_bridge serves a ROS graph, and the scene drawn beyond the simulator's markers.

`LiveView` is a node that subscribes (raw, as the recorder does: `recorder.default_topic_filter`,
`recorder.subscription_qos`) to the project's topics as their publishers appear, and forwards
each message's CDR bytes unchanged to a `Forwarder`, a foxglove-sdk WebSocket server with one
channel per topic (message encoding `cdr`, schema the ROS type name with its `ros2msg`
definition from `bag.definitions`, as MCAP ROS 2 recordings carry it). Log times are
simulation time, the latest `/clock` (0 before the first, what a ROS node with `use_sim_time`
reads then, and the recorder's log time for messages before it); unlike a recording, a live
view never falls back to receive time, since a simulator may start after it. The server has
the Time capability and broadcasts each `/clock`, as foxglove_bridge does with `use_sim_time`.

The node also publishes, under /rover, what `scene_markers.Scene` draws: `/rover/trail`,
`/rover/contact_markers` and `/rover/wheels`; they go to the WebSocket as they are published.
`hop record` draws the same scene into its file itself, so it does not need them.

Latched topics: DDS hands a transient_local topic's last messages to a subscriber that joins
later; a Foxglove client that subscribes later gets the same from the `Forwarder`, which keeps
the last messages of each topic whose publishers all offer transient_local and sends them to
that client alone (foxglove-sdk's per-sink `log`) when it subscribes: as many as the view's
own subscription keeps (`SUBSCRIPTION_DEPTH`; DDS does not tell a subscriber the writer's
history depth), and for the view's own topics their publishers' depth. (The server's
`message_backlog_size` is an outgoing queue per connected client, not a history.) So
`/tf_static`, `/terrain/markers` (with its widenings), `/rover/marker`, the events, the latest
states, the trail and the wheels reach a client that connects at any time.

rclpy and foxglove are imported where the view starts: `hop` builds its parser from
`add_arguments` without them.
"""

from __future__ import annotations

import argparse
import collections
import signal
import subprocess
import sys
import threading
from collections.abc import Sequence

from hop_sim.bag.definitions import message_definition
from hop_sim.bag.errors import RecordingError
from hop_sim.ros.recorder import (CLOCK_TYPE, SUBSCRIPTION_DEPTH, default_topic_filter, message_class,
                                  subscription_qos)

HOST = "127.0.0.1"
DEFAULT_PORT = 8765
SERVER_NAME = "hop view"


class Forwarder:
    """A foxglove-sdk WebSocket server on ``HOST``:``port`` (0: any free port) with one channel
    per ROS topic; `log` sends CDR bytes to the subscribed clients and keeps the last messages
    of latched topics for clients that subscribe later.

    Raises OSError when the server cannot listen (the port is taken)."""

    def __init__(self, port: int = DEFAULT_PORT) -> None:
        import foxglove
        from foxglove.websocket import Capability, ServerListener

        forwarder = self

        class Listener(ServerListener):
            # Called on the server's thread. A WebSocket client's id is its sink id in the
            # server's context, which `Channel.log(sink_id=...)` addresses.
            def on_subscribe(self, client, channel) -> None:
                forwarder._replay(client.id, channel.id)

        self._foxglove = foxglove
        self._lock = threading.Lock()
        self._channels: dict[str, object] = {}
        self._by_id: dict[int, object] = {}
        self._latched: dict[int, collections.deque] = {}
        self._context = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                name=SERVER_NAME, host=HOST, port=port, capabilities=[Capability.Time],
                server_listener=Listener(), context=self._context)
        except RuntimeError as exc:
            raise OSError(f"cannot serve on {HOST}:{port}: {exc}") from None

    @property
    def url(self) -> str:
        return f"ws://{HOST}:{self.server.port}"

    def add(self, topic: str, type_name: str, definition: str, keep: int = 0) -> None:
        """Advertise ``topic`` (ROS type ``pkg/msg/Type``, its ros2msg ``definition``); its last
        ``keep`` messages go to each client that subscribes (0: a volatile topic)."""
        schema = self._foxglove.Schema(name=type_name, encoding="ros2msg", data=definition.encode())
        channel = self._foxglove.Channel(topic, message_encoding="cdr", schema=schema,
                                         context=self._context)
        with self._lock:
            self._channels[topic] = channel
            self._by_id[channel.id()] = channel
            if keep > 0:
                self._latched[channel.id()] = collections.deque(maxlen=keep)

    def log(self, topic: str, data: bytes, log_ns: int) -> None:
        with self._lock:
            channel = self._channels[topic]
            kept = self._latched.get(channel.id())
            if kept is not None:
                kept.append((data, log_ns))
            channel.log(data, log_time=log_ns)

    def _replay(self, client_id: int, channel_id: int) -> None:
        # Under the lock, so a message logged meanwhile goes out after the history it follows.
        with self._lock:
            channel, kept = self._by_id.get(channel_id), self._latched.get(channel_id, ())
            for data, log_ns in kept if channel is not None else ():
                channel.log(data, log_time=log_ns, sink_id=client_id)

    def time(self, sim_ns: int) -> None:
        self.server.broadcast_time(sim_ns)

    def stop(self) -> None:
        self.server.stop()


class LiveView:
    """A ROS node that forwards the project's topics to a `Forwarder` as their publishers
    appear (every ``discovery_period_s``) and publishes the scene (`scene_markers.Scene`): the
    trail, contact markers and wheels, the wheels as the simulator's parameters have them once
    it answers (`scene_markers.ParameterQuery`).
    """

    def __init__(self, forwarder: Forwarder, *, node_name: str = "live_view",
                 discovery_period_s: float = 0.5) -> None:
        import rclpy
        import rclpy.serialization
        from visualization_msgs.msg import Marker, MarkerArray

        from hop_sim.ros import names
        from hop_sim.ros.scene_markers import SCENE_INPUTS, ParameterQuery, Scene

        self._serialize = rclpy.serialization.serialize_message
        self._deserialize = rclpy.serialization.deserialize_message
        self.node = rclpy.create_node(node_name)
        self.forwarder = forwarder
        self._sim_ns = 0
        self._subscriptions: dict[str, object] = {}
        self._skipped: set[str] = set()
        self._definitions: dict[str, str] = {}
        self._scene = Scene()
        # The topics the view reads as well as forwards, with the type it reads them as.
        self._readers = {(names.CLOCK, CLOCK_TYPE): self._on_clock}
        for topic, type_name in SCENE_INPUTS.items():
            self._readers[(topic, type_name)] = lambda msg, topic=topic: self._publish(self._scene.feed(topic, msg))
        self._publishers = {
            names.ROVER_TRAIL: self.node.create_publisher(Marker, names.ROVER_TRAIL, names.TRAIL_QOS),
            names.ROVER_CONTACT_MARKERS: self.node.create_publisher(
                MarkerArray, names.ROVER_CONTACT_MARKERS, names.CONTACT_MARKERS_DEPTH),
            names.ROVER_WHEELS: self.node.create_publisher(MarkerArray, names.ROVER_WHEELS, names.WHEELS_QOS)}
        for topic, keep in ((names.ROVER_TRAIL, names.TRAIL_QOS.depth), (names.ROVER_CONTACT_MARKERS, 0),
                            (names.ROVER_WHEELS, names.WHEELS_QOS.depth)):
            type_name = "visualization_msgs/msg/" + self._publishers[topic].msg_type.__name__
            self.forwarder.add(topic, type_name, self._definition(type_name), keep)
        self._parameters = ParameterQuery(
            self.node, lambda diameter, pair: self._publish(self._scene.simulator_parameters(diameter, pair)))
        self.node.create_timer(discovery_period_s, self._discover)
        self._publish(self._scene.wheels())
        self._discover()

    def _definition(self, type_name: str) -> str:
        if type_name not in self._definitions:
            self._definitions[type_name] = message_definition(type_name)
        return self._definitions[type_name]

    def _discover(self) -> None:
        self._parameters.poll()
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._subscriptions or topic in self._skipped or topic in self._publishers:
                continue
            if not default_topic_filter(topic):
                continue
            offers = [info.qos_profile for info in self.node.get_publishers_info_by_topic(topic)]
            if offers:
                self._subscribe(topic, types, offers)

    def _subscribe(self, topic: str, types: list[str], offers) -> None:
        logger = self.node.get_logger()
        type_name = types[0]
        if len(types) > 1:
            logger.warning(f"{topic} has several types {types}; forwarding {type_name}")
        try:
            msg_class = message_class(type_name)
            definition = self._definition(type_name)
        except RecordingError as exc:
            logger.error(f"not forwarding {topic}: {exc}")
            self._skipped.add(topic)
            return
        qos = subscription_qos(offers)
        latched = qos.durability.name == "TRANSIENT_LOCAL"
        self.forwarder.add(topic, type_name, definition, SUBSCRIPTION_DEPTH if latched else 0)
        reader = self._readers.get((topic, type_name))
        self._subscriptions[topic] = self.node.create_subscription(
            msg_class, topic, lambda data: self._on_message(topic, data, msg_class, reader), qos, raw=True)
        logger.info(f"forwarding {topic} ({type_name}{', latched' if latched else ''})")

    def _on_message(self, topic: str, data: bytes, msg_class, reader) -> None:
        # The reader first: /clock sets the time its own message is logged at.
        if reader is not None:
            reader(self._deserialize(data, msg_class))
        self.forwarder.log(topic, data, self._sim_ns)

    def _publish(self, drawn) -> None:
        for topic, msg in drawn:
            data = self._serialize(msg)
            self._publishers[topic].publish(data)
            self.forwarder.log(topic, data, self._sim_ns)

    def _on_clock(self, msg) -> None:
        self._sim_ns = msg.clock.sec * 10**9 + msg.clock.nanosec
        self.forwarder.time(self._sim_ns)

    def close(self) -> None:
        self.node.destroy_node()


def view(port: int = DEFAULT_PORT, ros_args: Sequence[str] | None = None) -> int:
    """Serve the live view until SIGINT / SIGTERM; print its URL on stderr first. Returns 0.

    Raises OSError (before ROS starts) when the server cannot listen on ``port``.
    """
    from hop_sim.ros.node import spin_until_signal

    forwarder = Forwarder(port)
    print(f"hop view: {forwarder.url}", file=sys.stderr, flush=True)
    try:
        spin_until_signal(lambda: LiveView(forwarder), ros_args, close=lambda live: live.close())
    finally:
        forwarder.stop()
    return 0


class ViewProcess:
    """``hop view`` in a child process, for a node that serves the view itself (the simulator's
    ``live_view_port``): same environment (ROS domain, discovery range), its URL line on this
    process's stderr; it ends when ``close``d or when this process dies."""

    def __init__(self, port: int) -> None:
        self._process = subprocess.Popen([sys.executable, "-m", __name__, "--port", str(port)],
                                         stdin=subprocess.DEVNULL, preexec_fn=_end_with_parent)

    def close(self) -> None:
        if self._process.poll() is None:
            self._process.send_signal(signal.SIGINT)
            try:
                self._process.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()


def _end_with_parent() -> None:
    """In the child, before it runs: SIGTERM when the parent dies (Linux prctl PR_SET_PDEATHSIG)."""
    import ctypes

    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The live view's options, shared by `hop view` and the `live_view` executable."""
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, metavar="N",
                        help=f"WebSocket port on {HOST} (default {DEFAULT_PORT}; 0: any free port)")


def main(argv: Sequence[str] | None = None) -> int:
    """The `live_view` executable (`ros2 run hop_sim live_view --port 8765`)."""
    from rclpy.utilities import remove_ros_args

    args_with_ros = list(sys.argv if argv is None else ["live_view", *argv])
    parser = argparse.ArgumentParser(prog="live_view",
                                     description="Serve the stack's topics to Foxglove over a WebSocket.")
    add_arguments(parser)
    args = parser.parse_args(remove_ros_args(args_with_ros)[1:])
    if not 0 <= args.port <= 65535:
        parser.error(f"--port {args.port}: must be 0 .. 65535")
    try:
        return view(args.port, ros_args=args_with_ros)
    except OSError as exc:
        print(f"live_view: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
