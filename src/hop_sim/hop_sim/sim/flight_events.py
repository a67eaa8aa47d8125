"""The events of a free flight, located on its closed form (``flight.py``): touchdown, apex,
clearance, and the samples of its time series.

Touchdown is the first time the terrain's signed gap of the placed hull turns negative
(``first_contact``). It is located without stepping through the flight, by splitting the
flight interval into pieces that are either *cleared* or *bracket* the first sign change
(a piece that is neither is split in two: halved, or cut nearer its start where the gap's
trend says the bounds below will clear the part before the cut, ``_cut``):

- a piece is cleared without looking at the terrain's gap when no hull point can reach the
  terrain over it: the centre of mass' lowest height on the piece, minus the hull radius,
  is above ``terrain.top_height_near`` over the disc the centre of mass sweeps (widened by
  the hull radius). That is most of a hop: only its ends are evaluated;
- otherwise the gap is evaluated at the piece's ends ``a, b`` and bounded below on the
  piece. Every hull point moves at most ``V = max(|v(a)|, |v(b)|) + |w| rho`` (``|v|`` is
  convex along the parabola, ``|w|`` is constant in flight, ``rho`` the hull radius), so a
  gap that changes no faster than the fastest hull point moves stays above
  ``(gap(a) + gap(b) - V (b - a)) / 2``. Over flat ground (``Terrain.is_flat``) the gap is
  the lowest vertex height, a minimum of functions whose second derivative is at most
  ``A = |g| + rho (|w|^2 + |n x w|)`` (gravity, centripetal and nutation accelerations), so
  it also stays above ``min(gap(a), gap(b)) - A (b - a)^2 / 8``: the bound that keeps near
  misses cheap. The piece is cleared when its bound is above ``-CONTACT_TOL_M``; else it is
  split.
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

A ``FreeFlight`` over the ground or a rock field is searched in compiled code
(``_compiled_search``: the same pieces, gaps and bounds, in the same floating-point operations,
so the same touchdown bit for bit; 2.3 ms a take-off's confirming flight on the paper study's
rocks where the Python search took 7.7 ms); a ``PointMassFlight``, or a terrain without the
compiled arguments, in Python (``_python_search``).

The take-off's confirmations (``hop.py``) are the apex, in closed form
(``apex_time``), and the clearance, the first upward crossing of
``z - rho - top_height_near(x, y, rho)``, bracketed on the flight's sample grid and refined
by ``brentq`` (``clearance_time``); over flat ground that function only rises before the
apex, so the first sign change on any grid is its only root. For a ``FreeFlight`` over a
terrain with ``top_height_arguments`` the grid's scan and the refinement run in one compiled
call (``_clearance_scan``, with ``_brentq``: scipy's ``brentq``, step for step), so the same
clearance bit for bit: 0.2 ms a take-off on the paper study's rocks where the Python scan took
0.7 ms, most of what is left the grid's building (``sample_times``); a ``PointMassFlight``, or a
terrain without the compiled arguments, is scanned in Python.

The time series of a flight is sampled (``sample_times``) so that linear interpolation
between samples stays within ``SAMPLE_TOL_M`` of every hull point; events and the final
state come from the closed form, not from the samples.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba import types
from numba.extending import overload
from numba.typed import Dict
from numpy.typing import NDArray
from scipy.optimize import brentq

from hop_sim.model.separation import gap_of, top_over
from hop_sim.model.terrain import Terrain
from hop_sim.sim.flight import FLOOR_RADII, FlightUnresolved, FreeFlight, PointMassFlight, _flight_vertices

__all__ = ["CONTACT_TOL_M", "MAX_GAP_EVALUATIONS", "SAMPLE_TOL_M", "FlightGrazes", "FlightStartsInContact",
           "apex_time", "clearance_time", "first_contact", "sample_times"]

CONTACT_TOL_M = 1e-13
"""Deepest penetration (m) a contact between two gap evaluations could reach unnoticed."""

SAMPLE_TOL_M = 1e-4
"""Largest distance (m) of a hull point from the linear interpolation of the time series."""

MAX_GAP_EVALUATIONS = 2_000
"""Gap evaluations after which ``first_contact`` gives a flight up (``FlightGrazes``), about
50 ms of them on a rock field. The flights of 32 take-offs on four rock presets took 135
(median) to 527 evaluations to their apex."""

# A piece shorter than this many ulps of its end time cannot be split further.
_ULPS = 4.0
# The part of a piece's expected clear stretch that ``_cut`` splits off (a margin for the
# gap's departure from its chord).
_AHEAD = 0.9
# scipy's brentq's defaults, which ``_brentq`` must use to follow its steps: its relative
# tolerance (4 eps) and iteration limit. ``clearance_time`` asks for an absolute one of 1e-15.
_BRENTQ_RTOL, _BRENTQ_MAXITER, _CLEARANCE_XTOL = 4 * float(np.finfo(float).eps), 100, 1e-15
# How the compiled search (``_compiled_search``) ended: no touchdown, a piece whose right end
# has a negative gap (the touchdown's bracket, or a flight that starts in contact), too many
# gap evaluations.
_CLEAR, _BRACKET, _GRAZES = 0, 1, 2


class FlightStartsInContact(FlightUnresolved):
    """The gap is not positive at the flight's start and the flight never clears it: the
    segment is contact, not flight (a grazing contact end); leave it to the integrator."""


class FlightGrazes(FlightUnresolved):
    """The search took more than ``MAX_GAP_EVALUATIONS`` gap evaluations: the hull skims the
    terrain (a rover turning on a rock's face nanometres off it, say), where the rate bound
    clears only pieces of about ``gap / V`` seconds; the integrator, which tests the gap at
    its steps, is cheaper there."""


def apex_time(flight: FreeFlight | PointMassFlight) -> float | None:
    """The time the centre of mass stops rising along the local vertical (against ``g``),
    if it is rising at the flight's start; ``None`` otherwise."""
    if isinstance(flight, PointMassFlight):
        return flight.apex_time()
    g = flight.gravity_m_s2
    g_norm = float(np.linalg.norm(g))
    if g_norm == 0.0:
        return None
    rise = -float(flight.y0[3:6] @ g) / g_norm
    return flight.t0_s + rise / g_norm if rise > 0.0 else None


def sample_times(flight: FreeFlight | PointMassFlight, t_end: float, radius_m: float) -> NDArray[np.float64]:
    """Times from the flight's start to ``t_end``, both included, evenly spaced so that a hull
    point strays at most ``SAMPLE_TOL_M`` from the chord between samples (``accel dt^2 / 8``)."""
    span = t_end - flight.t0_s
    if isinstance(flight, PointMassFlight):
        flight.reach(span)  # the bounds cover what is integrated
    accel = flight.point_accel_bound(radius_m)
    step = math.sqrt(8.0 * SAMPLE_TOL_M / accel) if accel > 0.0 else math.inf
    count = max(1, math.ceil(span / step)) if span > 0.0 else 1
    return flight.t0_s + np.linspace(0.0, span, count + 1)


def clearance_time(flight: FreeFlight | PointMassFlight, terrain: Terrain, radius_m: float, t_end: float) -> float | None:
    """First upward crossing, before ``t_end``, of ``z - radius - terrain.top_height_near(x, y,
    radius)``: from then on no hull point can touch the terrain before the apex. ``None`` if
    it does not cross on the flight's sample grid (in point-mass gravity, up to the flight's
    horizon, ``PointMassFlight.reach``). A ``FreeFlight`` over a terrain with
    ``top_height_arguments`` is scanned and refined in compiled code (``_clearance_scan``)."""
    if isinstance(flight, PointMassFlight):
        try:
            t_end = flight.t0_s + flight.reach(t_end - flight.t0_s)
            flight.point_accel_bound(radius_m)
        except FlightUnresolved:
            return None  # and first_contact gives the flight up too

    def clearance(tau: float) -> float:
        r = flight.com(tau)
        return float(r[2] - radius_m - terrain.top_height_near(r[0], r[1], radius_m))

    grid = sample_times(flight, t_end, radius_m) - flight.t0_s
    if isinstance(flight, FreeFlight) and hasattr(terrain, "top_height_arguments"):
        parabola = np.concatenate([flight.y0[0:6], flight.gravity_m_s2]).astype(float)
        k, root = _clearance_scan(grid, parabola, float(radius_m), terrain.top_height_arguments(), _CLEARANCE_XTOL,
                                  _BRENTQ_RTOL, _BRENTQ_MAXITER)
        if k < 0:
            return None
        if math.isnan(root):
            # _brentq met a NaN or ran out of iterations: scipy's brentq then raises, and says why.
            root = brentq(clearance, grid[k - 1], grid[k], xtol=_CLEARANCE_XTOL)
        return flight.t0_s + root
    before = clearance(grid[0])
    for a, b in zip(grid[:-1], grid[1:]):
        after = clearance(b)
        if before <= 0.0 <= after and (before < 0.0 or after > 0.0):
            root = b if after == 0.0 else a if before == 0.0 else brentq(clearance, a, b, xtol=_CLEARANCE_XTOL)
            return flight.t0_s + root
        before = after
    return None


@nb.njit(cache=True, nogil=True)
def _clearance(p, tau, radius, top_arguments):
    """``clearance_time``'s function of a ``FreeFlight`` whose centre of mass follows the
    parabola ``p`` (``_top_near``), in the Python closure's operations."""
    x, y = p[0] + p[3] * tau + 0.5 * p[6] * tau * tau, p[1] + p[4] * tau + 0.5 * p[7] * tau * tau
    return _com_height(p, tau) - radius - top_height_of(top_arguments, x - radius, x + radius, y - radius, y + radius)


@nb.njit(cache=True, nogil=True)
def _clearance_scan(grid, p, radius, top_arguments, xtol, rtol, maxiter):
    """``clearance_time``'s scan of the sample times ``grid`` (since the flight's start) and
    refinement, for the parabola ``p`` over a terrain given by its ``top_height_arguments``:
    ``(k, root)``, the first sign change in ``[grid[k - 1], grid[k]]`` and its time (NaN where
    ``_brentq`` did not settle it), or ``(-1, NaN)``."""
    before = _clearance(p, grid[0], radius, top_arguments)
    for k in range(1, len(grid)):
        a, b = grid[k - 1], grid[k]
        after = _clearance(p, b, radius, top_arguments)
        if before <= 0.0 and 0.0 <= after and (before < 0.0 or after > 0.0):
            if after == 0.0:
                return k, b
            if before == 0.0:
                return k, a
            return k, _brentq(p, radius, top_arguments, a, b, before, after, xtol, rtol, maxiter)
        before = after
    return -1, math.nan


@nb.njit(cache=True, nogil=True)
def _brentq(p, radius, top_arguments, xa, xb, fa, fb, xtol, rtol, maxiter):
    """scipy's ``brentq`` (scipy/optimize/Zeros/brentq.c) of ``_clearance`` on ``[xa, xb]``,
    in its operations and order, so the same root bit for bit; ``fa < 0 < fb`` are the
    values at the ends, which it would evaluate first. NaN where scipy's would raise: a NaN
    value, or no convergence in ``maxiter`` iterations."""
    xpre, xcur, fpre, fcur = xa, xb, fa, fb
    xblk = fblk = spre = scur = 0.0
    for _ in range(maxiter):
        # The values are never NaN here, so a nonzero value's sign bit is its being negative.
        if fpre != 0.0 and fcur != 0.0 and (fpre < 0.0) != (fcur < 0.0):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2.0
        sbis = (xblk - xcur) / 2.0
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            limit = abs(spre) if abs(spre) < 3.0 * abs(sbis) - delta else 3.0 * abs(sbis) - delta
            if 2.0 * abs(stry) < limit:  # a good short step
                spre, scur = scur, stry
            else:
                spre = scur = sbis
        else:
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0.0 else -delta)
        fcur = _clearance(p, xcur, radius, top_arguments)
        if math.isnan(fcur):
            return math.nan
    return math.nan


@nb.njit(cache=True, nogil=True)
def _cut(a: float, b: float, g_a: float, g_b: float, trend: float, speed: float, accel: float, tol_m: float) -> float:
    """Where ``first_contact`` splits a piece ``[a, b]`` it could not clear: its middle, or
    nearer ``a`` where the left part is expected to clear, which saves the halvings down to
    it. A gap that rises at ``slope`` from ``a`` clears ``[a, a + d]`` by the rate bound for
    ``d < 2 (g_a + tol) / (speed - slope)`` (``speed``: the hull's fastest point's at ``a``)
    and, over flat ground, by the curvature bound for ``d < sqrt(8 (g_a + tol) / accel)``.
    ``slope`` is ``trend``, the chord's slope of the piece cleared just before, if there is
    one (a long piece's chord says little of how the gap goes on from ``a``), else the
    piece's chord's."""
    mid = 0.5 * (a + b)
    slope = trend if math.isfinite(trend) else (g_b - g_a) / (b - a)
    ahead = 2.0 * (g_a + tol_m) / (speed - slope) if speed > slope else math.inf
    if math.isfinite(accel) and accel > 0.0:
        ahead = _larger(ahead, math.sqrt(8.0 * (g_a + tol_m) / accel))
    cut = a + _AHEAD * ahead
    return cut if a < cut < mid else mid


# Python's max and min of two floats (the first unless the second is strictly beyond it), which
# the compiled search must follow to give the Python search's pieces bit for bit.
@nb.njit(cache=True, nogil=True)
def _larger(x: float, y: float) -> float:
    return y if y > x else x


@nb.njit(cache=True, nogil=True)
def _smaller(x: float, y: float) -> float:
    return y if y < x else x


class _Search:
    """What ``first_contact`` asks of a flight over a terrain, each answer kept by its time:
    the gap at ``tau`` (counted against ``MAX_GAP_EVALUATIONS``) and the terrain's reach over a
    piece."""

    def __init__(self, flight: FreeFlight | PointMassFlight, terrain: Terrain, hull_vertices: NDArray[np.float64],
                 radius_m: float) -> None:
        self.flight, self.terrain, self.hull, self.radius = flight, terrain, hull_vertices, radius_m
        self.horizontal_g = flight.horizontal_accel_bound()
        self.gaps: dict[float, float] = {}
        self.evaluated = 0
        # The centre of mass' horizontal position at the pieces' ends (each end is shared by two pieces).
        self.spots: dict[float, tuple[float, float]] = {}

    def gap(self, tau: float) -> float:
        gaps = self.gaps
        if tau not in gaps:
            if self.evaluated >= MAX_GAP_EVALUATIONS:
                raise self.grazes(tau)
            gaps[tau] = float(self.terrain.gap(self.flight.vertices(tau, self.hull)))
            self.evaluated += 1
        return gaps[tau]

    def grazes(self, tau: float) -> FlightGrazes:
        """The error of a search that would need the gap at ``tau`` after its last allowed one."""
        t0 = self.flight.t0_s
        return FlightGrazes(f"flight from t = {t0:.9g} s: no touchdown or clearance decided in "
                            f"{MAX_GAP_EVALUATIONS} gap evaluations, by t = {t0 + tau:.9g} s")

    def _spot(self, tau: float) -> tuple[float, float]:
        xy = self.spots.get(tau)
        if xy is None:
            r = self.flight.com(tau)
            xy = self.spots[tau] = (float(r[0]), float(r[1]))
        return xy

    def _top_near(self, a: float, b: float) -> float:
        (xa, ya), (xb, yb) = self._spot(a), self._spot(b)
        # The centre of mass' horizontal path over [a, b] stays within half its chord, plus
        # the horizontal gravity's sag, of the chord's middle.
        reach = self.radius + 0.5 * math.hypot(xb - xa, yb - ya) + self.horizontal_g * (b - a) ** 2 / 8.0
        return self.terrain.top_height_near(0.5 * (xa + xb), 0.5 * (ya + yb), reach)

    def out_of_reach(self, a: float, b: float) -> bool:
        """Whether no hull point can reach the terrain over ``[a, b]``."""
        return self.flight.lowest_com_height(a, b) - self.radius > self._top_near(a, b)

    def may_leave_reach(self, a: float, b: float) -> bool:
        """Whether the hull may be out of the terrain's reach somewhere in ``[a, b]``."""
        return self.flight.highest_com_height(a, b) - self.radius > self._top_near(a, b)


def top_height_of(arguments, x0, x1, y0, y1):
    """The terrain's bound of its height over the box [x0, x1] x [y0, y1] (m), given its
    ``top_height_arguments``: on flat ground (none) 0, on a rock field ``separation.top_over``.
    Compiled code calls it; Python calls the terrain's ``top_height_near``."""
    return 0.0 if len(arguments) == 0 else top_over(x0, x1, y0, y1, *arguments)


@overload(top_height_of, jit_options={"cache": True, "nogil": True})
def _top_height_of(arguments, x0, x1, y0, y1):
    if len(arguments) == 0:
        return lambda arguments, x0, x1, y0, y1: 0.0
    return lambda arguments, x0, x1, y0, y1: top_over(x0, x1, y0, y1, *arguments)


@nb.njit(cache=True, nogil=True)
def _com_height(p, tau):
    return p[2] + p[5] * tau + 0.5 * p[8] * tau * tau


@nb.njit(cache=True, nogil=True)
def _speed(p, tau):
    vx, vy, vz = p[3] + p[6] * tau, p[4] + p[7] * tau, p[5] + p[8] * tau
    return math.sqrt(vx * vx + vy * vy + vz * vz)


@nb.njit(cache=True, nogil=True)
def _top_near(p, a, b, radius, horizontal_g, top_arguments):
    """``_Search._top_near`` of a ``FreeFlight`` whose centre of mass follows the parabola ``p``
    (start position, velocity and gravity: 9 floats)."""
    xa, ya = p[0] + p[3] * a + 0.5 * p[6] * a * a, p[1] + p[4] * a + 0.5 * p[7] * a * a
    xb, yb = p[0] + p[3] * b + 0.5 * p[6] * b * b, p[1] + p[4] * b + 0.5 * p[7] * b * b
    reach = radius + 0.5 * math.hypot(xb - xa, yb - ya) + horizontal_g * (b - a) ** 2 / 8.0
    x, y = 0.5 * (xa + xb), 0.5 * (ya + yb)
    return top_height_of(top_arguments, x - reach, x + reach, y - reach, y + reach)


@nb.njit(cache=True, nogil=True)
def _extreme_height(p, a, b, lowest):
    """``FreeFlight.lowest_com_height`` (``lowest``) or ``highest_com_height`` over [a, b]."""
    z_a, z_b = _com_height(p, a), _com_height(p, b)
    vz, gz = p[5], p[8]
    if lowest:
        z = _smaller(z_a, z_b)
        if gz > 0.0 and a < -vz / gz < b:
            z = _smaller(z, _com_height(p, -vz / gz))
    else:
        z = _larger(z_a, z_b)
        if gz < 0.0 and a < -vz / gz < b:
            z = _larger(z, _com_height(p, -vz / gz))
    return z


@nb.njit(cache=True, nogil=True)
def _gap_at(tau, gaps, limit, pose, hull, gap_arguments):
    """The gap at ``tau``, kept in ``gaps``; NaN once ``limit`` gaps have been evaluated."""
    if tau in gaps:
        return gaps[tau]
    if len(gaps) >= limit:
        return math.nan
    rot0, spin, nutation, r0, v0, g = pose
    value = gap_of(_flight_vertices(tau, rot0, spin, nutation, r0, v0, g, hull), gap_arguments)
    gaps[tau] = value
    return value


@nb.njit(cache=True, nogil=True)
def _compiled_search(tau_end, p, pose, hull, radius, body_rate, horizontal_g, accel, tol_m, limit, gap_arguments,
                     top_arguments):
    """``first_contact``'s search of a ``FreeFlight`` (parabola ``p``, ``pose_arguments``) over
    a terrain given by its ``gap_sign_arguments`` and ``top_height_arguments``, in compiled
    code, step for step the Python one's (``_Search``): how it ended (``_CLEAR``, ``_BRACKET``,
    ``_GRAZES``), the piece ``(a, b)`` and the gaps at its ends where it brackets (for
    ``_GRAZES``, ``a`` is where the next gap was asked), and how many gaps it evaluated."""
    gaps = Dict.empty(key_type=types.float64, value_type=types.float64)
    pieces = [(0.0, tau_end)]
    trend = math.inf
    while len(pieces) > 0:
        a, b = pieces.pop()
        if _extreme_height(p, a, b, True) - radius > _top_near(p, a, b, radius, horizontal_g, top_arguments):
            trend = math.inf
            continue
        gap_a = _gap_at(a, gaps, limit, pose, hull, gap_arguments)
        if math.isnan(gap_a) and a not in gaps:
            return _GRAZES, a, b, 0.0, 0.0, len(gaps)
        g_b = _gap_at(b, gaps, limit, pose, hull, gap_arguments)
        if math.isnan(g_b) and b not in gaps:
            return _GRAZES, b, b, 0.0, 0.0, len(gaps)
        # A flight starts where a contact ends, at a gap of zero up to the event's rounding.
        g_a = _larger(gap_a, 0.0)
        width = b - a
        speed = _larger(_speed(p, a), _speed(p, b)) + body_rate * radius
        sag = accel * width * width / 8.0 if math.isfinite(accel) else math.inf
        unseen = _smaller(0.5 * speed * width, sag)
        top = _larger(abs(b), 1.0)
        indivisible = width <= _ULPS * (np.nextafter(top, math.inf) - top)
        if g_b >= 0.0:
            lowest = _larger(0.5 * (g_a + g_b - speed * width), _smaller(g_a, g_b) - sag)
            if lowest > -tol_m or indivisible:
                trend = (g_b - g_a) / width
                continue
        elif unseen <= tol_m or indivisible:
            return _BRACKET, a, b, gap_a, g_b, len(gaps)
        if _extreme_height(p, a, b, False) - radius > _top_near(p, a, b, radius, horizontal_g, top_arguments):
            cut = 0.5 * (a + b)
        else:
            cut = _cut(a, b, g_a, g_b, trend, _speed(p, a) + body_rate * radius, accel, tol_m)
        pieces.append((cut, b))
        pieces.append((a, cut))
    return _CLEAR, 0.0, 0.0, 0.0, 0.0, len(gaps)


def first_contact(flight: FreeFlight | PointMassFlight, terrain: Terrain, hull_vertices: NDArray[np.float64], t_end: float,
                  tol_m: float = CONTACT_TOL_M) -> float | None:
    """The first time in ``(t0, t_end]`` the terrain's gap of the flying hull turns negative
    (the module docstring gives the rule and its guarantee), or ``None``. ``terrain`` answers
    ``gap``, ``top_height_near`` and ``is_flat`` (``terrain.Terrain``); ``hull_vertices`` (N, 3) are
    the rover's, about its centre of mass in body axes.

    A ``FreeFlight`` over a terrain that gives its compiled arguments (``gap_sign_arguments``,
    ``top_height_arguments``) is searched in compiled code (``_compiled_search``, the same
    pieces and gaps); the touchdown's root is then found by ``brentq`` from Python, as by the
    Python search.

    Raises ``FlightStartsInContact`` when the gap is negative at the start and no positive gap
    is found before it turns down again: the segment is not a flight; ``FlightGrazes`` after
    ``MAX_GAP_EVALUATIONS`` evaluations of the gap.
    """
    radius = float(np.linalg.norm(hull_vertices, axis=1).max())
    # A point-mass flight is integrated (and bounded) only up to its horizon: no touchdown
    # before it is an unresolved flight, not a flight without touchdown.
    tau_asked = t_end - flight.t0_s
    tau_end = flight.reach(tau_asked)
    # Only the ground's gap (the lowest vertex height) is known to be a minimum of smooth
    # functions; for other terrains the curvature bound does not hold.
    accel = flight.point_accel_bound(radius) if terrain.is_flat else math.inf
    search = _Search(flight, terrain, hull_vertices, radius)
    if tau_end <= 0.0:
        return None
    if isinstance(flight, FreeFlight) and hasattr(terrain, "top_height_arguments"):
        hull = np.ascontiguousarray(hull_vertices, dtype=float)
        parabola = np.concatenate([flight.y0[0:6], flight.gravity_m_s2]).astype(float)
        status, a, b, g_a, g_b, evaluated = _compiled_search(
            float(tau_end), parabola, flight.pose_arguments(), hull, radius, flight.body_rate_rad_s,
            search.horizontal_g, float(accel), float(tol_m), MAX_GAP_EVALUATIONS, terrain.gap_sign_arguments(hull),
            terrain.top_height_arguments())
        if status == _GRAZES:
            raise search.grazes(a)
        # The bracket's ends are the only gaps brentq asks for again: no other evaluated time lies
        # inside a piece the search did not split.
        search.gaps, search.evaluated = {a: g_a, b: g_b}, evaluated
        found = None if status == _CLEAR else (a, b)
    else:
        found = _python_search(search, tau_end, accel, tol_m)
    if found is not None:
        a, b = found
        gap = search.gap
        if gap(a) <= 0.0:
            raise FlightStartsInContact(
                f"flight from t = {flight.t0_s:.9g} s: gap {gap(a):.3g} m at t = {flight.t0_s + a:.9g} s "
                f"and {gap(b):.3g} m at t = {flight.t0_s + b:.9g} s, no positive gap before")
        return flight.t0_s + brentq(gap, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    if isinstance(flight, PointMassFlight) and not flight.bound:
        raise FlightUnresolved(f"flight from t = {flight.t0_s:.9g} s: the centre of mass escapes, no touchdown "
                               f"by t = {flight.t0_s + tau_end:.9g} s")
    if tau_end < tau_asked:
        raise FlightUnresolved(f"flight from t = {flight.t0_s:.9g} s: no touchdown found before the centre of mass "
                               f"sank {FLOOR_RADII:g} hull radii below z = 0, at t = {flight.t0_s + tau_end:.9g} s")
    return None


def _python_search(search: _Search, tau_end: float, accel: float, tol_m: float) -> tuple[float, float] | None:
    """``first_contact``'s search in Python, for any flight and terrain: the first piece that
    brackets the touchdown or shows the flight starting in contact, or ``None``."""
    flight, radius, gap = search.flight, search.radius, search.gap
    # Pieces still to examine, the leftmost last; everything left of the piece on top is clear.
    pieces = [(0.0, tau_end)]
    trend = math.inf
    while pieces:
        a, b = pieces.pop()
        if search.out_of_reach(a, b):
            trend = math.inf
            continue
        # A flight starts where a contact ends, at a gap of zero up to the event's rounding.
        g_a, g_b = max(gap(a), 0.0), gap(b)
        width = b - a
        speed = flight.point_speed_bound(a, b, radius)
        sag = accel * width * width / 8.0 if math.isfinite(accel) else math.inf
        # Deepest the gap can dip below its ends' values inside the piece, by either bound.
        unseen = min(0.5 * speed * width, sag)
        indivisible = width <= _ULPS * math.ulp(max(abs(b), 1.0))
        if g_b >= 0.0:
            lowest = max(0.5 * (g_a + g_b - speed * width), min(g_a, g_b) - sag)
            if lowest > -tol_m or indivisible:
                trend = (g_b - g_a) / width
                continue
        elif unseen <= tol_m or indivisible:
            return a, b
        # Halved where the hull may leave the terrain's reach within the piece: parts of the
        # halves may then be cleared whole (out_of_reach), which cutting near `a` would lose.
        cut = (0.5 * (a + b) if search.may_leave_reach(a, b)
               else _cut(a, b, g_a, g_b, trend, flight.point_speed_bound(a, a, radius), accel, tol_m))
        pieces += [(cut, b), (a, cut)]
    return None
