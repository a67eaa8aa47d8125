"""Core results <-> ROS messages: the one place hop_sim's values become hop_msgs and back."""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Quaternion, TransformStamped, Vector3
from hop_msgs.msg import BrakeCommand as BrakeCommandMsg
from hop_msgs.msg import ContactArray, ContactElement, RoverState, TakeoffEvent, TouchdownEvent
from nav_msgs.msg import Odometry
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker

from hop_sim.model.attitude import rotation_matrix
from hop_sim.model.flywheel import BrakeCommand
from hop_sim.sim.hop import Takeoff, Touchdown

TERRAIN_FRAME = "terrain"
BODY_FRAME = "base_link"
HULL_FRAME = "hull"
# One frame per flywheel, named by its body axis and side (wheel order of RoverState's
# flywheel_speeds: +x, -x, +y, -y, +z, -z).
WHEEL_FRAMES = ("flywheel_px", "flywheel_nx", "flywheel_py", "flywheel_ny", "flywheel_pz", "flywheel_nz")


def stamp(t_s: float) -> Time:
    sec = math.floor(t_s)
    return Time(sec=int(sec), nanosec=min(int(round((t_s - sec) * 1e9)), 999_999_999))


def seconds(t: Time) -> float:
    return t.sec + 1e-9 * t.nanosec


def point(v) -> Point:
    return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def vector(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def rover_state(t_s: float, y: np.ndarray, wheel_speeds: np.ndarray, element_count: int,
                phase: int, spin_rad_s=(0.0, 0.0, 0.0)) -> RoverState:
    """The state ``y`` as a RoverState: the twist relative to the terrain frame (which spins at
    ``spin_rad_s``, terrain components), as the pose moves; ``body_rates`` the shell's
    inertial rate in base_link, as a gyro on board measures it."""
    rot = rotation_matrix(y[6:10])
    msg = RoverState()
    msg.header.stamp = stamp(t_s)
    msg.header.frame_id = TERRAIN_FRAME
    msg.child_frame_id = BODY_FRAME
    msg.pose.position = point(y[0:3])
    msg.pose.orientation = Quaternion(x=float(y[6]), y=float(y[7]), z=float(y[8]), w=float(y[9]))
    msg.twist.linear = vector(y[3:6])
    msg.twist.angular = vector(rot @ y[10:13] - np.asarray(spin_rad_s, dtype=float))
    msg.body_rates = vector(y[10:13])
    msg.flywheel_speeds = [float(w) for w in wheel_speeds]
    msg.in_contact = element_count > 0
    msg.contact_element_count = int(element_count)
    msg.phase = phase
    return msg


def odometry(state: RoverState) -> Odometry:
    """nav_msgs/Odometry for standard tools: the twist relative to the terrain frame, in the
    child frame (base_link), per its docs."""
    msg = Odometry()
    msg.header = state.header
    msg.child_frame_id = state.child_frame_id
    msg.pose.pose = state.pose
    q = state.pose.orientation
    rot = rotation_matrix([q.x, q.y, q.z, q.w])
    v = state.twist.linear
    msg.twist.twist.linear = vector(rot.T @ np.array([v.x, v.y, v.z]))
    w = state.twist.angular
    msg.twist.twist.angular = vector(rot.T @ np.array([w.x, w.y, w.z]))
    return msg


def contact_array(t_s: float, elements, force, moment, normal_force, friction_force) -> ContactArray:
    msg = ContactArray()
    msg.header.stamp = stamp(t_s)
    msg.header.frame_id = TERRAIN_FRAME
    for k in range(len(elements)):
        cell = [] if elements.cells is None else [Point(x=x, y=y, z=z) for x, y, z in elements.cell(k).tolist()]
        msg.elements.append(ContactElement(
            center=point(elements.centers[k]), normal=vector(elements.normals[k]),
            normal_force=float(normal_force[k]), friction_force=vector(friction_force[k]),
            penetration=float(elements.depth[k]), area=float(elements.area[k]),
            terrain_body_id=int(elements.body_id[k]), cell=cell))
    msg.total_force = vector(force)
    msg.total_torque = vector(moment)
    return msg


def brake_command_msg(brake: BrakeCommand) -> BrakeCommandMsg:
    return BrakeCommandMsg(wheel_pair=brake.pair, omega_f0=float(brake.omega_f0_rad_s),
                           beta=float(brake.beta_rad_s2), t_c=float(brake.t_c_s))


def brake_command(msg: BrakeCommandMsg, t_start_s: float) -> BrakeCommand:
    """A validated core command; raises ValueError naming the field."""
    return BrakeCommand(pair=msg.wheel_pair, omega_f0_rad_s=msg.omega_f0, beta_rad_s2=msg.beta,
                        t_c_s=msg.t_c, t_start_s=t_start_s)


def takeoff_event(hop_id: int, brake: BrakeCommand, takeoff: Takeoff) -> TakeoffEvent:
    msg = TakeoffEvent()
    msg.header.stamp = stamp(brake.t_start_s + takeoff.time_s)
    msg.header.frame_id = TERRAIN_FRAME
    msg.hop_id = hop_id
    msg.position = point(takeoff.position_m)
    msg.velocity = vector(takeoff.velocity_m_s)
    msg.v_h = takeoff.v_h_m_s
    msg.theta_h = takeoff.theta_h_rad
    msg.takeoff_time = takeoff.time_s
    msg.micro_contacts = takeoff.micro_contacts
    msg.command = brake_command_msg(brake)
    return msg


def touchdown_event(hop_id: int, kind: int, brake: BrakeCommand, event: Touchdown,
                    takeoff: Takeoff | None, bounces: int) -> TouchdownEvent:
    msg = TouchdownEvent()
    msg.header.stamp = stamp(brake.t_start_s + event.time_s)
    msg.header.frame_id = TERRAIN_FRAME
    msg.hop_id = hop_id
    msg.kind = kind
    msg.position = point(event.position_m)
    start = takeoff.position_m if takeoff is not None else event.position_m
    msg.takeoff_position = point(start)
    msg.distance = event.distance_m
    msg.flight_time = event.time_s - (takeoff.time_s if takeoff is not None else event.time_s)
    msg.bounces = bounces
    return msg


def marker(frame: str, ns: str, marker_id: int, kind: int, rgba, stamp=None) -> Marker:
    """A marker to ADD in ``frame``, namespace ``ns``, of ``kind``, one colour ``rgba``, identity pose."""
    m = Marker()
    m.header.frame_id = frame
    if stamp is not None:
        m.header.stamp = stamp
    m.ns, m.id, m.type, m.action = ns, marker_id, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.color.r, m.color.g, m.color.b, m.color.a = rgba
    return m


def hull_marker(hull) -> Marker:
    """The rover as a triangle list in its own frame, ``base_link``, locked to it: a viewer
    moves it with /tf, so it is published once. Translucent, so that the contact cells under
    it show."""
    m = marker(BODY_FRAME, "rover", 0, Marker.TRIANGLE_LIST, (0.9, 0.6, 0.1, 0.6))
    m.frame_locked = True
    m.scale = Vector3(x=1.0, y=1.0, z=1.0)
    vertices = hull.vertices
    for face in hull.faces:
        for i in range(1, len(face) - 1):
            for j in (face[0], face[i], face[i + 1]):
                m.points.append(point(vertices[j]))
    return m


def quaternion(q) -> Quaternion:
    return Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def body_transform(state: RoverState) -> TransformStamped:
    """terrain -> base_link at the state's instant: the pose of /rover/state and /rover/odom."""
    tf = TransformStamped()
    tf.header = state.header
    tf.child_frame_id = state.child_frame_id
    p = state.pose.position
    tf.transform.translation = Vector3(x=p.x, y=p.y, z=p.z)
    tf.transform.rotation = state.pose.orientation
    return tf


def static_transforms(com_offset_m) -> TFMessage:
    """The rover's fixed frames below base_link (the centre of mass): ``hull`` (the frame the
    hull vertices are given in, at ``-com_offset`` from the CoM) and one frame per flywheel,
    z along its spin axis (+ or - body axis). The wheels' positions do not enter the dynamics
    (only their axes do), so their frames sit at the CoM."""
    msg = TFMessage()
    hull = TransformStamped()
    hull.header.frame_id = BODY_FRAME
    hull.child_frame_id = HULL_FRAME
    offset = -np.asarray(com_offset_m, dtype=float)
    hull.transform.translation = vector(offset)
    hull.transform.rotation.w = 1.0
    msg.transforms.append(hull)
    half = math.sqrt(0.5)
    # Rotations taking a frame's z onto +x, -x, +y, -y, +z, -z of base_link.
    rotations = ((0.0, half, 0.0, half), (0.0, -half, 0.0, half), (-half, 0.0, 0.0, half),
                 (half, 0.0, 0.0, half), (0.0, 0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0))
    for name, q in zip(WHEEL_FRAMES, rotations):
        wheel = TransformStamped()
        wheel.header.frame_id = BODY_FRAME
        wheel.child_frame_id = name
        wheel.transform.rotation = quaternion(q)
        msg.transforms.append(wheel)
    return msg
