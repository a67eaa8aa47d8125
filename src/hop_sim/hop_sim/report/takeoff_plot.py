"""Figures of one hop: the take-off time histories and the centre-of-mass path."""

from __future__ import annotations

import math
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend is chosen first)
import numpy as np  # noqa: E402

from hop_sim.sim.hop import HopResult, takeoff_angle, up_direction


def _window(result: HopResult) -> np.ndarray:
    """Sample indices from the brake start to a little after take-off (or the whole run)."""
    t = result.t
    if result.takeoff is None:
        return np.arange(len(t))
    t_end = t[0] + 1.5 * result.takeoff.time_s + 0.05
    return np.flatnonzero(t <= t_end)


def plot_takeoff(scenario, result: HopResult, path: str | pathlib.Path) -> None:
    sim = scenario.simulation
    idx = _window(result)
    t, y = result.t[idx], result.y[:, idx]
    speed = np.linalg.norm(y[3:6], axis=0)
    angle = np.array([math.degrees(takeoff_angle(y[3:6, i], up_direction(sim.gravity, y[0:3, i])))
                      for i in range(len(t))])
    force = np.zeros(len(t))
    depth = np.zeros(len(t))
    for i in range(len(t)):
        elements, f, _, _, _ = sim.contact_state(y[:, i])
        force[i] = np.linalg.norm(f)
        depth[i] = elements.depth.max() if len(elements) else 0.0
    wheel = np.array([scenario.brake.pair_speed(ti) for ti in t])

    fig, axes = plt.subplots(3, 2, figsize=(11, 9), constrained_layout=True)
    ax = axes[0, 0]
    ax.plot(t, speed * 1e3, color="C0")
    ax.set_ylabel("CoM speed (mm/s)", color="C0")
    ax2 = ax.twinx()
    ax2.plot(t, angle, color="C1")
    ax2.set_ylabel("velocity angle to ground (deg)", color="C1")
    axes[0, 1].plot(t, y[10:13].T)
    axes[0, 1].set_ylabel("body rate (rad/s)")
    axes[0, 1].legend(["x", "y", "z"], loc="best")
    axes[1, 0].plot(t, wheel)
    axes[1, 0].set_ylabel(f"{scenario.brake.pair}-pair wheel speed rel. shell (rad/s)")
    axes[1, 1].plot(t, force)
    axes[1, 1].set_ylabel("summed contact force (N)")
    axes[2, 0].plot(t, depth * 1e6)
    axes[2, 0].set_ylabel("max penetration (um)")
    for ax in (axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1], axes[2, 0]):
        ax.set_xlabel("time since brake start (s)")
        for start, end in result.contact_intervals:
            if start <= t[-1]:
                ax.axvspan(start, min(end, t[-1]), color="0.9", zorder=0)
        if result.takeoff is not None:
            ax.axvline(result.takeoff.time_s, color="k", lw=0.8, ls="--")
    path_ax = axes[2, 1]
    path_ax.plot(result.y[0], result.y[2], color="C2")
    path_ax.set_xlabel("CoM x (m)")
    path_ax.set_ylabel("CoM z (m)")
    path_ax.set_title("centre-of-mass path (whole run)")
    if result.takeoff is not None:
        to = result.takeoff
        fig.suptitle(f"take-off: v_h = {to.v_h_m_s * 1e3:.2f} mm/s, theta_h = "
                     f"{math.degrees(to.theta_h_rad):.2f} deg, t = {to.time_s:.4f} s, "
                     f"{to.micro_contacts} micro-contacts (grey: contact)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
