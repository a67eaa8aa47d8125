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
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import BDF, LSODA, Radau
from scipy.optimize import brentq

__all__ = ["Stretch", "integrate"]

_SOLVERS = {"LSODA": LSODA, "BDF": BDF, "Radau": Radau}
_EPS = np.finfo(float).eps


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
    steps' ends: the test reads only signs; the roots are the event's own."""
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
            roots = [brentq(lambda s, event=events[i]: event(s, sol(s)), t_old, t, xtol=4 * _EPS, rtol=4 * _EPS)
                     for i in active]
            # The earliest root ends the stretch (ties: the first event, as solve_ivp's sort).
            first = min(range(len(active)), key=lambda k: roots[k] if t > t_old else -roots[k])
            ts.append(roots[first])
            ys.append(sol(roots[first]))
            return Stretch(np.array(ts), np.vstack(ys).T, active[first], False, "A termination event occurred.")
        ts.append(t)
        ys.append(y)
        if solver.status == "finished":
            return Stretch(np.array(ts), np.vstack(ys).T, None, False,
                           "The solver successfully reached the end of the integration interval.")
        g = g_new
