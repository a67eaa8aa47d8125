"""Figures of one hop: the take-off time histories and the centre-of-mass path.

``takeoff_figure`` draws, from the brake's start to a little after take-off: the CoM speed and
the velocity's angle to the local ground (the angle only where the speed is above
``ANGLE_MIN_FRACTION`` of its peak: at rest it is the direction of a vanishing vector), the body
rates, the braked pair's wheel speed, the summed contact force and the deepest penetration;
contact shaded, take-off marked. In closed-form flights (``flights`` of the run) the states are
the flight's, sampled finely, not lines between solver steps. Beside them, the CoM path over the
whole run: distance from the start along the take-off heading against height, equal scales,
with take-off, each touchdown and the rest marked.
"""

from __future__ import annotations

import math
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend is chosen first)
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from hop_sim import files  # noqa: E402
from hop_sim.sim.hop import HopResult, takeoff_angle, up_direction  # noqa: E402

ANGLE_MIN_FRACTION = 0.02
FLIGHT_SAMPLES = 200       # per flight shown in the time histories
TIME_LABEL = "time since brake start (s)"


def _window_end(result: HopResult) -> float:
    """The time histories' end: a little after take-off (or the whole run without one)."""
    t = result.t
    if result.takeoff is None:
        return float(t[-1])
    return min(float(t[-1]), float(t[0]) + 1.5 * result.takeoff.time_s + 0.05)


def _samples(result: HopResult, flights, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """States up to ``t_end``: the solver's steps, and within each closed-form flight its own
    states at ``FLIGHT_SAMPLES`` instants instead."""
    t, y = result.t, result.y
    keep = t <= t_end
    times, states = [t[keep]], [y[:, keep]]
    for start, end, flight in flights:
        if start >= t_end or flight is None:
            continue
        grid = np.linspace(start, min(end, t_end), FLIGHT_SAMPLES)
        inside = (times[0] >= grid[0]) & (times[0] <= grid[-1])
        times[0], states[0] = times[0][~inside], states[0][:, ~inside]
        times.append(grid)
        states.append(flight.state(grid))
    t_all = np.concatenate(times)
    order = np.argsort(t_all, kind="stable")
    return t_all[order], np.concatenate(states, axis=1)[:, order]


def _path_axis(ax, result: HopResult) -> None:
    """Distance along the take-off heading against height, equal scales, events marked."""
    r0 = result.y[0:3, 0]
    heading = np.array([1.0, 0.0])
    if result.takeoff is not None and np.linalg.norm(result.takeoff.velocity_m_s[:2]) > 0:
        heading = np.asarray(result.takeoff.velocity_m_s[:2]) / np.linalg.norm(result.takeoff.velocity_m_s[:2])

    def along(r):
        r = np.asarray(r)
        return (r[..., 0] - r0[0]) * heading[0] + (r[..., 1] - r0[1]) * heading[1]

    ax.plot(along(result.y[0:3].T), result.y[2], color="C2", label="CoM")
    ax.plot(0.0, r0[2], "o", color="k", label="start")
    if result.takeoff is not None:
        ax.plot(along(result.takeoff.position_m), result.takeoff.position_m[2], "^", color="C3", label="take-off")
        landings = [a for a, _b in result.contact_intervals if a > result.takeoff.time_s]
        if landings:
            idx = np.searchsorted(result.t, landings).clip(0, len(result.t) - 1)
            ax.plot(along(result.y[0:3, idx].T), result.y[2, idx], "v", color="C0",
                    label=f"touchdowns ({len(landings)})")
    if result.settled is not None:
        ax.plot(along(result.settled.position_m), result.settled.position_m[2], "s", color="C4", label="rest")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("distance from the start along the take-off heading (m)")
    ax.set_ylabel("CoM height (m)")
    ax.set_title("centre-of-mass path, whole run (equal scales)")
    ax.legend(loc="best", fontsize="small")


def takeoff_figure(scenario, result: HopResult, flights=()) -> Figure:
    """The figure (see the module's text) of ``result``, a run of ``scenario``; ``flights``:
    the run's closed-form flights, ``(start, end, flight)`` (``HopRun.flights``)."""
    sim, cfg = scenario.simulation, scenario.config
    t_end = _window_end(result)
    t, y = _samples(result, flights, t_end)
    speed = np.linalg.norm(y[3:6], axis=0)
    angle = np.array([math.degrees(takeoff_angle(y[3:6, i], up_direction(sim.gravity, y[0:3, i])))
                      for i in range(len(t))])
    angle[speed < ANGLE_MIN_FRACTION * max(speed.max(), 1e-300)] = np.nan
    force, depth = np.zeros(len(t)), np.zeros(len(t))
    for i in range(len(t)):
        elements, f, _, _, _ = sim.contact_state(y[:, i])
        force[i] = np.linalg.norm(f)
        depth[i] = elements.depth.max() if len(elements) else 0.0
    wheel = np.array([scenario.brake.pair_speed(ti) for ti in t])
    mu = cfg["contact.friction_mu"]

    fig, axes = plt.subplots(3, 2, figsize=(12, 10), constrained_layout=True)
    ax = axes[0, 0]
    ax.plot(t, speed * 1e3, color="C0", label="CoM speed")
    ax.set_ylabel("CoM speed (mm/s)", color="C0")
    ax2 = ax.twinx()
    ax2.plot(t, angle, color="C1", label="velocity angle to the ground")
    ax2.axhline(math.degrees(math.atan2(1.0, mu)), color="C1", lw=0.8, ls=":", label=f"arccot mu = "
                f"{math.degrees(math.atan2(1.0, mu)):.2f} deg")
    ax2.set_ylabel("velocity angle to the ground (deg)", color="C1")
    ax2.legend(loc="lower right", fontsize="small")
    axes[0, 1].plot(t, y[10:13].T, label=["x", "y", "z"])
    axes[0, 1].set_ylabel("body rate, body axes (rad/s)")
    axes[0, 1].legend(loc="best", fontsize="small", title="axis")
    axes[1, 0].plot(t, wheel)
    axes[1, 0].set_ylabel(f"{scenario.brake.pair}-pair wheel speed relative to the shell (rad/s)")
    axes[1, 1].plot(t, force)
    axes[1, 1].set_ylabel("summed contact force (N)")
    axes[2, 0].plot(t, depth * 1e6)
    axes[2, 0].set_ylabel("deepest penetration (\N{MICRO SIGN}m)")
    for ax in (axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1], axes[2, 0]):
        ax.set_xlabel(TIME_LABEL)
        ax.set_xlim(t[0], t[-1])
        for start, end in result.contact_intervals:
            if start <= t[-1]:
                ax.axvspan(start, min(end, t[-1]), color="0.9", zorder=0)
        if result.takeoff is not None:
            ax.axvline(result.takeoff.time_s, color="k", lw=0.8, ls="--")
    _path_axis(axes[2, 1], result)
    handles = [Patch(color="0.9", label="in contact")]
    if result.takeoff is not None:
        handles.append(Line2D([], [], color="k", lw=0.8, ls="--", label=f"take-off, t = {result.takeoff.time_s:.4f} s"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles))
    fig.suptitle(_title(cfg, result))
    return fig


def _title(cfg: dict, result: HopResult) -> str:
    where = (f"{cfg['terrain.preset']} terrain (seed {cfg['terrain.seed']}), mu = {cfg['contact.friction_mu']:g}, "
             f"start ({cfg['start.x_m']:g}, {cfg['start.y_m']:g}) m, brake {cfg['brake.pair']} pair "
             f"beta = {cfg['brake.beta_rad_s2']:g} rad/s^2")
    to = result.takeoff
    if to is None:
        return f"no take-off: {where}"
    return (f"take-off on {where}\nv_h = {to.v_h_m_s * 1e3:.2f} mm/s, theta_h = {math.degrees(to.theta_h_rad):.2f} deg, "
            f"t = {to.time_s:.4f} s, {to.micro_contacts} micro-contacts")


def plot_takeoff(scenario, result: HopResult, path: str | pathlib.Path, flights=()) -> None:
    """Write ``takeoff_figure`` to ``path`` (PNG)."""
    fig = takeoff_figure(scenario, result, flights)
    files.save_figure(fig, path, dpi=110)
    plt.close(fig)
