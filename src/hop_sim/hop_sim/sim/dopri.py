"""Dormand-Prince 5(4) steps in compiled code: ``integrator.method = RK45`` where the
right-hand side is compiled (``rhs.contact_derivative``).

The method, its step-size control and its dense output are those of
``scipy.integrate.RK45`` (Dormand & Prince 1980, Hairer, Norsett & Wanner, "Solving Ordinary
Differential Equations I", II.4-II.6; the quartic interpolant with Shampine's optimal c6):
local extrapolation from the 4th-order estimate, the RMS norm of the error over
``atol + rtol * max(|y|, |y_new|)``, a new step of ``0.9 * err^(-1/5)`` times the old one,
bounded to [0.2, 10] and never larger right after a rejection. ``advance`` takes those steps
one after the other with the right-hand side and the test of the gap's sign (the segment's
terminal event) inside one compiled loop, so no Python runs per step; it returns to its
caller (``integrate.integrate``) at the segment's end, at a step across which the gap's sign
changed, at a rock the terrain has not built yet, when its buffers are full, or after
``max_evals`` evaluations. The caller starts the solver as scipy does (``RK45``'s first
derivative and initial step), builds missing rocks through the Python route and locates the
event on the step's dense output (``dense``).

A step that meets an unbuilt rock is taken again from its start once the rock is built, with
the same step size and the same rejection state, and the abandoned attempt is not counted, so
neither the steps nor the count of evaluations depend on which rocks a process had built
before.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from hop_sim.model.attitude import _rotation
from hop_sim.model.separation import gap_sign_of
from hop_sim.sim.rhs import contact_derivative

__all__ = ["BUDGET", "END", "EVENT", "FULL", "MISSING", "TOO_SMALL", "advance", "dense", "placed"]

#: How ``advance`` stopped.
END, EVENT, MISSING, FULL, BUDGET, TOO_SMALL = range(6)

_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
])
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
#: Dense output: y(t_old + x h) = y_old + h * (K.T @ _P) @ [x, x^2, x^3, x^4].
_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0
_ERROR_EXPONENT = -1.0 / 5.0

_jit = nb.njit(cache=True, nogil=True)


@_jit
def placed(hull, y):
    """The rover's hull vertices ``hull`` (n, 3, body frame) at the pose of the state ``y``."""
    rot = _rotation(y[6:10])
    out = np.empty_like(hull)
    for i in range(hull.shape[0]):
        for a in range(3):
            out[i, a] = hull[i, 0] * rot[a, 0] + hull[i, 1] * rot[a, 1] + hull[i, 2] * rot[a, 2] + y[a]
    return out


@_jit
def _step(t, y, f, h, dynamics, wrench, K):
    """One Dormand-Prince step of size ``h`` from ``(t, y)`` with ``f = dy/dt`` there: stages in
    ``K`` (7, n), the last the derivative at the new state. ``(y_new, stages evaluated, None)``,
    or where a stage could not be evaluated: ``(its state, stages evaluated, its time)``."""
    n = y.shape[0]
    K[0] = f
    for s in range(1, 6):
        stage = np.zeros(n)
        for j in range(s):
            stage += _A[s, j] * K[j]
        stage = y + stage * h
        k = contact_derivative(t + _C[s] * h, stage, dynamics, wrench)
        if k.shape[0] == 0:
            return stage, s, t + _C[s] * h
        K[s] = k
    total = np.zeros(n)
    for j in range(6):
        total += _B[j] * K[j]
    y_new = y + h * total
    k = contact_derivative(t + h, y_new, dynamics, wrench)
    if k.shape[0] == 0:
        return y_new, 6, t + h
    K[6] = k
    return y_new, 6, np.nan


@_jit
def _error_norm(K, h, y, y_new, rtol, atol):
    """The RMS norm of the step's error estimate, each component over its tolerance."""
    total = 0.0
    n = y.shape[0]
    for i in range(n):
        e = 0.0
        for j in range(7):
            e += _E[j] * K[j, i]
        e *= h
        scale = atol[i] + max(abs(y[i]), abs(y_new[i])) * rtol
        total += (e / scale) ** 2
    return np.sqrt(total / n)


@_jit
def advance(t, y, f, h_abs, rejected, t_end, rtol, atol, max_step, dynamics, wrench, watch, hull, gap_arguments,
            direction, g, max_evals, ts, ys, K):
    """Steps from ``(t, y)`` (``f`` its derivative, ``h_abs`` the next step size, ``rejected``:
    whether the step being retried was rejected) towards ``t_end``, the accepted ones written to
    ``ts`` (m,) and ``ys`` (m, n), until one of: ``t_end`` reached (``END``); where ``watch``,
    the gap's sign (``g`` its value at ``t``) crossed zero in ``direction`` over the last step
    (``EVENT``: the step is ``t_old`` to ``t``, its stages in ``K``); a stage the compiled route cannot
    evaluate (``MISSING``: the state stays at the step's start; ``at_t``, ``at_y`` name the
    stage); the buffers full (``FULL``); ``max_evals`` evaluations (``BUDGET``); a step below
    ten spacings of ``t`` (``TOO_SMALL``).

    Returns ``(status, steps written, t, y, f, h_abs, rejected, g, t_old, y_old, evaluations,
    at_t, at_y)``."""
    n_out = 0
    evals = 0
    t_old, y_old = t, y
    while True:
        if n_out == ts.shape[0]:
            return FULL, n_out, t, y, f, h_abs, rejected, g, t_old, y_old, evals, np.nan, y
        if evals >= max_evals:
            return BUDGET, n_out, t, y, f, h_abs, rejected, g, t_old, y_old, evals, np.nan, y
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if not rejected:            # (a step retried after a missing rock keeps its size)
            h_abs = min(h_abs, max_step) if h_abs > max_step else max(h_abs, min_step)
        while True:
            if h_abs < min_step:
                return TOO_SMALL, n_out, t, y, f, h_abs, rejected, g, t_old, y_old, evals, np.nan, y
            t_new = min(t + h_abs, t_end)
            h = t_new - t
            h_abs = abs(h)
            y_new, used, at_t = _step(t, y, f, h, dynamics, wrench, K)
            if not np.isnan(at_t):
                # Not counted: the attempt is made again, as it would have been made once with
                # the rock built, so the count does not depend on what was built before.
                return MISSING, n_out, t, y, f, h_abs, rejected, g, t_old, y_old, evals, at_t, y_new
            evals += used
            error = _error_norm(K, h, y, y_new, rtol, atol)
            if error < 1.0:
                factor = _MAX_FACTOR if error == 0.0 else min(_MAX_FACTOR, _SAFETY * error ** _ERROR_EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                rejected = False
                break
            h_abs *= max(_MIN_FACTOR, _SAFETY * error ** _ERROR_EXPONENT)
            rejected = True
        t_old, y_old = t, y
        t, y, f = t_new, y_new, K[6].copy()
        ts[n_out] = t
        ys[n_out] = y
        n_out += 1
        g_new = gap_sign_of(placed(hull, y), gap_arguments) if watch else g
        if watch and ((direction >= 0.0 and g <= 0.0 <= g_new) or (direction <= 0.0 and g >= 0.0 >= g_new)):
            return EVENT, n_out, t, y, f, h_abs, rejected, g_new, t_old, y_old, evals, np.nan, y
        if t >= t_end:
            return END, n_out, t, y, f, h_abs, rejected, g_new, t_old, y_old, evals, np.nan, y
        g = g_new


def dense(t_old: float, t: float, y_old: np.ndarray, K: np.ndarray):
    """The step's dense output ``sol(s)`` on [t_old, t] (scipy's ``RkDenseOutput`` for
    ``RK45``): the quartic interpolant through the step's stages ``K``."""
    h = t - t_old
    Q = K.T @ _P

    def sol(s: float) -> np.ndarray:
        x = (s - t_old) / h
        x2 = x * x
        x3 = x2 * x
        return h * (Q @ np.array([x, x2, x3, x3 * x])) + y_old
    return sol
