"""A segment's integration (``sim/integrate.py``) against ``scipy.integrate.solve_ivp``."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hop_sim.sim.integrate import integrate


def _oscillator(t, y):
    # A damped oscillator with a stiff, fast-decaying third component.
    return np.array([y[1], -4.0 * y[0] - 0.1 * y[1], -1e4 * (y[2] - np.cos(t))])


def _events():
    def down(_t, y):
        return y[0]
    down.terminal, down.direction = True, -1.0

    def up(_t, y):
        return y[0] - 0.3
    up.terminal, up.direction = True, 1.0

    def either(_t, y):
        return y[1] + 0.9
    either.terminal = True
    return [down, up, either]


@pytest.mark.parametrize("method", ["LSODA", "BDF", "Radau", "RK45"])
@pytest.mark.parametrize("start, watched, ends_at", [
    ((1.0, 0.0, 1.0), [0], 0),           # falls through y = 0
    ((0.0, 1.0, 1.0), [0, 1], 1),        # rises through 0.3 before it falls through 0
    ((1.0, 0.0, 1.0), [0, 1, 2], 2),     # its speed reaches -0.9 before y = 0
    ((1.0, 0.0, 1.0), [], None),         # no events: to the end
])
def test_a_segment_takes_solve_ivps_steps_and_stops_at_its_first_event(method, start, watched, ends_at):
    events = [_events()[i] for i in watched]
    y0 = np.array(start)
    atol = np.array([1e-10, 1e-10, 1e-10])
    stretch = integrate(_oscillator, 0.0, 3.0, y0, method, 1e-8, atol, np.inf, events)
    sol = solve_ivp(_oscillator, (0.0, 3.0), y0, method=method, rtol=1e-8, atol=atol, events=events or None)
    assert not stretch.failed and stretch.message == sol.message
    assert np.array_equal(stretch.t, sol.t) and np.array_equal(stretch.y, sol.y)
    fired = [i for i, times in enumerate(sol.t_events or []) if len(times)]
    assert fired == ([] if ends_at is None else [watched.index(ends_at)])
    assert stretch.event == (None if ends_at is None else watched.index(ends_at))


def test_a_failing_solver_ends_the_segment_with_its_message():
    def blows_up(_t, y):    # y = 1 / (1 - t): BDF's steps shrink to nothing at t = 1
        return np.array([y[0] ** 2])
    stretch = integrate(blows_up, 0.0, 2.0, np.array([1.0]), "BDF", 1e-8, np.array([1e-10]), np.inf, [])
    sol = solve_ivp(blows_up, (0.0, 2.0), np.array([1.0]), method="BDF", rtol=1e-8, atol=np.array([1e-10]))
    assert stretch.failed and sol.status == -1
    assert stretch.message == sol.message == "Required step size is less than spacing between numbers."
    assert np.array_equal(stretch.t, sol.t)
