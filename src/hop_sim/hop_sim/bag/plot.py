"""``hop plot RUN.mcap``: a recording's hops over the terrain and its time histories (no ROS).

Read from the file alone (``bag.reader.RecordingFile``, decoded with the schemas stored in it):
``/rover/state`` (the trajectory and the time histories), ``/hop/takeoff`` and
``/hop/touchdown`` (the events), ``/terrain/markers`` (the rocks, the last array recorded).

Left, with equal scales: the CoM path seen from above over the rocks (their triangles as the
markers carry them), and from the side (distance from the first take-off along its heading
against height, rocks in profile). Right: speed, body rates, wheel speeds and contact element
count against simulation time. Take-offs, touchdowns and rests are marked in every panel.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend is chosen first)
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from hop_sim import files  # noqa: E402
from hop_sim.bag.errors import ReplayError  # noqa: E402
from hop_sim.bag.reader import Decoders, RecordingFile, _stamp_s  # noqa: E402

STATE_TOPIC, TAKEOFF_TOPIC, TOUCHDOWN_TOPIC, TERRAIN_TOPIC = (
    "/rover/state", "/hop/takeoff", "/hop/touchdown", "/terrain/markers")
TIME_LABEL = "simulation time (s)"
_TRIANGLE_LIST = 11    # visualization_msgs/Marker.TRIANGLE_LIST


@dataclass
class Recorded:
    """What the figure needs from a recording: states (time, position, velocity, body rates,
    wheel speeds, contact elements), events (time, position; kind for landings) and the rock
    triangles (T, 3, 3)."""

    path: pathlib.Path
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    position: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    body_rates: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    wheels: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    contacts: np.ndarray = field(default_factory=lambda: np.zeros(0))
    takeoffs: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)
    landings: list[tuple[float, np.ndarray, str]] = field(default_factory=list)
    rocks: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))


def _xyz(p) -> np.ndarray:
    return np.array([p.x, p.y, p.z])


def read(path: str | pathlib.Path) -> Recorded:
    """The states, events and rocks of a recording; ``ReplayError`` if it has no rover states,
    ``DamagedRecordingError`` (a ReplayError) for a damaged chunk or a message that does not decode."""
    decoders = Decoders(path)
    rows, out, markers = [], Recorded(pathlib.Path(path)), None
    with RecordingFile(path) as recording:
        for channel, schema, message in recording.messages():
            if channel.topic not in (STATE_TOPIC, TAKEOFF_TOPIC, TOUCHDOWN_TOPIC, TERRAIN_TOPIC) or schema is None:
                continue
            msg = decoders.decode(channel, schema, message)
            if msg is None:
                continue
            if channel.topic == STATE_TOPIC:
                rows.append((_stamp_s(msg.header), *_xyz(msg.pose.position), msg.twist.linear.x, msg.twist.linear.y,
                             msg.twist.linear.z, *_xyz(msg.body_rates), *msg.flywheel_speeds,
                             msg.contact_element_count))
            elif channel.topic == TAKEOFF_TOPIC:
                out.takeoffs.append((_stamp_s(msg.header), _xyz(msg.position), _xyz(msg.velocity)))
            elif channel.topic == TOUCHDOWN_TOPIC:
                out.landings.append((_stamp_s(msg.header), _xyz(msg.position),
                                     "rest" if msg.kind == 1 else "touchdown"))
            elif any(m.type == _TRIANGLE_LIST for m in msg.markers):
                markers = msg
    if not rows:
        raise ReplayError(f"{out.path}: no {STATE_TOPIC} messages to plot")
    data = np.array(sorted(rows))
    out.t, out.position, out.velocity = data[:, 0], data[:, 1:4], data[:, 4:7]
    out.body_rates, out.wheels, out.contacts = data[:, 7:10], data[:, 10:16], data[:, 16]
    if markers is not None:
        points = [np.array([[p.x, p.y, p.z] for p in m.points]) for m in markers.markers
                  if m.type == _TRIANGLE_LIST and len(m.points)]
        out.rocks = np.concatenate(points).reshape(-1, 3, 3) if points else out.rocks
    return out


def _heading(rec: Recorded) -> tuple[np.ndarray, np.ndarray]:
    """The side view's origin (the first take-off, else the first state) and horizontal unit heading."""
    if rec.takeoffs:
        _t, origin, velocity = rec.takeoffs[0]
        if np.linalg.norm(velocity[:2]) > 0:
            return origin, velocity[:2] / np.linalg.norm(velocity[:2])
        return origin, np.array([1.0, 0.0])
    return rec.position[0], np.array([1.0, 0.0])


def _mark_events(ax, rec: Recorded, project) -> None:
    """Take-offs, touchdowns and rests at their positions (``project``: 3-D to the axes' 2-D)."""
    kinds = (("take-off", "^", "C3", [p for _t, p, _v in rec.takeoffs]),
             ("touchdown", "v", "C0", [p for _t, p, k in rec.landings if k == "touchdown"]),
             ("rest", "s", "C4", [p for _t, p, k in rec.landings if k == "rest"]))
    for label, symbol, color, points in kinds:
        if points:
            xy = np.array([project(p) for p in points])
            ax.plot(xy[:, 0], xy[:, 1], symbol, color=color, ls="none", label=f"{label} ({len(points)})")


def _views(axes, rec: Recorded) -> None:
    top, side = axes
    origin, heading = _heading(rec)

    def along(p):
        p = np.asarray(p)
        return (p[..., 0] - origin[0]) * heading[0] + (p[..., 1] - origin[1]) * heading[1]

    if len(rec.rocks):
        top.add_collection(PolyCollection(rec.rocks[:, :, :2], facecolor="0.75", edgecolor="none", label="rocks"))
        side.add_collection(PolyCollection(np.stack([along(rec.rocks), rec.rocks[..., 2]], axis=-1),
                                           facecolor="0.75", edgecolor="none", label="rocks (profile)"))
    top.plot(rec.position[:, 0], rec.position[:, 1], color="C2", lw=1.0, label="CoM")
    side.plot(along(rec.position), rec.position[:, 2], color="C2", lw=1.0, label="CoM")
    side.axhline(0.0, color="0.45", lw=0.8, label="ground")
    _mark_events(top, rec, lambda p: p[:2])
    _mark_events(side, rec, lambda p: (along(p), p[2]))
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.set_title("from above (terrain frame)")
    side.set_xlabel("distance from the first take-off along its heading (m)")
    side.set_ylabel("CoM height (m)")
    heading_deg = round(math.degrees(math.atan2(heading[1], heading[0])), 1) + 0.0   # no "-0.0"
    side.set_title(f"from the side, heading {heading_deg:.1f} deg from +x")
    for ax in axes:
        ax.set_aspect("equal", adjustable="datalim")
        ax.autoscale_view()
        ax.legend(loc="best", fontsize="small")


def _histories(axes, rec: Recorded) -> None:
    speed, rates, wheels, contacts = axes
    speed.plot(rec.t, np.linalg.norm(rec.velocity, axis=1), color="C0")
    speed.set_ylabel("CoM speed (m/s)")
    rates.plot(rec.t, rec.body_rates, label=["x", "y", "z"])
    rates.set_ylabel("body rate, body axes (rad/s)")
    rates.legend(loc="best", fontsize="small", title="axis")
    wheels.plot(rec.t, rec.wheels, label=["+x", "-x", "+y", "-y", "+z", "-z"])
    wheels.set_ylabel("wheel speed relative to the shell (rad/s)")
    wheels.legend(loc="best", fontsize="small", ncols=2, title="wheel")
    contacts.step(rec.t, rec.contacts, where="post", color="C5")
    contacts.set_ylabel("contact elements")
    for ax in axes:
        ax.set_xlabel(TIME_LABEL)
        for t, _p, _v in rec.takeoffs:
            ax.axvline(t, color="C3", lw=0.8, ls="--")
        for t, _p, kind in rec.landings:
            if kind == "rest":
                ax.axvline(t, color="C4", lw=0.8, ls=":")


def recording_figure(path: str | pathlib.Path) -> Figure:
    """The figure of a recording (see the module's text)."""
    rec = read(path)
    fig = plt.figure(figsize=(14, 10), constrained_layout=True)
    grid = fig.add_gridspec(4, 2, width_ratios=(1.1, 1.0))
    _views((fig.add_subplot(grid[0:2, 0]), fig.add_subplot(grid[2:4, 0])), rec)
    _histories([fig.add_subplot(grid[i, 1]) for i in range(4)], rec)
    hops = len(rec.takeoffs)
    rests = [p for _t, p, k in rec.landings if k == "rest"]
    tail = f", last rest at ({rests[-1][0]:.3f}, {rests[-1][1]:.3f}) m" if rests else ""
    fig.suptitle(f"{rec.path.name}: {hops} hop{'s' if hops != 1 else ''}, {len(rec.t)} states over "
                 f"{rec.t[-1] - rec.t[0]:.1f} s of simulation time{tail}\n"
                 "dashed: take-off, dotted: at rest")
    return fig


def plot_recording(path: str | pathlib.Path, out: str | pathlib.Path) -> None:
    fig = recording_figure(path)
    files.save_figure(fig, out, dpi=110)
    plt.close(fig)
