"""One stretch of a hop integrated up to its first terminal event (``hop.py``'s segments).

``integrate`` is ``scipy.integrate.solve_ivp`` with terminal events, reduced to what a segment
needs and with solve_ivp's per-step bookkeeping left out: the solver (``LSODA``, ``BDF`` or
``Radau``) steps as there; after each step the events are evaluated at the step's end and one
whose sign changed in its direction (``g <= 0 <= g_new`` rising, ``g >= 0 >= g_new``
falling, either for direction 0) is located on the step's dense output by ``brentq`` with
solve_ivp's tolerances (``xtol = rtol = 4 eps``); the earliest of those ends the stretch,
at the dense output's state there. The test at a step's end reads only the signs, so an
event may give a cheaper function of the same sign for it (``sign``; the gap's decides at
the first body it sees overlap the rover, ``Terrain.gap_sign``). Same steps, same roots, same states as solve_ivp: only the
overhead per step (its event bookkeeping in arrays, about 20 us) is gone, which on a
take-off of some 600 steps is a tenth of the run.

``RK45`` (Dormand-Prince 5(4), scipy's) where the right-hand side is compiled
(``rhs.right_hand_side``'s ``fun.compiled``) and the gap is the only event (its compiled sign:
``event.kernel``, the rover's hull vertices and the terrain's ``gap_sign_arguments``): the steps are taken in compiled code (``dopri.advance``), the same method
and step control as scipy's ``RK45``, with no Python per step; elsewhere scipy's ``RK45``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import BDF, LSODA, RK45, Radau
from scipy.optimize import brentq

from hop_sim.errors import SimulationError
from hop_sim.sim import dopri

__all__ = ["Stretch", "integrate"]

_SOLVERS = {"LSODA": LSODA, "BDF": BDF, "Radau": Radau, "RK45": RK45}
_EPS = np.finfo(float).eps
#: Steps ``dopri.advance`` writes before it hands them back.
_BUFFER = 512


@dataclass(frozen=True)
class Stretch:
    """An integrated stretch: its times (n,) and states (13, n), the index of the event that
    ended it (``None``: it reached its end, or failed), whether the solver failed, and
    solve_ivp's message for how it ended."""

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    event: int | None
    failed: bool
    message: str


def integrate(fun: Callable[[float, NDArray[np.float64]], NDArray[np.float64]], t0: float, t_end: float,
              y0: NDArray[np.float64], method: str, rtol: float, atol: NDArray[np.float64], max_step: float,
              events: Sequence[Callable[[float, NDArray[np.float64]], float]]) -> Stretch:
    """Integrate ``fun`` from ``(t0, y0)`` to ``t_end`` or the first of the terminal ``events``
    (each ``event(t, y) -> float`` with a ``direction`` attribute, as for solve_ivp). An event
    with a ``sign`` attribute, a function of ``(t, y)`` whose value has the event's sign
    (negative, zero or positive exactly when the event's value is), is tested by it at the
    steps' ends: the test reads only signs; the roots are the event's own. For ``RK45``, a
    compiled ``fun``, a forward stretch and no event or the gap alone (an event with a
    ``kernel``), the steps are compiled (``_compiled``)."""
    if (method == "RK45" and getattr(fun, "compiled", None) is not None and t_end > t0
            and (not events or (len(events) == 1 and getattr(events[0], "kernel", None) is not None))):
        return _compiled(fun, t0, t_end, y0, rtol, atol, max_step, events[0] if events else None)
    solver = _SOLVERS[method](fun, t0, y0, t_end, rtol=rtol, atol=atol, max_step=max_step)
    directions = [float(getattr(event, "direction", 0.0)) for event in events]
    signs = [getattr(event, "sign", event) for event in events]
    ts, ys = [t0], [y0]
    g = [event(t0, y0) for event in events]
    while True:
        message = solver.step()
        if solver.status == "failed":
            return Stretch(np.array(ts), np.vstack(ys).T, None, True, message)
        t_old, t, y = solver.t_old, solver.t, solver.y
        g_new = [sign(t, y) for sign in signs]
        active = [i for i, (a, b, d) in enumerate(zip(g, g_new, directions))
                  if (d >= 0.0 and a <= 0.0 <= b) or (d <= 0.0 and a >= 0.0 >= b)]
        if active:
            sol = solver.dense_output()
            first, root = _first_root(events, active, sol, t_old, t)
            ts.append(root)
            ys.append(sol(root))
            return Stretch(np.array(ts), np.vstack(ys).T, active[first], False, _EVENT)
        ts.append(t)
        ys.append(y)
        if solver.status == "finished":
            return Stretch(np.array(ts), np.vstack(ys).T, None, False, _END)
        g = g_new


_EVENT = "A termination event occurred."
_END = "The solver successfully reached the end of the integration interval."


def _first_root(events, active: list[int], sol, t_old: float, t: float) -> tuple[int, float]:
    """The earliest root on [t_old, t] of the ``active`` events along the dense output ``sol``
    (ties: the first event, as solve_ivp's sort): its index in ``active`` and its time."""
    roots = [brentq(lambda s, event=events[i]: event(s, sol(s)), t_old, t, xtol=4 * _EPS, rtol=4 * _EPS)
             for i in active]
    first = min(range(len(active)), key=lambda k: roots[k] if t > t_old else -roots[k])
    return first, roots[first]


def _compiled(fun, t0: float, t_end: float, y0: NDArray[np.float64], rtol: float, atol: NDArray[np.float64],
              max_step: float, event) -> Stretch:
    """``integrate`` for ``RK45`` with its steps in compiled code (``dopri.advance``), started
    as scipy's ``RK45`` starts (its first derivative and initial step, from Python)."""
    start = RK45(fun, t0, y0, t_end, rtol=rtol, atol=atol, max_step=max_step)
    t0, t_end, max_step, rtol = float(t0), float(t_end), float(max_step), float(start.rtol)
    # With no event the loop tests no sign: any hull and flat ground's (no) arguments do.
    hull, arguments = event.kernel if event is not None else (np.zeros((1, 3)), ())
    direction = float(getattr(event, "direction", 0.0))
    tolerance = np.ascontiguousarray(np.broadcast_to(start.atol, y0.shape), dtype=float)
    n = y0.shape[0]
    K, buffer_t, buffer_y = np.empty((7, n)), np.empty(_BUFFER), np.empty((_BUFFER, n))
    t, y, f, h_abs, rejected = t0, start.y, start.f, start.h_abs, False
    g = event(t0, y0) if event is not None else 0.0
    ts, ys = [np.array([t0])], [np.asarray(y0, dtype=float)[:, None]]
    missed = None
    while True:
        left = fun.budget - fun.evaluations.count + 1
        chunk = min(left, 32) if fun.evaluations.interrupted is not None else left
        (status, written, t, y, f, h_abs, rejected, g, t_old, y_old, used, at_t, at_y) = dopri.advance(
            t, y, f, h_abs, rejected, t_end, rtol, tolerance, max_step, fun.compiled, fun.wrench[0], event is not None,
            hull, arguments, direction, g, max(chunk, 1), buffer_t, buffer_y, K)
        ts.append(buffer_t[:written].copy())
        ys.append(buffer_y[:written].T.copy())
        fun.account(used, t)
        if status == dopri.MISSING:
            # The Python route builds the rocks the stage needs, or names the failure; the same
            # stage missed twice means it built nothing the compiled route lacked.
            if missed == (t, at_t):
                raise SimulationError(f"at t = {at_t:.6g} s the compiled right-hand side cannot be evaluated "
                                      "where the Python route can")
            missed = (t, at_t)
            fun.python_route(at_t, at_y)
        elif status == dopri.EVENT:
            sol = dopri.dense(t_old, t, y_old, K)
            _, root = _first_root([event], [0], sol, t_old, t)
            ts[-1][-1], ys[-1][:, -1] = root, sol(root)
            return Stretch(np.concatenate(ts), np.hstack(ys), 0, False, _EVENT)
        elif status == dopri.END:
            return Stretch(np.concatenate(ts), np.hstack(ys), None, False, _END)
        elif status == dopri.TOO_SMALL:
            return Stretch(np.concatenate(ts), np.hstack(ys), None, True,
                           "Required step size is less than spacing between numbers.")
