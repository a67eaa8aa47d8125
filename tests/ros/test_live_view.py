"""`hop view`: the stack in Foxglove over a WebSocket. Real processes (the colcon-installed
simulator, `hop view`, a hop client), real DDS on loopback, a ROS domain of its own; the
Foxglove side is read by a client written here to the Foxglove WebSocket protocol
(JSON ops; binary message data: opcode 0x01, uint32 subscription id, uint64 log time in ns,
the CDR payload; binary time: opcode 0x02, uint64 ns) and decoded by Foxglove's own ROS 2 decoder (mcap_ros2), not by the SDK.
The contact-marker geometry is checked without a ROS graph."""

import json
import math
import pathlib
import re
import struct
import time

import numpy as np
import pytest
from conftest import INSTALL, wait_for_line

SIMULATOR = str(INSTALL / "hop_sim" / "lib" / "hop_sim" / "simulator")
PEERS = pathlib.Path(__file__).parent / "peers"
ROOT = pathlib.Path(__file__).resolve().parents[2]
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA, TIME = 0x01, 0x02
LOCALHOST_HEX = "0100007F"       # 127.0.0.1 as /proc/net/tcp writes it
TCP_LISTEN = "0A"


class FoxgloveClient:
    """A Foxglove WebSocket client: the server's info and channels, subscriptions, and each
    message as (topic, log time ns, decoded message) through mcap_ros2's decoder."""

    def __init__(self, url: str, timeout_s: float = 20.0) -> None:
        import websocket
        from mcap_ros2.decoder import DecoderFactory

        self.ws = websocket.create_connection(url, subprotocols=SUBPROTOCOLS, timeout=timeout_s)
        self.subprotocol = self.ws.subprotocol
        self.server_info: dict | None = None
        self.server_times_ns: list[int] = []
        self.channels: dict[str, dict] = {}
        self._topic_of: dict[int, str] = {}
        self._decoders: dict[int, object] = {}
        self._factory = DecoderFactory()

    def _handle_text(self, text: str) -> None:
        op = json.loads(text)
        if op["op"] == "serverInfo":
            self.server_info = op
        elif op["op"] == "advertise":
            for channel in op["channels"]:
                self.channels[channel["topic"]] = channel

    def receive(self, until, timeout_s: float) -> list[tuple[str, int, object]]:
        """Read frames until ``until(messages)`` holds or ``timeout_s`` pass; the messages."""
        import websocket

        messages: list[tuple[str, int, object]] = []
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and not until(messages):
            self.ws.settimeout(max(0.05, end - time.monotonic()))
            try:
                frame = self.ws.recv()
            except websocket.WebSocketTimeoutException:
                break
            if isinstance(frame, str):
                self._handle_text(frame)
                continue
            if frame[0] == TIME:
                self.server_times_ns.append(struct.unpack_from("<Q", frame, 1)[0])
                continue
            assert frame[0] == MESSAGE_DATA, frame[:1]
            sub_id, log_ns = struct.unpack_from("<IQ", frame, 1)
            messages.append((self._topic_of[sub_id], log_ns, self._decoders[sub_id](frame[13:])))
        return messages

    def subscribe(self, topics: list[str]) -> None:
        from mcap.records import Schema

        subscriptions = []
        for sub_id, topic in enumerate(topics, start=1):
            channel = self.channels[topic]
            schema = Schema(id=channel["id"], name=channel["schemaName"], encoding=channel["schemaEncoding"],
                            data=channel["schema"].encode())
            self._decoders[sub_id] = self._factory.decoder_for(channel["encoding"], schema)
            self._topic_of[sub_id] = topic
            subscriptions.append({"id": sub_id, "channelId": channel["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def close(self) -> None:
        self.ws.close()


def listening_addresses(port: int) -> list[str]:
    """The local addresses (hex, as /proc/net/tcp and tcp6 write them) listening on ``port``."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in pathlib.Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            address, hex_port = fields[1].split(":")
            if int(hex_port, 16) == port and fields[3] == TCP_LISTEN:
                found.append(address)
    return found


@pytest.fixture
def start_view(ros_env, processes, python):
    """Starts the simulator (with ``parameters``, ``name:=value``) and `hop view --port 0`;
    the view's URL and process."""
    def start(*parameters: str):
        ros_args = ["--ros-args", *(a for p in parameters for a in ("-p", p))] if parameters else []
        sim = processes.start([SIMULATOR, *ros_args], ros_env)
        view = processes.start([python, "-m", "hop_sim.cli", "view", "--port", "0"], ros_env)
        url = re.search(r"ws://127\.0\.0\.1:\d+", wait_for_line(view, "ws://", timeout_s=30.0)).group(0)
        wait_for_line(sim, "simulator ready", timeout_s=60.0)
        return url, view
    return start


def _wait_for_channels(client: FoxgloveClient, topics: set[str], timeout_s: float) -> None:
    client.receive(lambda _m: topics <= set(client.channels), timeout_s)
    assert topics <= set(client.channels), sorted(client.channels)


@pytest.mark.ros
def test_a_foxglove_client_sees_the_rover_hop(start_view, ros_env, processes, python):
    url, view_proc = start_view()
    port = int(url.rsplit(":", 1)[1])
    assert listening_addresses(port) == [LOCALHOST_HEX]
    client = FoxgloveClient(url)
    try:
        _wait_for_channels(client, {"/tf", "/rover/state", "/terrain/markers", "/rover/trail",
                                    "/rover/contact_markers", "/rover/wheels", "/tf_static"}, 30.0)
        assert client.subprotocol in SUBPROTOCOLS and client.server_info["name"] == "hop view"
        for topic, type_name in (("/tf", "tf2_msgs/msg/TFMessage"), ("/rover/state", "hop_msgs/msg/RoverState"),
                                 ("/terrain/markers", "visualization_msgs/msg/MarkerArray"),
                                 ("/rover/trail", "visualization_msgs/msg/Marker")):
            channel = client.channels[topic]
            assert (channel["encoding"], channel["schemaEncoding"], channel["schemaName"]) == \
                ("cdr", "ros2msg", type_name)
        client.subscribe(["/tf", "/rover/state"])
        hop = processes.start([python, str(PEERS / "hop_client.py"), "live"], ros_env)

        def moved(messages) -> bool:
            xs = [m.pose.position.x for topic, _t, m in messages if topic == "/rover/state"]
            return len(xs) > 1 and abs(xs[-1] - xs[0]) > 0.01

        def moved_on_the_clock(messages) -> bool:
            # States are logged at the latest /clock the view has read (0 before the first); the
            # first states of a hop can come in before any /clock does, so wait for both.
            return moved(messages) and any(t > 0 for topic, t, _m in messages if topic == "/rover/state")

        messages = client.receive(moved_on_the_clock, 120.0)
    finally:
        client.close()
    states = [(t, m) for topic, t, m in messages if topic == "/rover/state"]
    tfs = [m for topic, _t, m in messages if topic == "/tf"]
    assert moved(messages), f"{len(states)} states"
    assert tfs and tfs[-1].transforms[0].child_frame_id == "base_link"
    # Log time is simulation time: each state's log time is its own stamp or the latest /clock.
    # Log times are simulation time, which advances with the hop (wall-clock time would be
    # ~1.8e18 ns; the whole hop's simulation time is below 1.4e12 ns).
    log_times = [log_ns for log_ns, _m in states]
    assert all(0 <= log_ns < 10**13 for log_ns in log_times) and max(log_times) > 0
    assert client.server_times_ns and max(client.server_times_ns) < 10**13
    hop.communicate(timeout=300.0)
    assert hop.returncode == 0
    view_proc.send_signal(2)
    assert view_proc.wait(timeout=10.0) == 0


def _x_braked(latest: dict) -> bool:
    wheels = latest.get("/rover/wheels")
    return wheels is not None and wheels.markers[0].color.r != wheels.markers[2].color.r


@pytest.mark.ros
def test_a_late_client_gets_the_latched_topics_and_wheels_as_the_simulator_has_them(start_view):
    url, _view_proc = start_view("brake.pair:=x", "rover.flywheels.diameter_m:=0.15")
    first = FoxgloveClient(url)
    try:
        _wait_for_channels(first, {"/terrain/markers", "/tf_static", "/rover/marker", "/rover/wheels"}, 30.0)
    finally:
        first.close()
    time.sleep(2.0)        # the view has asked the simulator for its wheels and brake pair
    late = FoxgloveClient(url)
    try:
        latched = ["/terrain/markers", "/tf_static", "/rover/marker", "/rover/wheels"]
        _wait_for_channels(late, set(latched), 10.0)
        start = time.monotonic()
        late.subscribe(latched)
        messages = late.receive(lambda m: set(latched) <= {topic for topic, _t, _m in m}, 20.0)
        received_s = time.monotonic() - start
        # The simulator's answer is normally in before the client connects; should it come
        # later, the view publishes the wheels again.
        messages += late.receive(lambda m: _x_braked(dict((t, x) for t, _t, x in messages + m)), 10.0)
    finally:
        late.close()
    got = {topic: m for topic, _t, m in messages}
    assert set(latched) <= set(got), sorted(got)
    assert received_s < 5.0, received_s
    assert {m.ns for m in got["/terrain/markers"].markers} >= {"ground"}
    assert {t.child_frame_id for t in got["/tf_static"].transforms} >= {"flywheel_px", "flywheel_nz"}
    wheels = got["/rover/wheels"].markers
    assert [m.header.frame_id for m in wheels] == ["flywheel_px", "flywheel_nx", "flywheel_py", "flywheel_ny",
                                                   "flywheel_pz", "flywheel_nz"]
    # Before any take-off, the simulator's brake pair (x) is highlighted, at its wheel diameter.
    colours = {m.header.frame_id: (round(m.color.r, 3), round(m.color.g, 3), round(m.color.b, 3)) for m in wheels}
    assert colours["flywheel_px"] == colours["flywheel_nx"] != colours["flywheel_py"] == colours["flywheel_pz"]
    assert {(m.scale.x, m.scale.y) for m in wheels} == {(0.15, 0.15)}
    # Each disc sits where its axis leaves the default cube hull (edge 0.2 m).
    assert all(m.pose.position.z == pytest.approx(0.1, abs=0.01) and m.frame_locked for m in wheels)


# --- contact markers, no ROS graph ------------------------------------------------------------


def _contacts():
    from geometry_msgs.msg import Point, Vector3
    from hop_msgs.msg import ContactArray, ContactElement

    tilted = np.array([0.3, -0.4, 0.866])
    tilted /= np.linalg.norm(tilted)
    elements = [ContactElement(center=Point(x=0.1, y=-0.05, z=0.002), normal=Vector3(x=0.0, y=0.0, z=1.0),
                               normal_force=2.0, friction_force=Vector3(x=0.5, y=-0.25, z=0.0), area=4.0e-4),
                ContactElement(center=Point(x=-0.2, y=0.3, z=0.01),
                               normal=Vector3(x=tilted[0], y=tilted[1], z=tilted[2]),
                               normal_force=0.5, friction_force=Vector3(x=0.0, y=0.0, z=0.0), area=2.5e-5),
                ContactElement(center=Point(x=0.0, y=0.0, z=0.0), normal=Vector3(x=0.0, y=0.0, z=-1.0),
                               normal_force=0.1, area=1.0e-6)]
    return ContactArray(elements=elements)


def _z_axis(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def test_each_contact_element_without_a_cell_is_a_square_of_its_area_normal_to_its_normal_with_its_force():
    from visualization_msgs.msg import Marker

    from hop_sim.ros.scene_markers import ELEMENT_NS, FORCE_NS, LONGEST_ARROW_M, contact_markers

    contacts = _contacts()
    markers = contact_markers(contacts).markers
    assert markers[0].action == Marker.DELETEALL
    squares = [m for m in markers if m.ns == ELEMENT_NS and m.action == Marker.ADD]
    arrows = [m for m in markers if m.ns == FORCE_NS]
    assert {m.type for m in squares} == {Marker.CUBE}
    assert len(squares) == len(arrows) == len(contacts.elements)
    forces = [np.array([e.normal_force * e.normal.x + e.friction_force.x,
                        e.normal_force * e.normal.y + e.friction_force.y,
                        e.normal_force * e.normal.z + e.friction_force.z]) for e in contacts.elements]
    scale = LONGEST_ARROW_M / max(np.linalg.norm(f) for f in forces)
    for e, square, arrow, force in zip(contacts.elements, squares, arrows, forces):
        assert square.type == Marker.CUBE and square.scale.x == square.scale.y
        assert square.scale.x * square.scale.y == pytest.approx(e.area, rel=1e-12)
        assert square.scale.z < 1e-3 * 10                      # a thin plate, not a box
        assert [square.pose.position.x, square.pose.position.y, square.pose.position.z] == \
            [e.center.x, e.center.y, e.center.z]
        q = square.pose.orientation
        assert math.hypot(math.hypot(q.x, q.y), math.hypot(q.z, q.w)) == pytest.approx(1.0, abs=1e-12)
        assert _z_axis(q) == pytest.approx([e.normal.x, e.normal.y, e.normal.z], abs=1e-12)
        assert arrow.type == Marker.ARROW
        start, tip = (np.array([p.x, p.y, p.z]) for p in arrow.points)
        assert start == pytest.approx([e.center.x, e.center.y, e.center.z], abs=1e-15)
        assert tip - start == pytest.approx(scale * force, abs=1e-12)
    longest = max(np.linalg.norm([a.points[1].x - a.points[0].x, a.points[1].y - a.points[0].y,
                                  a.points[1].z - a.points[0].z]) for a in arrows)
    assert longest == pytest.approx(LONGEST_ARROW_M, rel=1e-12)


def _triangle_areas(points) -> np.ndarray:
    p = np.array([[q.x, q.y, q.z] for q in points]).reshape(-1, 3, 3)
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


@pytest.mark.parametrize("preset", ["flat", "rocks_11_12cm"])
def test_the_published_cells_of_a_settled_rover_are_drawn_with_their_areas(preset):
    """The simulator's ContactArray at rest carries each element's cell; the scene fills the
    cells (both windings) and outlines them, lifted CELL_LIFT_M along the normal."""
    from visualization_msgs.msg import Marker

    from hop_sim import config, scenario
    from hop_sim.ros import convert
    from hop_sim.ros.scene_markers import CELL_LIFT_M, ELEMENT_NS, contact_markers
    from hop_sim.sim.placement import settled_state

    sc = scenario.build(config.load(overrides=[f"terrain.preset={preset}"]))
    y = settled_state(sc.simulation, 0.0, 0.0, 0.0) if preset != "flat" else sc.start_state()
    elements, force, moment, fn, ft = sc.simulation.contact_state(y, outlined=True)
    msg = convert.contact_array(1.0, elements, force, moment, fn, ft)
    assert len(msg.elements) == len(elements) > 0
    for k, e in enumerate(msg.elements):
        assert np.array([[q.x, q.y, q.z] for q in e.cell]) == pytest.approx(elements.cell(k), abs=0.0)
    markers = {(m.ns, m.id): m for m in contact_markers(msg).markers if m.action == Marker.ADD}
    faces, edges = markers[(ELEMENT_NS, 0)], markers[(ELEMENT_NS, 1)]
    assert (faces.type, edges.type) == (Marker.TRIANGLE_LIST, Marker.LINE_LIST)
    assert not any(m.type == Marker.CUBE for m in markers.values())
    assert 0.5 * _triangle_areas(faces.points).sum() == pytest.approx(elements.area.sum(), rel=1e-9)
    assert len(edges.points) == 2 * int(elements.cell_count.sum())
    first = np.array([[q.x, q.y, q.z] for q in edges.points[: 2 * elements.cell_count[0]: 2]])
    assert first == pytest.approx(elements.cell(0) + CELL_LIFT_M * elements.normals[0], abs=1e-15)


def test_an_empty_contact_set_clears_the_contact_markers():
    from hop_msgs.msg import ContactArray
    from visualization_msgs.msg import Marker

    from hop_sim.ros.scene_markers import contact_markers

    markers = contact_markers(ContactArray()).markers
    assert [m.action for m in markers] == [Marker.DELETEALL]


def test_the_layout_follows_the_rover_and_plots_fields_the_messages_have():
    from hop_msgs.msg import ContactArray, RoverState

    layout = json.loads((ROOT / "config" / "foxglove_layout.json").read_text())
    panels = layout["configById"]
    scene = panels["3D!hop"]
    assert scene["followTf"] == "base_link"
    assert set(scene["topics"]) == {"/terrain/markers", "/rover/marker", "/rover/trail",
                                    "/rover/contact_markers", "/rover/wheels"}
    paths = [p["value"] for key, panel in panels.items() if key.startswith("Plot!") for p in panel["paths"]]
    assert len(paths) == 9
    messages = {"/rover/state": RoverState(), "/rover/contacts": ContactArray()}
    for path in paths:
        topic, _, fields = path.partition(".")
        value = messages[topic]
        for name in fields.split("."):
            name, _, index = name.partition("[")
            value = getattr(value, name)
            if index:
                value = value[int(index.rstrip("]"))]
        assert isinstance(value, float), path


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.ros
def test_the_simulator_serves_the_view_itself_when_given_a_port_and_takes_it_down(ros_env, processes):
    port = _free_port()
    sim = processes.start([SIMULATOR, "--ros-args", "-p", f"live_view_port:={port}"], ros_env)
    # The view's URL line comes on the simulator's stderr (the view is its child).
    assert f"ws://127.0.0.1:{port}" in wait_for_line(sim, "hop view: ws://", timeout_s=60.0)
    assert listening_addresses(port) == [LOCALHOST_HEX]
    client = FoxgloveClient(f"ws://127.0.0.1:{port}")
    try:
        _wait_for_channels(client, {"/rover/state", "/tf", "/terrain/markers"}, 60.0)
    finally:
        client.close()
    sim.send_signal(2)
    assert sim.wait(timeout=30.0) == 0
    end = time.monotonic() + 15.0
    while listening_addresses(port) and time.monotonic() < end:
        time.sleep(0.2)
    assert listening_addresses(port) == []


@pytest.mark.ros
def test_a_live_view_port_out_of_range_is_one_line_and_exit_2(ros_env, processes):
    sim = processes.start([SIMULATOR, "--ros-args", "-p", "live_view_port:=70000"], ros_env)
    _out, err = sim.communicate(timeout=60.0)
    assert sim.returncode == 2
    assert err.strip().splitlines()[-1] == "simulator: live_view_port: must be a port, 0 .. 65535"
