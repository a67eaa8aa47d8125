"""Exact free flight of the rover between contacts (paper eqs. 1, 4, 5).

When it applies
---------------
Uniform gravity ``g`` in a frame that does not spin (``gravity.UniformGravity``; point-mass
gravity, possibly spinning, below: ``PointMassFlight``), no contact,
isotropic inertia ``I = I0 1`` (the homogeneous cube's), and wheel speeds constant relative
to the shell (the brake piece in force accelerates nothing: before the brake, after its
release or lock-up). Then ``h_f = I_f omega_f`` is constant in body axes and the equations
``dynamics.rhs`` integrates reduce to

    r'' = g,        I0 w' = -w x (I0 w) - w x h_f = I0 (n x w),        R' = R [w]x

with ``n = h_f / I0`` (rad/s, body axes), since ``w x (I0 w) = 0``. Their solution:

    r(t) = r0 + v0 t + g t^2 / 2
    w(t) = exp(t [n]x) w0                   w turns about +n at |n| = |h_f| / I0
    R(t) = R0 exp(t [w0 + n]x) exp(-t [n]x)
    q(t) = q0 (x) q(t (w0 + n)) (x) q(-t n)      (rotation-vector quaternions, Hamilton)

Check: with A = exp(t [a]x), B = exp(-t [n]x), R = R0 A B gives
``R^T R' = B^T [a]x B - [n]x = [B^T a - n]x``, and for ``a = w0 + n``,
``B^T a - n = exp(t [n]x) w0 + n - n = w(t)``. The angular momentum
``R (I0 w + h_f) = I0 R0 A B B^T (w0 + n) = I0 R0 (w0 + n)`` is constant, as it must be. This
is the same model, solved exactly: not an approximation of it. ``tests/sim/test_flight.py``
checks it against DOP853 at rtol 1e-13.

In the paper's hop the braked y pair still spins at ~518 rad/s relative to the shell, so
``|n| ~ 78 rad/s``: an integrator must resolve that nutation over a flight of ~600 s, the
closed form does not.

Point-mass gravity (``PointMassFlight``)
----------------------------------------
In ``gravity.PointMassGravity``, in a frame spinning at ``Omega`` about ``c``, with the same
rover (isotropic, wheels not accelerating), the rotation is still torque-free (gravity
torque is neglected): ``omega``, the shell's inertial rate in body components, obeys the
same ``I0 w' = I0 (n x w)`` whatever the frame, so ``w(t) = exp(t [n]x) w0`` as above, and
the *inertial* attitude is ``R0 exp(t [w0 + n]x) exp(-t [n]x)``. Convention: the inertial
frame is the one that coincides with the spinning frame at the flight's start ``t0``; it
sees the spinning frame turned by ``exp(tau [Omega]x)`` at ``tau = t - t0``, so the
attitude in the spinning frame (what ``y[6:10]`` holds) is

    R(tau) = exp(-tau [Omega]x) R0 exp(tau [w0 + n]x) exp(-tau [n]x)
    q(tau) = q(-tau Omega) (x) q0 (x) q(tau (w0 + n)) (x) q(-tau n)

Check against ``dynamics.rhs``: with ``E = exp(-tau [Omega]x)`` and ``R = E R_i``,
``R^T R' = -R_i^T [Omega]x R_i + R_i^T R_i' = [w - R_i^T Omega]x``, and ``R^T Omega =
R_i^T E^T Omega = R_i^T Omega``: that is ``[omega_rel]x``, ``omega_rel = omega - R^T Omega``,
the rate ``dynamics.rhs`` turns the quaternion with. ``tests/sim/test_flight.py`` checks it in
Ryugu's field against DOP853 at rtol 1e-13.

The centre of mass has no closed form: its 6-D equation (``ballistic._rhs``, eq. 1 without
contact) is integrated by DOP853 at rtol 1e-12 with dense output, a step at a time as the
event search asks for later times (a few hundred evaluations for a flight of minutes). The
search and the sampling take the same bounds, now from the integrated path. Over the span
integrated so far, on a grid of spacing ``h`` (8 points per DOP853 step), the centre of
mass' speed, distance from ``c`` and so on are known at the grid points; between them
they move by at most ``S h`` (speed bound ``S``) or ``A h`` (acceleration bound ``A``), where

    A = GM / d_min^2 + |Omega|^2 d_max + 2 |Omega| S

(gravity at the smallest distance from ``c``, centrifugal, Coriolis), with ``d_min, d_max``
the grid's extremes widened by ``S h``. ``S`` must satisfy ``S > max_grid |v| + A(S) h``:
found by iteration and checked, strictly, after a 1 % margin (by continuity, the speed can
then never reach ``S``); where that fails the flight is left to the integrator. From them,
over a piece ``[a, b]``: the centre of mass' speed is at most ``(|v(a)| + |v(b)| + A (b -
a)) / 2`` (and ``S``); its height at least ``min(z(a), z(b)) - max(a_z, 0) (b - a)^2 / 8``,
``a_z`` a bound from above on its vertical acceleration (``_bounds``; negative, so the
bound is the ends' minimum as in uniform gravity, where gravity beats the vertical parts of
the centrifugal and Coriolis terms: at the poles, where those vanish, and at Ryugu's and
Bennu's equators); its horizontal path
sags by at most ``A_xy (b - a)^2 / 8`` from the chord. A hull point adds the rotation relative
to the frame, ``|w - R^T Omega| <= |w| + |Omega|``: speed ``(|w| + |Omega|) rho`` and
acceleration ``rho ((|w| + |Omega|)^2 + |n x w|)`` (centripetal, Coriolis-like cross term,
nutation). These bounds hold for the integrated path, whose own error is ~1e-11 m over a
flight of minutes: a contact shallower than that is as uncertain here as in the integrator.

The apex is the first time ``v . up`` turns non-positive, ``up = -g(r) / |g(r)|`` as in
``hop.up_direction`` (the radial direction from ``c``, not the effective gravity's):
its sign change is found on the grid of each step and refined by ``brentq`` on the dense
output. The search stops at the flight's *horizon*, the end of the first DOP853 step at
which the centre of mass is two hull radii under ``z = 0`` (``PointMassFlight.reach``):
the point mass sits under the terrain (``R`` metres down, the 1/r^2 singularity with it), so
the path is not followed further down. ``flight_events.first_contact`` that finds no
touchdown before the horizon, when asked for a later end, raises ``FlightUnresolved`` (the
integrator takes the flight; on a terrain based on the plane ``z = 0``, which every terrain
here is, the gap at the horizon is negative, so this does not happen), and
``flight_events.clearance_time`` looks no further.

The events of a flight (touchdown, apex, clearance) and its sampling are located on these
solutions by ``flight_events.py``.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import DOP853
from scipy.optimize import brentq

from hop_sim.errors import HopError
from hop_sim.model.attitude import quat_from_rotvec, rotation_matrix
from hop_sim.model.gravity import GravityModel, PointMassGravity, UniformGravity
from hop_sim.model.rover import RoverModel
from hop_sim.sim.ballistic import _rhs as _com_rhs
from hop_sim.sim.dynamics import STATE_SIZE, BrakeLaw, wheel_momentum

__all__ = ["FLOOR_RADII", "FlightUnresolved", "FreeFlight", "PointMassFlight"]

# Inertia counts as isotropic within this relative spread; beyond it w x (I w) is not zero.
_ISOTROPY_RTOL = 1e-12

# Point-mass flights: the centre of mass' integration (DOP853) and the horizon (see
# PointMassFlight.reach). DOP853's own error over a 300 s Ryugu flight at these tolerances
# is ~1e-11 m (tests/sim/test_flight.py).
_COM_RTOL = 1e-12
_COM_ATOL = np.array([1e-14] * 3 + [1e-16] * 3)
_COM_MAX_SPAN_S = 1e9
_COM_MAX_STEPS = 100_000
# Points per DOP853 step on which the bounds and the apex are evaluated.
_COM_SUBSAMPLES = 8
FLOOR_RADII = 2.0
"""The horizon of a point-mass flight: its centre of mass this many hull radii below z = 0,
the whole hull under it (``PointMassFlight.reach``)."""


class FlightUnresolved(HopError, RuntimeError):
    """The closed-form event search cannot settle this flight: leave it to the integrator."""


def _quat_mul(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hamilton product ``p (x) q`` of scalar-last quaternions (broadcast over ``(..., 4)``):
    ``R(p (x) q) = R(p) R(q)``."""
    px, py, pz, pw = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qx, qy, qz, qw = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw,
                     pw * qw - px * qx - py * qy - pz * qz], axis=-1)


def _rotation_about(rotvec: NDArray[np.float64]) -> NDArray[np.float64]:
    """``exp([rotvec]x)`` (3, 3), by Rodrigues' formula."""
    x, y, z = rotvec.tolist()
    angle = math.sqrt(x * x + y * y + z * z)
    if angle == 0.0:
        return np.eye(3)
    x, y, z = x / angle, y / angle, z / angle
    c, s = math.cos(angle), math.sin(angle)
    k = 1.0 - c
    return np.array([[c + k * x * x, k * x * y - s * z, k * x * z + s * y],
                     [k * x * y + s * z, c + k * y * y, k * y * z - s * x],
                     [k * x * z - s * y, k * y * z + s * x, c + k * z * z]])


@nb.njit(cache=True, nogil=True)
def _turned(rot, x, y, z):
    """``rot @ exp([(x, y, z)]x)`` (3, 3): ``_rotation_about``'s matrix, applied on the right."""
    angle = math.sqrt(x * x + y * y + z * z)
    if angle == 0.0:
        return rot.copy()
    x, y, z = x / angle, y / angle, z / angle
    c, s = math.cos(angle), math.sin(angle)
    k = 1.0 - c
    turn = np.empty((3, 3))
    turn[0, 0], turn[0, 1], turn[0, 2] = c + k * x * x, k * x * y - s * z, k * x * z + s * y
    turn[1, 0], turn[1, 1], turn[1, 2] = k * x * y + s * z, c + k * y * y, k * y * z - s * x
    turn[2, 0], turn[2, 1], turn[2, 2] = k * x * z - s * y, k * y * z + s * x, c + k * z * z
    out = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = rot[i, 0] * turn[0, j] + rot[i, 1] * turn[1, j] + rot[i, 2] * turn[2, j]
    return out


@nb.njit(cache=True, nogil=True)
def _flight_vertices(tau, rot0, spin, nutation, r0, v0, g, hull):
    """``FreeFlight.vertices`` (compiled: the touchdown search places the hull at every
    evaluation of the gap): ``hull @ R(tau).T + r(tau)``, ``R(tau) = rot0 exp(tau [spin]x)
    exp(-tau [nutation]x)``, ``r(tau) = r0 + v0 tau + g tau^2 / 2``."""
    rot = _turned(_turned(rot0, tau * spin[0], tau * spin[1], tau * spin[2]),
                  -tau * nutation[0], -tau * nutation[1], -tau * nutation[2])
    out = np.empty(hull.shape)
    for a in range(3):
        com = r0[a] + v0[a] * tau + 0.5 * g[a] * tau * tau
        for i in range(hull.shape[0]):
            out[i, a] = hull[i, 0] * rot[a, 0] + hull[i, 1] * rot[a, 1] + hull[i, 2] * rot[a, 2] + com
    return out


def _torque_free(q0: NDArray[np.float64], w0: NDArray[np.float64], n: NDArray[np.float64],
                 tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The torque-free rotation ``tau`` seconds from ``(q0, w0)``: the inertial attitude
    quaternions (4, len(tau)) ``q0 (x) q(tau (w0 + n)) (x) q(-tau n)`` and the body rates
    (3, len(tau)) ``exp(tau [n]x) w0``."""
    spin = quat_from_rotvec(tau[:, None] * (w0 + n))
    unspin = quat_from_rotvec(-tau[:, None] * n)
    q = _quat_mul(_quat_mul(q0, spin), unspin).T
    rate = float(np.linalg.norm(n))
    if rate == 0.0:
        w = np.broadcast_to(w0[:, None], (3, len(tau)))
    else:
        # Rodrigues: w0 turned about n by |n| tau.
        axis = n / rate
        along = axis * (axis @ w0)
        across = w0 - along
        angle = rate * tau
        w = (along[:, None] + np.cos(angle) * across[:, None]
             + np.sin(angle) * np.cross(axis, across)[:, None])
    return q, w


@dataclass(frozen=True, eq=False)
class FreeFlight:
    """The closed-form flight from state ``y0`` (13,) at time ``t0_s``.

    ``gravity_m_s2`` is the uniform field (terrain frame), ``nutation_rad_s`` the vector
    ``n = h_f / I0`` (body axes). Build it with ``FreeFlight.start``. ``state`` takes times on
    the run's clock; the methods the event search calls take ``tau``, the time since
    ``t0_s``, which keeps its digits near the start of a flight late in a run.
    """

    t0_s: float
    y0: NDArray[np.float64]
    gravity_m_s2: NDArray[np.float64]
    nutation_rad_s: NDArray[np.float64]

    def __post_init__(self) -> None:
        # What the event search asks for at every piece, taken once: the start attitude as a
        # matrix, the rates it turns with, and the parabola's coefficients as floats.
        w0, n = self.y0[10:13], self.nutation_rad_s
        object.__setattr__(self, "_rot0", rotation_matrix(self.y0[6:10]))
        object.__setattr__(self, "_spin", np.ascontiguousarray(w0 + n))
        object.__setattr__(self, "_parabola", (*self.y0[0:6].tolist(), *self.gravity_m_s2.tolist()))
        object.__setattr__(self, "_body_rate", float(np.linalg.norm(w0)))

    @classmethod
    def start(cls, t0_s: float, y0: ArrayLike, model: RoverModel, gravity: GravityModel,
              brake: BrakeLaw | None) -> FreeFlight | PointMassFlight | None:
        """The flight from ``y0`` at ``t0_s``, or ``None`` where the closed form does not hold
        (gravity neither uniform nor a point mass, inertia not isotropic, wheels accelerating
        at ``t0_s``). In point-mass gravity it is a ``PointMassFlight``.

        ``brake`` is the smooth piece of the law in force (``BrakeCommand.phase``): the flight
        holds up to that piece's end, which the caller does not step past.
        """
        if not isinstance(gravity, (UniformGravity, PointMassGravity)):
            return None
        i0 = float(np.trace(model.inertia)) / 3.0
        if np.abs(model.inertia - i0 * np.eye(3)).max() > _ISOTROPY_RTOL * i0:
            return None
        h_f, h_f_dot = wheel_momentum(t0_s, model, brake)
        if np.any(h_f_dot != 0.0):
            return None
        y = np.array(y0, dtype=float)
        y[6:10] /= np.linalg.norm(y[6:10])
        if isinstance(gravity, PointMassGravity):
            radius = float(np.linalg.norm(model.hull_vertices, axis=1).max())
            return PointMassFlight(float(t0_s), y, gravity, h_f / i0, radius)
        return cls(float(t0_s), y, np.array(gravity.vector_m_s2, dtype=float), h_f / i0)

    # --- the state -------------------------------------------------------------------------
    def state(self, t: ArrayLike) -> NDArray[np.float64]:
        """States (13, len(t)) at times ``t`` (s, the clock of ``t0_s``)."""
        return self._at(np.atleast_1d(np.asarray(t, dtype=float)) - self.t0_s)

    def _at(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """States (13, len(tau)) at ``tau`` seconds into the flight."""
        r0, v0, q0, w0 = self.y0[0:3], self.y0[3:6], self.y0[6:10], self.y0[10:13]
        g, n = self.gravity_m_s2, self.nutation_rad_s
        out = np.empty((STATE_SIZE, len(tau)))
        out[0:3] = r0[:, None] + v0[:, None] * tau + 0.5 * g[:, None] * tau * tau
        out[3:6] = v0[:, None] + g[:, None] * tau
        out[6:10], out[10:13] = _torque_free(q0, w0, n, tau)
        return out

    def com(self, tau: float) -> NDArray[np.float64]:
        """Centre of mass (3,) ``tau`` seconds into the flight."""
        return self.y0[0:3] + self.y0[3:6] * tau + 0.5 * self.gravity_m_s2 * tau * tau

    def vertices(self, tau: float, hull_vertices: NDArray[np.float64]) -> NDArray[np.float64]:
        """The hull's vertices (N, 3) in the terrain frame ``tau`` seconds into the flight.

        The event search evaluates single poses, so this takes the attitude in its matrix
        form ``R0 exp(tau [w0 + n]x) exp(-tau [n]x)``: a tenth of the cost of the quaternion
        route of ``state`` for one time, and the same solution.
        """
        return _flight_vertices(float(tau), *self.pose_arguments(), np.ascontiguousarray(hull_vertices, dtype=float))

    def pose_arguments(self) -> tuple[NDArray[np.float64], ...]:
        """The arguments of ``_flight_vertices`` between ``tau`` and the hull, for compiled code
        that places the hull (``flight_events.first_contact``): the start attitude matrix, the
        rates ``w0 + n`` and ``n``, the start position and velocity, and gravity."""
        return self._rot0, self._spin, self.nutation_rad_s, self.y0[0:3], self.y0[3:6], self.gravity_m_s2

    # --- bounds on the motion ----------------------------------------------------------------
    @property
    def body_rate_rad_s(self) -> float:
        """``|w|``, constant in flight (w only turns about n)."""
        return self._body_rate

    def _speed(self, tau: float) -> float:
        _, _, _, vx, vy, vz, gx, gy, gz = self._parabola
        vx, vy, vz = vx + gx * tau, vy + gy * tau, vz + gz * tau
        return math.sqrt(vx * vx + vy * vy + vz * vz)

    def point_speed_bound(self, tau_a: float, tau_b: float, radius_m: float) -> float:
        """Upper bound (m/s) of the speed of any point within ``radius_m`` of the centre of mass
        over ``[tau_a, tau_b]``: ``|v|`` is convex along a parabola, so its ends bound it."""
        return max(self._speed(tau_a), self._speed(tau_b)) + self._body_rate * radius_m

    def point_accel_bound(self, radius_m: float) -> float:
        """Upper bound (m/s^2) of the acceleration of any point within ``radius_m`` of the
        centre of mass: ``|g| + radius (|w|^2 + |w'|)``, with ``|w'| = |n x w|`` constant."""
        w0, n = self.y0[10:13], self.nutation_rad_s
        return (float(np.linalg.norm(self.gravity_m_s2))
                + radius_m * (self.body_rate_rad_s ** 2 + float(np.linalg.norm(np.cross(n, w0)))))

    def lowest_com_height(self, tau_a: float, tau_b: float) -> float:
        """Lowest centre-of-mass z (m) over ``[tau_a, tau_b]``: a quadratic's minimum."""
        z0, vz, gz = self._parabola[2], self._parabola[5], self._parabola[8]
        lowest = min(z0 + vz * tau_a + 0.5 * gz * tau_a * tau_a, z0 + vz * tau_b + 0.5 * gz * tau_b * tau_b)
        if gz > 0.0 and tau_a < -vz / gz < tau_b:
            s = -vz / gz
            lowest = min(lowest, z0 + vz * s + 0.5 * gz * s * s)
        return lowest

    def highest_com_height(self, tau_a: float, tau_b: float) -> float:
        """Highest centre-of-mass z (m) over ``[tau_a, tau_b]``: a quadratic's maximum."""
        z0, vz, gz = self._parabola[2], self._parabola[5], self._parabola[8]
        highest = max(z0 + vz * tau_a + 0.5 * gz * tau_a * tau_a, z0 + vz * tau_b + 0.5 * gz * tau_b * tau_b)
        if gz < 0.0 and tau_a < -vz / gz < tau_b:
            s = -vz / gz
            highest = max(highest, z0 + vz * s + 0.5 * gz * s * s)
        return highest

    def horizontal_accel_bound(self) -> float:
        """Upper bound (m/s^2) of the centre of mass' horizontal acceleration: ``|g_xy|``."""
        return float(np.linalg.norm(self.gravity_m_s2[0:2]))

    def reach(self, tau_end: float) -> float:
        """How far (s into the flight) the event search may look when asked for ``tau_end``:
        all of it (the parabola is known everywhere)."""
        return tau_end


class PointMassFlight:
    """The flight from state ``y0`` (13,) at ``t0_s`` in point-mass gravity, possibly in a
    spinning frame (module docstring, "Point-mass gravity"): the rotation in closed form, the
    centre of mass integrated (DOP853, dense output, extended step by step as it is asked for
    later times). The same methods as ``FreeFlight``; build it with ``FreeFlight.start``.

    ``com_evaluations`` counts the evaluations of the 6-D centre-of-mass right-hand side.
    """

    def __init__(self, t0_s: float, y0: NDArray[np.float64], gravity: PointMassGravity,
                 nutation_rad_s: NDArray[np.float64], hull_radius_m: float) -> None:
        self.t0_s = t0_s
        self.y0 = y0
        self.gravity = gravity
        self.nutation_rad_s = nutation_rad_s
        self.hull_radius_m = hull_radius_m
        self.spin_rad_s = np.array(gravity.spin_rad_s, dtype=float)
        self.floor_m = -FLOOR_RADII * hull_radius_m
        self.com_evaluations = 0
        com_rhs = _com_rhs(gravity)

        def fun(t, s):
            self.com_evaluations += 1
            return com_rhs(t, s)
        self._solver = DOP853(fun, 0.0, np.array(y0[0:6], dtype=float), _COM_MAX_SPAN_S,
                              rtol=_COM_RTOL, atol=_COM_ATOL)
        self._ends: list[float] = [0.0]  # step k covers [_ends[k], _ends[k + 1]]
        self._pieces: list = []  # the steps' dense outputs
        self._horizon: float | None = None
        self._cache: dict[float, NDArray[np.float64]] = {}
        self._bounds_key = -1
        self._bounds_value: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    # --- the centre of mass, integrated --------------------------------------------------------
    def _step(self) -> None:
        if len(self._pieces) >= _COM_MAX_STEPS or self._solver.status != "running":
            raise FlightUnresolved(f"flight from t = {self.t0_s:.9g} s: the centre of mass' integration "
                                   f"stopped after {len(self._pieces)} steps ({self._solver.status})")
        message = self._solver.step()
        if self._solver.status == "failed":
            raise FlightUnresolved(f"flight from t = {self.t0_s:.9g} s: centre of mass: {message}")
        self._pieces.append(self._solver.dense_output())
        self._ends.append(float(self._solver.t))
        if self._horizon is None and self._solver.y[2] < self.floor_m:
            self._horizon = float(self._solver.t)

    def _extend(self, tau: float, stop_at_horizon: bool = False) -> None:
        while not self._pieces or self._ends[-1] < tau:
            if stop_at_horizon and self._horizon is not None:
                return
            self._step()

    def reach(self, tau_end: float) -> float:
        """How far (s into the flight) the event search may look when asked for ``tau_end``:
        up to ``tau_end`` or the horizon, the end of the first step at which the centre of mass
        is below ``floor_m`` (two hull radii under z = 0), whichever comes first. The
        centre of mass is integrated that far."""
        self._extend(tau_end, stop_at_horizon=True)
        return tau_end if self._horizon is None else min(tau_end, self._horizon)

    def _com6(self, tau: float) -> NDArray[np.float64]:
        """Centre of mass and its velocity (6,) ``tau`` seconds into the flight."""
        cached = self._cache.get(tau)
        if cached is not None:
            return cached
        if tau == 0.0:
            out = np.array(self.y0[0:6], dtype=float)
        else:
            self._extend(tau)
            k = min(max(bisect.bisect_right(self._ends, tau) - 1, 0), len(self._pieces) - 1)
            out = self._pieces[k](tau)
        self._cache[tau] = out
        return out

    def _com6_many(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """Centre of mass and its velocity (6, len(tau))."""
        if len(tau) == 0:
            return np.empty((6, 0))
        self._extend(float(np.max(tau)))
        index = np.clip(np.searchsorted(self._ends, tau, side="right") - 1, 0, len(self._pieces) - 1)
        out = np.empty((6, len(tau)))
        for k in np.unique(index):
            mask = index == k
            out[:, mask] = self._pieces[k](tau[mask])
        out[:, tau == 0.0] = self.y0[0:6, None]
        return out

    # --- the state -------------------------------------------------------------------------
    def state(self, t: ArrayLike) -> NDArray[np.float64]:
        """States (13, len(t)) at times ``t`` (s, the clock of ``t0_s``)."""
        return self._at(np.atleast_1d(np.asarray(t, dtype=float)) - self.t0_s)

    def _at(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """States (13, len(tau)) at ``tau`` seconds into the flight."""
        out = np.empty((STATE_SIZE, len(tau)))
        out[0:6] = self._com6_many(tau)
        q_inertial, out[10:13] = _torque_free(self.y0[6:10], self.y0[10:13], self.nutation_rad_s, tau)
        # The frame turns by tau Omega from the flight's start: the attitude seen from it
        # is exp(-tau [Omega]x) R_inertial.
        out[6:10] = _quat_mul(quat_from_rotvec(-tau[:, None] * self.spin_rad_s), q_inertial.T).T
        return out

    def com(self, tau: float) -> NDArray[np.float64]:
        """Centre of mass (3,) ``tau`` seconds into the flight."""
        return self._com6(tau)[0:3].copy()

    def vertices(self, tau: float, hull_vertices: NDArray[np.float64]) -> NDArray[np.float64]:
        """The hull's vertices (N, 3) in the terrain frame ``tau`` seconds into the flight:
        attitude ``exp(-tau [Omega]x) R0 exp(tau [w0 + n]x) exp(-tau [n]x)``."""
        w0, n = self.y0[10:13], self.nutation_rad_s
        rot = (_rotation_about(-tau * self.spin_rad_s) @ rotation_matrix(self.y0[6:10])
               @ _rotation_about(tau * (w0 + n)) @ _rotation_about(-tau * n))
        return hull_vertices @ rot.T + self.com(tau)

    # --- bounds on the motion ----------------------------------------------------------------
    @property
    def body_rate_rad_s(self) -> float:
        """``|w|`` (inertial), constant in flight (w only turns about n)."""
        return float(np.linalg.norm(self.y0[10:13]))

    @property
    def bound(self) -> bool:
        """Whether the centre of mass is on a bound (elliptic) orbit about the point mass:
        inertial energy ``|v + Omega x (r - c)|^2 / 2 - GM / |r - c|`` below zero. Otherwise
        it escapes and, once receding, recedes for ever."""
        d = self.y0[0:3] - np.asarray(self.gravity.center_m, dtype=float)
        inertial = self.y0[3:6] + np.cross(self.spin_rad_s, d)
        return 0.5 * float(inertial @ inertial) < self.gravity.gm_m3_s2 / float(np.linalg.norm(d))

    @property
    def relative_rate_bound_rad_s(self) -> float:
        """Upper bound of the shell's rate relative to the frame, ``|w - R^T Omega|``."""
        return self.body_rate_rad_s + float(np.linalg.norm(self.spin_rad_s))

    def _bounds(self) -> tuple[float, float, float, float]:
        """``(S, A, A_xy, a_z)`` over the integrated span: bounds of the centre of mass' speed,
        acceleration, horizontal acceleration and (from above) vertical acceleration, from
        its values on a grid of spacing ``h`` and the a-priori estimates (module docstring)."""
        if self._bounds_key == len(self._pieces):
            return self._bounds_value
        ends = self._ends
        grid = np.concatenate([np.linspace(a, b, _COM_SUBSAMPLES + 1)[:-1] for a, b in zip(ends[:-1], ends[1:])]
                              + [np.array([ends[-1]])])
        h = float(np.diff(grid).max()) if len(grid) > 1 else 0.0
        s = self._com6_many(grid)
        d = s[0:3] - np.asarray(self.gravity.center_m, dtype=float)[:, None]
        dist = np.linalg.norm(d, axis=0)
        speed_s, far_s, near_s = (float(np.linalg.norm(s[3:6], axis=0).max()), float(dist.max()),
                                  float(dist.min()))
        across_s, up_s = float(np.hypot(d[0], d[1]).max()), float(d[2].min())
        gm = self.gravity.gm_m3_s2
        wx, wy, wz = self.spin_rad_s.tolist()
        spin, spin_xy = math.sqrt(wx * wx + wy * wy + wz * wz), math.hypot(wx, wy)

        def accel(speed: float) -> float:
            near = near_s - speed * h
            if near <= 0.0:
                return math.inf
            return gm / (near * near) + spin * spin * (far_s + speed * h) + 2.0 * spin * speed

        bound = speed_s
        for _ in range(100):
            grown = speed_s + accel(bound) * h
            if grown <= bound:
                break
            bound = grown
        bound = 1.01 * bound + 1e-12
        a_max = accel(bound)
        if not (math.isfinite(a_max) and speed_s + a_max * h < bound):
            raise FlightUnresolved(f"flight from t = {self.t0_s:.9g} s: no speed bound for the centre of mass "
                                   f"over {ends[-1]:.6g} s")
        near, far = near_s - bound * h, far_s + bound * h
        across, up = across_s + bound * h, up_s - bound * h
        a_xy = gm * across / near ** 3 + spin * spin * far + 2.0 * spin * bound
        # -GM d_z / |d|^3 + (|Omega_xy|^2 d_z - (Omega_xy . d_xy) Omega_z) - 2 (Omega x v)_z
        gravity_z = -gm * up / far ** 3 if up > 0.0 else -gm * up / near ** 3
        a_z = gravity_z + spin_xy * (spin_xy + abs(wz)) * far + 2.0 * spin_xy * bound
        self._bounds_key = len(self._pieces)
        self._bounds_value = (bound, a_max, a_xy, a_z)
        return self._bounds_value

    def point_speed_bound(self, tau_a: float, tau_b: float, radius_m: float) -> float:
        """Upper bound (m/s) of the speed (relative to the frame) of any point within
        ``radius_m`` of the centre of mass over ``[tau_a, tau_b]``: the centre of mass' speed
        is within ``A (b - a) / 2`` of the mean of its ends' (and below ``S``)."""
        speed, a_max, _, _ = self._bounds()
        ends = (float(np.linalg.norm(self._com6(tau_a)[3:6])) + float(np.linalg.norm(self._com6(tau_b)[3:6])))
        return min(speed, 0.5 * (ends + a_max * (tau_b - tau_a))) + self.relative_rate_bound_rad_s * radius_m

    def point_accel_bound(self, radius_m: float) -> float:
        """Upper bound (m/s^2) of the acceleration (relative to the frame) of any point within
        ``radius_m`` of the centre of mass: ``A + radius ((|w| + |Omega|)^2 + |n x w|)``."""
        _, a_max, _, _ = self._bounds()
        w0, n = self.y0[10:13], self.nutation_rad_s
        return a_max + radius_m * (self.relative_rate_bound_rad_s ** 2 + float(np.linalg.norm(np.cross(n, w0))))

    def lowest_com_height(self, tau_a: float, tau_b: float) -> float:
        """Lowest centre-of-mass z (m) over ``[tau_a, tau_b]``: the lower end's, minus
        ``max(a_z, 0) (b - a)^2 / 8`` (none where the vertical acceleration is downward)."""
        _, _, _, a_z = self._bounds()
        width = tau_b - tau_a
        return (min(float(self._com6(tau_a)[2]), float(self._com6(tau_b)[2]))
                - max(a_z, 0.0) * width * width / 8.0)

    def highest_com_height(self, tau_a: float, tau_b: float) -> float:
        """An upper bound of the centre of mass' z (m) over ``[tau_a, tau_b]``: the higher end's,
        plus ``A (b - a)^2 / 8``."""
        _, a_max, _, _ = self._bounds()
        width = tau_b - tau_a
        return max(float(self._com6(tau_a)[2]), float(self._com6(tau_b)[2])) + a_max * width * width / 8.0

    def horizontal_accel_bound(self) -> float:
        """Upper bound (m/s^2) of the centre of mass' horizontal acceleration."""
        return self._bounds()[2]

    def apex_time(self) -> float | None:
        """The first time the centre of mass stops rising along the local vertical (against
        gravity at r, as ``hop.up_direction``), if it rises at the start; ``None``
        otherwise, or if it does not stop before the horizon. The distance from ``c`` is the
        same in the inertial frame, where the orbit is a conic: an escaping centre of mass
        that recedes never stops, and a bound one stops within half an orbit."""
        center = np.asarray(self.gravity.center_m, dtype=float)

        def rise(piece, tau):
            s = piece(tau)
            d = s[0:3] - (center if np.ndim(tau) == 0 else center[:, None])
            return (s[3:6] * d).sum(axis=0) / np.linalg.norm(d, axis=0)

        v0, d0 = self.y0[3:6], self.y0[0:3] - center
        if float(v0 @ d0) <= 0.0 or not self.bound:
            return None
        k = 0
        try:
            while True:
                while k >= len(self._pieces):
                    if self._horizon is not None:
                        return None
                    self._step()
                piece = self._pieces[k]
                grid = np.linspace(self._ends[k], self._ends[k + 1], _COM_SUBSAMPLES + 1)
                values = rise(piece, grid)
                if k == 0:
                    values[0] = float(v0 @ d0)
                down = np.flatnonzero(values <= 0.0)
                if len(down):
                    j = int(down[0])
                    root = brentq(lambda tau: float(rise(piece, tau)), grid[j - 1], grid[j], xtol=1e-15,
                                  rtol=4 * np.finfo(float).eps)
                    return self.t0_s + root
                k += 1
        except FlightUnresolved:
            # first_contact gives the flight up too, unless the apex is past its end anyway.
            return None
