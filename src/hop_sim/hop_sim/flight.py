"""Exact free flight of the rover between contacts, and its events (paper eqs. 1, 4, 5).

When it applies
---------------
Uniform gravity ``g`` in a frame that does not spin (``gravity.UniformGravity``), no contact,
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
is the same model, solved exactly: not an approximation of it. ``tests/test_flight.py``
checks it against DOP853 at rtol 1e-13.

In the paper's hop the braked y pair still spins at ~518 rad/s relative to the shell, so
``|n| ~ 78 rad/s``: an integrator must resolve that nutation over a flight of ~600 s, the
closed form does not.

Events
------
Touchdown is the first time the terrain's signed gap of the placed hull turns negative
(``first_contact``). It is located without stepping through the flight, by bisection of the
flight interval into pieces that are either *cleared* or *bracket* the first sign change:

- a piece is cleared without looking at the terrain's gap when no hull point can reach the
  terrain over it: the centre of mass' lowest height on the piece, minus the hull radius,
  is above ``terrain.top_height_near`` over the disc the centre of mass sweeps (widened by
  the hull radius). That is most of a hop: only its ends are evaluated;
- otherwise the gap is evaluated at the piece's ends ``a, b`` and bounded below on the
  piece. Every hull point moves at most ``V = max(|v(a)|, |v(b)|) + |w| rho`` (``|v|`` is
  convex along the parabola, ``|w|`` is constant in flight, ``rho`` the hull radius), so a
  gap that changes no faster than the fastest hull point moves stays above
  ``(gap(a) + gap(b) - V (b - a)) / 2``. Over flat ground the gap is the lowest vertex
  height, a minimum of functions whose second derivative is at most
  ``A = |g| + rho (|w|^2 + |n x w|)`` (gravity, centripetal and nutation accelerations), so
  it also stays above ``min(gap(a), gap(b)) - A (b - a)^2 / 8``: the bound that keeps near
  misses cheap. The piece is cleared when its bound is above ``-CONTACT_TOL_M``; else it is
  halved.
- the first piece, left to right, whose right end has a negative gap and that is short
  enough for no dip inside it to exceed ``CONTACT_TOL_M`` brackets the touchdown;
  ``brentq`` finds it.

So a contact that goes deeper than ``CONTACT_TOL_M`` (1e-13 m, the integrator's absolute
tolerance on positions and a ten-thousandth of the resting penetration) cannot be missed
over flat ground, where both bounds are exact. A rock's gap (``terrain.RockTerrain.gap``, a
separating-axis value) also changes through the turning of the rover's own face and edge
directions, by up to about ``|w|`` times the distance to the rock, and is not smooth: the
rate bound alone applies, and for a tumbling rover next to a rock it is not strict, so a
grazing touch between two evaluations could be missed there; a near miss of a rock also
costs about ``V / clearance`` evaluations per second of it, so after ``MAX_GAP_EVALUATIONS``
the search gives up (``FlightGrazes``) and the flight is integrated instead. The integrator has the same
kind of risk at the scale of its steps (it tests the gap's sign at step ends only).

The take-off's confirmations (``simulate.py``) are the apex, in closed form
(``apex_time``), and the clearance, the first upward crossing of
``z - rho - top_height_near(x, y, rho)``, bracketed on the flight's sample grid and refined
by ``brentq`` (``clearance_time``); over flat ground that function only rises before the
apex, so the first sign change on any grid is its only root.

The time series of a flight is sampled (``sample_times``) so that linear interpolation
between samples stays within ``SAMPLE_TOL_M`` of every hull point; events and the final
state come from the closed form, not from the samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from .attitude import quat_from_rotvec, rotation_matrix
from .dynamics import STATE_SIZE, BrakeLaw, wheel_momentum
from .gravity import GravityModel, UniformGravity
from .rover import RoverModel
from .terrain import FlatTerrain

__all__ = ["CONTACT_TOL_M", "MAX_GAP_EVALUATIONS", "SAMPLE_TOL_M", "FlightGrazes", "FlightStartsInContact",
           "FlightUnresolved", "FreeFlight",
           "apex_time", "clearance_time", "first_contact", "sample_times"]

CONTACT_TOL_M = 1e-13
"""Deepest penetration (m) a contact between two gap evaluations could reach unnoticed."""

SAMPLE_TOL_M = 1e-4
"""Largest distance (m) of a hull point from the linear interpolation of the time series."""

# Inertia counts as isotropic within this relative spread; beyond it w x (I w) is not zero.
_ISOTROPY_RTOL = 1e-12
# A piece shorter than this many ulps of its end time cannot be split further.
_ULPS = 4.0

MAX_GAP_EVALUATIONS = 2_000
"""Gap evaluations after which ``first_contact`` gives a flight up (``FlightGrazes``), about
50 ms of them on a rock field. The flights of 32 take-offs on four rock presets took 135
(median) to 527 evaluations to their apex."""


class FlightUnresolved(RuntimeError):
    """The closed-form event search cannot settle this flight: leave it to the integrator."""


class FlightStartsInContact(FlightUnresolved):
    """The gap is not positive at the flight's start and the flight never clears it: the
    segment is contact, not flight (a grazing contact end); leave it to the integrator."""


class FlightGrazes(FlightUnresolved):
    """The search took more than ``MAX_GAP_EVALUATIONS`` gap evaluations: the hull skims the
    terrain (a rover turning on a rock's face nanometres off it, say), where the rate bound
    clears only pieces of about ``gap / V`` seconds; the integrator, which tests the gap at
    its steps, is cheaper there."""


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

    @classmethod
    def start(cls, t0_s: float, y0: ArrayLike, model: RoverModel, gravity: GravityModel,
              brake: BrakeLaw | None) -> FreeFlight | None:
        """The flight from ``y0`` at ``t0_s``, or ``None`` where the closed form does not hold
        (gravity not uniform, inertia not isotropic, wheels accelerating at ``t0_s``).

        ``brake`` is the smooth piece of the law in force (``BrakeCommand.phase``): the flight
        holds up to that piece's end, which the caller does not step past.
        """
        if not isinstance(gravity, UniformGravity):
            return None
        i0 = float(np.trace(model.inertia)) / 3.0
        if np.abs(model.inertia - i0 * np.eye(3)).max() > _ISOTROPY_RTOL * i0:
            return None
        h_f, h_f_dot = wheel_momentum(t0_s, model, brake)
        if np.any(h_f_dot != 0.0):
            return None
        y = np.array(y0, dtype=float)
        y[6:10] /= np.linalg.norm(y[6:10])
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
        spin = quat_from_rotvec(tau[:, None] * (w0 + n))
        unspin = quat_from_rotvec(-tau[:, None] * n)
        out[6:10] = _quat_mul(_quat_mul(q0, spin), unspin).T
        rate = float(np.linalg.norm(n))
        if rate == 0.0:
            out[10:13] = w0[:, None]
        else:
            # Rodrigues: w0 turned about n by |n| tau.
            axis = n / rate
            along = axis * (axis @ w0)
            across = w0 - along
            angle = rate * tau
            out[10:13] = (along[:, None] + np.cos(angle) * across[:, None]
                          + np.sin(angle) * np.cross(axis, across)[:, None])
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
        w0, n = self.y0[10:13], self.nutation_rad_s
        rot = rotation_matrix(self.y0[6:10]) @ _rotation_about(tau * (w0 + n)) @ _rotation_about(-tau * n)
        return hull_vertices @ rot.T + self.com(tau)

    # --- bounds on the motion ----------------------------------------------------------------
    @property
    def body_rate_rad_s(self) -> float:
        """``|w|``, constant in flight (w only turns about n)."""
        return float(np.linalg.norm(self.y0[10:13]))

    def point_speed_bound(self, tau_a: float, tau_b: float, radius_m: float) -> float:
        """Upper bound (m/s) of the speed of any point within ``radius_m`` of the centre of mass
        over ``[tau_a, tau_b]``: ``|v|`` is convex along a parabola, so its ends bound it."""
        v0, g = self.y0[3:6], self.gravity_m_s2
        speed = max(float(np.linalg.norm(v0 + g * tau_a)), float(np.linalg.norm(v0 + g * tau_b)))
        return speed + self.body_rate_rad_s * radius_m

    def point_accel_bound(self, radius_m: float) -> float:
        """Upper bound (m/s^2) of the acceleration of any point within ``radius_m`` of the
        centre of mass: ``|g| + radius (|w|^2 + |w'|)``, with ``|w'| = |n x w|`` constant."""
        w0, n = self.y0[10:13], self.nutation_rad_s
        return (float(np.linalg.norm(self.gravity_m_s2))
                + radius_m * (self.body_rate_rad_s ** 2 + float(np.linalg.norm(np.cross(n, w0)))))

    def lowest_com_height(self, tau_a: float, tau_b: float) -> float:
        """Lowest centre-of-mass z (m) over ``[tau_a, tau_b]``: a quadratic's minimum."""
        z0, vz, gz = self.y0[2], self.y0[5], self.gravity_m_s2[2]
        candidates = [tau_a, tau_b]
        if gz > 0.0 and tau_a < -vz / gz < tau_b:
            candidates.append(-vz / gz)
        return min(z0 + vz * s + 0.5 * gz * s * s for s in candidates)


def apex_time(flight: FreeFlight) -> float | None:
    """The time the centre of mass stops rising along the local vertical (against ``g``),
    if it is rising at the flight's start; ``None`` otherwise."""
    g = flight.gravity_m_s2
    g_norm = float(np.linalg.norm(g))
    if g_norm == 0.0:
        return None
    rise = -float(flight.y0[3:6] @ g) / g_norm
    return flight.t0_s + rise / g_norm if rise > 0.0 else None


def sample_times(flight: FreeFlight, t_end: float, radius_m: float) -> NDArray[np.float64]:
    """Times from the flight's start to ``t_end``, both included, evenly spaced so that a hull
    point strays at most ``SAMPLE_TOL_M`` from the chord between samples (``accel dt^2 / 8``)."""
    span = t_end - flight.t0_s
    accel = flight.point_accel_bound(radius_m)
    step = math.sqrt(8.0 * SAMPLE_TOL_M / accel) if accel > 0.0 else math.inf
    count = max(1, math.ceil(span / step)) if span > 0.0 else 1
    return flight.t0_s + np.linspace(0.0, span, count + 1)


def clearance_time(flight: FreeFlight, terrain, radius_m: float, t_end: float) -> float | None:
    """First upward crossing, before ``t_end``, of ``z - radius - terrain.top_height_near(x, y,
    radius)``: from then on no hull point can touch the terrain before the apex. ``None`` if
    it does not cross on the flight's sample grid."""
    def clearance(tau: float) -> float:
        r = flight.com(tau)
        return float(r[2] - radius_m - terrain.top_height_near(r[0], r[1], radius_m))

    grid = sample_times(flight, t_end, radius_m) - flight.t0_s
    before = clearance(grid[0])
    for a, b in zip(grid[:-1], grid[1:]):
        after = clearance(b)
        if before <= 0.0 <= after and (before < 0.0 or after > 0.0):
            root = b if after == 0.0 else a if before == 0.0 else brentq(clearance, a, b, xtol=1e-15)
            return flight.t0_s + root
        before = after
    return None


def first_contact(flight: FreeFlight, terrain, hull_vertices: NDArray[np.float64], t_end: float,
                  tol_m: float = CONTACT_TOL_M) -> float | None:
    """The first time in ``(t0, t_end]`` the terrain's gap of the flying hull turns negative
    (the module docstring gives the rule and its guarantee), or ``None``. ``terrain`` answers
    ``gap`` and ``top_height_near`` (``simulate.TerrainModel``); ``hull_vertices`` (N, 3) are
    the rover's, about its centre of mass in body axes.

    Raises ``FlightStartsInContact`` when the gap is negative at the start and no positive gap
    is found before it turns down again: the segment is not a flight; ``FlightGrazes`` after
    ``MAX_GAP_EVALUATIONS`` evaluations of the gap.
    """
    radius = float(np.linalg.norm(hull_vertices, axis=1).max())
    # Only the ground's gap (the lowest vertex height) is known to be a minimum of smooth
    # functions; for other terrains the curvature bound does not hold.
    accel = flight.point_accel_bound(radius) if isinstance(terrain, FlatTerrain) else math.inf
    horizontal_g = float(np.linalg.norm(flight.gravity_m_s2[0:2]))
    gaps: dict[float, float] = {}

    def gap(tau: float) -> float:
        if tau not in gaps:
            if len(gaps) >= MAX_GAP_EVALUATIONS:
                raise FlightGrazes(f"flight from t = {flight.t0_s:.9g} s: no touchdown or clearance decided in "
                                   f"{MAX_GAP_EVALUATIONS} gap evaluations, by t = {flight.t0_s + tau:.9g} s")
            gaps[tau] = float(terrain.gap(flight.vertices(tau, hull_vertices)))
        return gaps[tau]

    def out_of_reach(a: float, b: float) -> bool:
        start, end = flight.com(a)[0:2], flight.com(b)[0:2]
        mid = 0.5 * (start + end)
        # The centre of mass' horizontal path over [a, b] stays within half its chord, plus
        # the horizontal gravity's sag, of the chord's middle.
        reach = radius + 0.5 * math.hypot(*(end - start)) + horizontal_g * (b - a) ** 2 / 8.0
        return flight.lowest_com_height(a, b) - radius > terrain.top_height_near(mid[0], mid[1], reach)

    tau_end = t_end - flight.t0_s
    if tau_end <= 0.0:
        return None
    # Pieces still to examine, the leftmost last; everything left of the piece on top is clear.
    pieces = [(0.0, tau_end)]
    while pieces:
        a, b = pieces.pop()
        if out_of_reach(a, b):
            continue
        # A flight starts where a contact ends, at a gap of zero up to the event's rounding.
        g_a, g_b = max(gap(a), 0.0), gap(b)
        width = b - a
        speed = flight.point_speed_bound(a, b, radius)
        sag = accel * width * width / 8.0 if math.isfinite(accel) else math.inf
        # Deepest the gap can dip below its ends' values inside the piece, by either bound.
        unseen = min(0.5 * speed * width, sag)
        indivisible = width <= _ULPS * np.spacing(max(abs(b), 1.0))
        if g_b >= 0.0:
            lowest = max(0.5 * (g_a + g_b - speed * width), min(g_a, g_b) - sag)
            if lowest > -tol_m or indivisible:
                continue
        elif unseen <= tol_m or indivisible:
            if gap(a) <= 0.0:
                raise FlightStartsInContact(
                    f"flight from t = {flight.t0_s:.9g} s: gap {gap(a):.3g} m at t = {flight.t0_s + a:.9g} s "
                    f"and {g_b:.3g} m at t = {flight.t0_s + b:.9g} s, no positive gap before")
            return flight.t0_s + brentq(gap, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        mid = 0.5 * (a + b)
        pieces += [(mid, b), (a, mid)]
    return None
