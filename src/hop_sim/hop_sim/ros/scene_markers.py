"""What the live view draws beyond the simulator's own markers (``hop view``; README, "Live
view in Foxglove"): the centre of mass's trail, the contact elements and their forces, the
flywheels. Each is a visualization_msgs message, so a recording of the view's topics shows
what the live view showed.

- ``trail_segment``: one LINE_LIST segment (namespace ``trail``, a new id each) from the
  previous CoM to the new one, in ``terrain``; every message is two points, whatever the
  length of the trail.
- ``contact_markers``: the contact elements' cells (the polygons of area A_k of paper eq. 8
  that the simulator publishes with each element), filled (one TRIANGLE_LIST) and outlined
  (one LINE_LIST), and per element an arrow of its force F_n n + F_t. A cell lies in the plane
  through its element's centre, inside the overlap, within a penetration depth (micrometres)
  of the terrain's surface: it is drawn ``CELL_LIFT_M`` out along its normal so that it shows
  above the terrain through the translucent hull. An element published without its cell (a
  recording made before cells were published) is drawn as a thin square of its area, centred
  on its centre and normal to its normal.
- ``wheel_markers``: a disc (CYLINDER, z along the spin axis) in each flywheel frame, the
  braked pair in a highlight colour.

``Scene`` turns the simulator's messages into these, in order: the live view publishes what
it returns, and the recorder writes the same into its file at the log time of the message it
came from, so a recording shows what the live view showed whether or not a view ran.

Frames: ``terrain`` (z up) and the rover's frames of ``convert``; quaternions (x, y, z, w).
"""

from __future__ import annotations

import math
import time

import numpy as np
from geometry_msgs.msg import Point, Vector3
from numpy.typing import NDArray
from visualization_msgs.msg import Marker, MarkerArray

from hop_sim import config
from hop_sim.ros import names
from hop_sim.ros.convert import TERRAIN_FRAME, WHEEL_FRAMES, marker, point, quaternion

TRAIL_NS = "trail"
ELEMENT_NS, FORCE_NS = "contact_elements", "contact_forces"
WHEEL_NS = "flywheels"
TRAIL_WIDTH_M = 0.004
ELEMENT_THICKNESS_M = 0.0005
CELL_LIFT_M = 0.0005
CELL_COLOUR, CELL_EDGE_COLOUR = (0.2, 0.9, 0.3, 0.8), (0.05, 0.35, 0.1, 1.0)
CELL_EDGE_WIDTH_M = 0.0008
# Forces on the rover span from its weight in milligravity (~1e-3 N) to the brake's reaction
# (~10 N): one fixed scale would hide one end. The largest element force of each contact set
# is drawn this long, the others in proportion (``force_scale_m_per_n``).
LONGEST_ARROW_M = 0.1
ARROW_SHAFT_M, ARROW_HEAD_M = 0.003, 0.008
WHEEL_THICKNESS_M = 0.01
WHEEL_COLOUR = (0.6, 0.6, 0.65, 0.9)
BRAKED_COLOUR = (0.1, 0.8, 1.0, 1.0)
# Wheel frames named by pair: pair "x" is flywheel_px and flywheel_nx, and so on.
PAIR_OF_FRAME = {frame: frame[-1] for frame in WHEEL_FRAMES}


def delete_all(frame: str = TERRAIN_FRAME, ns: str = "") -> Marker:
    """DELETEALL: a viewer drops the markers it has from this topic (``ns`` is informative)."""
    m = Marker()
    m.header.frame_id = frame
    m.ns, m.action = ns, Marker.DELETEALL
    return m


def trail_segment(segment_id: int, start_m, end_m, stamp=None) -> Marker:
    """The CoM's path from ``start_m`` to ``end_m`` (terrain frame, m) as segment ``segment_id``."""
    m = marker(TERRAIN_FRAME, TRAIL_NS, segment_id, Marker.LINE_LIST, (1.0, 0.85, 0.2, 1.0), stamp)
    m.scale.x = TRAIL_WIDTH_M
    m.points = [point(start_m), point(end_m)]
    return m


def z_onto(normal) -> NDArray[np.float64]:
    """The unit quaternion (x, y, z, w) of the shortest rotation taking +z onto ``normal``."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    if n[2] < -1.0 + 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])      # half a turn about x
    q = np.array([-n[1], n[0], 0.0, 1.0 + n[2]])    # axis z x n, angle acos(n_z), half-angle form
    return q / np.linalg.norm(q)


def element_square(center_m, normal, area_m2: float, stamp, marker_id: int) -> Marker:
    """A square of area ``area_m2`` (side sqrt(A_k)) centred on ``center_m``, its plane normal
    to ``normal``: a CUBE ``ELEMENT_THICKNESS_M`` thick whose local z is the normal."""
    m = marker(TERRAIN_FRAME, ELEMENT_NS, marker_id, Marker.CUBE, (0.2, 0.9, 0.3, 0.8), stamp)
    side = float(np.sqrt(max(area_m2, 0.0)))
    m.pose.position = point(center_m)
    m.pose.orientation = quaternion(z_onto(normal))
    m.scale = Vector3(x=side, y=side, z=ELEMENT_THICKNESS_M)
    return m


def force_arrow(center_m, force_n, scale_m_per_n: float, stamp, marker_id: int) -> Marker:
    """An arrow from ``center_m`` along ``force_n``, ``scale_m_per_n`` m per newton."""
    m = marker(TERRAIN_FRAME, FORCE_NS, marker_id, Marker.ARROW, (1.0, 0.2, 0.2, 1.0), stamp)
    tip = np.asarray(center_m, dtype=float) + scale_m_per_n * np.asarray(force_n, dtype=float)
    m.points = [point(center_m), point(tip)]
    m.scale = Vector3(x=ARROW_SHAFT_M, y=ARROW_HEAD_M, z=0.0)
    return m


def element_forces(contacts) -> NDArray[np.float64]:
    """(N, 3) forces on the rover of a ContactArray's elements: F_n n + F_t (N, terrain frame)."""
    return np.array([[e.normal_force * e.normal.x + e.friction_force.x,
                      e.normal_force * e.normal.y + e.friction_force.y,
                      e.normal_force * e.normal.z + e.friction_force.z]
                     for e in contacts.elements]).reshape(-1, 3)


def force_scale_m_per_n(forces_n) -> float:
    """The arrow scale of one contact set: its largest force drawn ``LONGEST_ARROW_M`` long."""
    largest = float(np.max(np.linalg.norm(forces_n, axis=1), initial=0.0))
    return LONGEST_ARROW_M / largest if largest > 0.0 else 0.0


def cell_markers(cells, normals, stamp) -> list[Marker]:
    """The cells (each (m, 3), m >= 3, terrain frame) lifted along their ``normals``: the faces
    as one TRIANGLE_LIST (a fan per cell, both windings, so it shows from either side) and the
    edges as one LINE_LIST, ids 0 and 1 in ``ELEMENT_NS``."""
    faces = marker(TERRAIN_FRAME, ELEMENT_NS, 0, Marker.TRIANGLE_LIST, CELL_COLOUR, stamp)
    faces.scale = Vector3(x=1.0, y=1.0, z=1.0)
    edges = marker(TERRAIN_FRAME, ELEMENT_NS, 1, Marker.LINE_LIST, CELL_EDGE_COLOUR, stamp)
    edges.scale.x = CELL_EDGE_WIDTH_M
    for cell, normal in zip(cells, normals):
        corners = [point(c) for c in np.asarray(cell) + CELL_LIFT_M * np.asarray(normal)]
        for j in range(1, len(corners) - 1):
            faces.points += [corners[0], corners[j], corners[j + 1], corners[0], corners[j + 1], corners[j]]
        for j, corner in enumerate(corners):
            edges.points += [corner, corners[(j + 1) % len(corners)]]
    return [faces, edges]


def contact_markers(contacts) -> MarkerArray:
    """The contact set of a ContactArray as markers: DELETEALL (the element count changes from
    one set to the next; an empty set clears the view), the cells (``cell_markers``), a square
    (ids 2 on in ``ELEMENT_NS``) for each element without a cell, and per element its force
    arrow (id k in ``FORCE_NS``)."""
    stamp = contacts.header.stamp
    forces = element_forces(contacts)
    scale = force_scale_m_per_n(forces)
    out = MarkerArray(markers=[delete_all(ns=ELEMENT_NS)])
    cells, cell_normals = [], []
    for k, (e, f) in enumerate(zip(contacts.elements, forces)):
        center = (e.center.x, e.center.y, e.center.z)
        normal = (e.normal.x, e.normal.y, e.normal.z)
        if len(e.cell) >= 3:
            cells.append([(q.x, q.y, q.z) for q in e.cell])
            cell_normals.append(normal)
        else:
            out.markers.append(element_square(center, normal, e.area, stamp, 2 + k))
        out.markers.append(force_arrow(center, f, scale, stamp, k))
    if cells:
        out.markers += cell_markers(cells, cell_normals, stamp)
    return out


def hull_reach_m(hull_points) -> dict[str, float]:
    """How far the hull reaches along each wheel frame's z (+x, -x, ...: base_link axes), m;
    ``hull_points`` (N, 3) in base_link, the vertices of /rover/marker."""
    p = np.asarray(hull_points, dtype=float).reshape(-1, 3)
    axes = {"px": p[:, 0], "nx": -p[:, 0], "py": p[:, 1], "ny": -p[:, 1], "pz": p[:, 2], "nz": -p[:, 2]}
    return {f"flywheel_{side}": float(values.max(initial=0.0)) for side, values in axes.items()}


def wheel_markers(braked_pair: str, diameter_m: float, reach_m: dict[str, float]) -> MarkerArray:
    """The six flywheels, each a disc ``diameter_m`` wide in its frame, locked to it; the pair
    ``braked_pair`` ("x", "y" or "z") in ``BRAKED_COLOUR``. The wheels' positions are not part
    of the model (their frames sit at the CoM), so each disc is drawn where its axis leaves the
    hull (``reach_m``, from ``hull_reach_m``), outside the opaque hull where it shows."""
    out = MarkerArray()
    for i, frame in enumerate(WHEEL_FRAMES):
        colour = BRAKED_COLOUR if PAIR_OF_FRAME[frame] == braked_pair else WHEEL_COLOUR
        m = marker(frame, WHEEL_NS, i, Marker.CYLINDER, colour)
        m.frame_locked = True
        m.text = frame
        m.pose.position = Point(x=0.0, y=0.0, z=reach_m.get(frame, 0.0) + 0.5 * WHEEL_THICKNESS_M)
        m.scale = Vector3(x=diameter_m, y=diameter_m, z=WHEEL_THICKNESS_M)
        out.markers.append(m)
    return out


# What the scene reads (topic: type) and what it draws (topic: (type, QoS depth kept)).
SCENE_INPUTS = {names.ROVER_STATE: "hop_msgs/msg/RoverState", names.ROVER_CONTACTS: "hop_msgs/msg/ContactArray",
                names.HOP_TAKEOFF: "hop_msgs/msg/TakeoffEvent", names.ROVER_MARKER: "visualization_msgs/msg/Marker"}
SCENE_OUTPUTS = {names.ROVER_TRAIL: "visualization_msgs/msg/Marker",
                 names.ROVER_CONTACT_MARKERS: "visualization_msgs/msg/MarkerArray",
                 names.ROVER_WHEELS: "visualization_msgs/msg/MarkerArray"}
# The simulator parameters the wheels are drawn with, until a take-off names the braked pair.
SIMULATOR_PARAMETERS = ("rover.flywheels.diameter_m", "brake.pair")


class Scene:
    """The trail, contact markers and wheels of a stream of the simulator's messages.

    ``feed(topic, msg)`` takes a message of ``SCENE_INPUTS`` and returns the ``(topic, msg)``
    pairs to publish: a trail segment per state that moved (a DELETEALL when time goes back,
    after a reset), the contact markers per ContactArray, the wheels when the hull arrives
    (they sit on it) or a take-off brakes another pair. ``wheels`` is the wheels as they are
    now, to publish first; ``simulator_parameters`` sets the wheel diameter and, before any
    take-off, the braked pair, from the simulator's parameters (defaults until then).
    """

    def __init__(self) -> None:
        self._trail: tuple[int, tuple[float, float, float]] | None = None
        self._segments = 0
        self._diameter_m = config.DEFAULTS["rover.flywheels.diameter_m"]
        self._pair = config.DEFAULTS["brake.pair"]
        self._pair_from_takeoff = False
        self._reach_m: dict[str, float] = {}

    def wheels(self) -> list[tuple[str, MarkerArray]]:
        return [(names.ROVER_WHEELS, wheel_markers(self._pair, self._diameter_m, self._reach_m))]

    def simulator_parameters(self, diameter_m: float, pair: str) -> list[tuple[str, MarkerArray]]:
        if diameter_m > 0.0:
            self._diameter_m = diameter_m
        if pair and not self._pair_from_takeoff:
            self._pair = pair
        return self.wheels()

    def feed(self, topic: str, msg) -> list[tuple[str, object]]:
        if topic == names.ROVER_STATE:
            return self._state(msg)
        if topic == names.ROVER_CONTACTS:
            return [(names.ROVER_CONTACT_MARKERS, contact_markers(msg))]
        if topic == names.HOP_TAKEOFF:
            self._pair_from_takeoff = True
            if msg.command.wheel_pair == self._pair:
                return []
            self._pair = msg.command.wheel_pair
            return self.wheels()
        if topic == names.ROVER_MARKER:
            self._reach_m = hull_reach_m([(q.x, q.y, q.z) for q in msg.points])
            return self.wheels()
        return []

    def _state(self, msg) -> list[tuple[str, Marker]]:
        t_ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        p = msg.pose.position
        here = (p.x, p.y, p.z)
        out = []
        if self._trail is not None and t_ns < self._trail[0]:
            out.append((names.ROVER_TRAIL, delete_all(ns=TRAIL_NS)))
        elif self._trail is not None and here != self._trail[1]:
            self._segments += 1
            out.append((names.ROVER_TRAIL, trail_segment(self._segments, self._trail[1], here, msg.header.stamp)))
        self._trail = (t_ns, here)
        return out


class ParameterQuery:
    """Asks the simulator for ``SIMULATOR_PARAMETERS`` once it answers (``poll`` from a timer)
    and hands the values to ``on_answer(diameter_m, pair)``, once. Unanswered for ``retry_s``,
    the question is asked again, the earlier ones left open (the first answer is taken): one
    sent while discovery has matched only half of the service's endpoints is lost, and asking
    has no side effects. At most ``MAX_OPEN`` stay open."""

    MAX_OPEN = 4

    def __init__(self, node, on_answer, retry_s: float = 1.0) -> None:
        from rcl_interfaces.srv import GetParameters

        self._request = GetParameters.Request(names=list(SIMULATOR_PARAMETERS))
        self._client = node.create_client(GetParameters, f"{names.SIMULATOR}/get_parameters")
        self._on_answer = on_answer
        self._retry_s = retry_s
        self._open: list = []
        self._asked_at = -math.inf
        self._answered_once = False

    def poll(self) -> None:
        if self._answered_once or time.monotonic() - self._asked_at < self._retry_s:
            return
        if not self._client.service_is_ready():
            return
        if len(self._open) >= self.MAX_OPEN:
            self._client.remove_pending_request(self._open.pop(0))
        self._asked_at = time.monotonic()
        future = self._client.call_async(self._request)
        self._open.append(future)
        future.add_done_callback(self._answered)

    def _answered(self, future) -> None:
        response = future.result()
        if self._answered_once or response is None or len(response.values) != len(SIMULATOR_PARAMETERS):
            return
        self._answered_once = True
        for other in self._open:
            if other is not future and not other.done():
                self._client.remove_pending_request(other)
        diameter, pair = response.values
        self._on_answer(diameter.double_value, pair.string_value)
