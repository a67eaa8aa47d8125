"""Centre-of-mass ballistic flight in a gravity model's frame: paper eq. 1 without contact.

In the terrain frame, spinning at ``Omega`` about the asteroid's centre of mass ``c``
(``gravity.spin_rad_s``, ``gravity.center_m``):

    r'' = g(r) - 2 Omega x r' - Omega x (Omega x (r - c))

integrated with ``solve_ivp`` (DOP853, rtol 1e-11) from a take-off state until the centre of
mass comes down through the height ``z_land`` above the terrain plane z = 0 (a terminal event
on ``z - z_land``, downward crossings only). This is the flight the shooting planner aims
(``hop_sim.control.planner``) and the truth ``benchmarks/bench_rotating.py`` measures eq. 31
against; it ignores the rover's size and attitude, which the rigid-body simulation
(``sim/hop.py``) keeps: that one ends a flight at the hull's first contact with the terrain.

The landing surface is the terrain's plane, as in the simulator, also on a spherical body: a
flight whose length is comparable to the body's radius lands on the tangent plane, not on the
sphere. In uniform gravity without spin the flight is the parabola, and for ``z_land`` equal
to the take-off height its horizontal range is eq. 31's ``v^2 sin(2 theta) / g``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from hop_sim.model.gravity import GravityModel

__all__ = ["Landing", "effective_acceleration", "fly"]

_RTOL = 1e-11
_ATOL = np.array([1e-12] * 3 + [1e-15] * 3)
_MAX_TIME_FACTOR = 20.0


@dataclass(frozen=True)
class Landing:
    """Where a ballistic flight comes down through its landing height (terrain frame)."""

    flight_time_s: float
    position_m: tuple[float, float, float]
    velocity_m_s: tuple[float, float, float]
    distance_m: float
    """Horizontal (x, y) distance from the take-off point, as ``hop.Touchdown`` measures it."""


def effective_acceleration(gravity: GravityModel, r: ArrayLike) -> NDArray[np.float64]:
    """Gravity plus the centrifugal acceleration ``-Omega x (Omega x (r - c))`` at ``r``: what a
    body at rest in the frame feels (m/s^2)."""
    r = np.asarray(r, dtype=float)
    spin = gravity.spin_rad_s
    lever = np.cross(spin, r - gravity.center_m)
    return gravity.acceleration(r) - np.cross(spin, lever)


def _rhs(gravity: GravityModel):
    wx, wy, wz = (float(w) for w in gravity.spin_rad_s)
    cx, cy, cz = (float(c) for c in gravity.center_m)
    w2 = wx * wx + wy * wy + wz * wz

    def fun(_t, s):
        x, y, z, vx, vy, vz = s.tolist()
        gx, gy, gz = gravity.acceleration(s[0:3]).tolist()
        dx, dy, dz = x - cx, y - cy, z - cz
        w_d = wx * dx + wy * dy + wz * dz
        # -2 Omega x v - Omega x (Omega x d) = -2 Omega x v + |Omega|^2 d - (Omega . d) Omega
        return np.array([
            vx, vy, vz,
            gx - 2.0 * (wy * vz - wz * vy) + w2 * dx - w_d * wx,
            gy - 2.0 * (wz * vx - wx * vz) + w2 * dy - w_d * wy,
            gz - 2.0 * (wx * vy - wy * vx) + w2 * dz - w_d * wz,
        ])
    return fun


def fly(position_m: ArrayLike, velocity_m_s: ArrayLike, gravity: GravityModel,
        landing_height_m: float | None = None, max_time_s: float | None = None) -> Landing | None:
    """Fly the centre of mass from ``position_m`` at ``velocity_m_s`` (terrain frame, velocity
    relative to it) until it comes down through ``z = landing_height_m``.

    ``landing_height_m=None`` lands at the take-off height (eq. 31's assumption).
    ``max_time_s=None`` allows 20 times the flight ``2 |v| / |g|`` of a vertical hop at that
    speed in the take-off point's effective gravity. Returns ``None`` when the flight does not
    come down within that time (it escapes, or orbits, or ``landing_height_m`` is above its
    apex). Raises ``RuntimeError`` if the integration fails.
    """
    r0 = np.asarray(position_m, dtype=float)
    v0 = np.asarray(velocity_m_s, dtype=float)
    z_land = float(r0[2]) if landing_height_m is None else float(landing_height_m)
    if max_time_s is None:
        g0 = float(np.linalg.norm(effective_acceleration(gravity, r0)))
        speed = float(np.linalg.norm(v0))
        max_time_s = _MAX_TIME_FACTOR * 2.0 * speed / g0 if g0 > 0.0 else math.inf
        if not math.isfinite(max_time_s) or max_time_s <= 0.0:
            return None

    def landed(_t, s):
        return s[2] - z_land
    landed.terminal = True
    landed.direction = -1.0

    sol = solve_ivp(_rhs(gravity), (0.0, max_time_s), np.concatenate([r0, v0]), method="DOP853",
                    rtol=_RTOL, atol=_ATOL, events=landed)
    if sol.status == -1:
        raise RuntimeError(f"ballistic flight integration failed: {sol.message}")
    if len(sol.t_events[0]) == 0:
        return None
    t_land = float(sol.t_events[0][0])
    end = sol.y_events[0][0]
    return Landing(flight_time_s=t_land, position_m=tuple(float(x) for x in end[0:3]),
                   velocity_m_s=tuple(float(v) for v in end[3:6]),
                   distance_m=float(math.hypot(end[0] - r0[0], end[1] - r0[1])))
