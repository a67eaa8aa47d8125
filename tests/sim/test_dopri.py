"""Compiled Dormand-Prince steps (sim/dopri.py) against scipy's RK45, whose method, step control
and dense output they are: the same take-off, the same steps, the same contact end; and the
same steps whichever rocks a process had built before."""

import math

import numpy as np
import pytest
from scipy.integrate import RK45

from hop_sim import config, scenario
from hop_sim.sim import dopri, hop as hop_module, integrate as integrate_module
from hop_sim.sim.integrate import integrate

SPOT = (0.175, 0.556, 0.3)          # a rocks_11_12cm spot on several rocks


def _without_kernel(event):
    """``event`` without its compiled sign: ``integrate`` then steps scipy's RK45 from Python."""
    def plain(t, y):
        return event(t, y)
    for name in ("terminal", "direction", "sign"):
        if hasattr(event, name):
            setattr(plain, name, getattr(event, name))
    return plain


def _scipy_route(monkeypatch):
    def stepped_by_scipy(fun, t0, t_end, y0, method, rtol, atol, max_step, events):
        return integrate(fun, t0, t_end, y0, method, rtol, atol, max_step, [_without_kernel(e) for e in events])
    monkeypatch.setattr(hop_module, "integrate", stepped_by_scipy)


def _rocks(*overrides):
    sc = scenario.build(config.load(overrides=["terrain.preset=rocks_11_12cm", "contact.friction_mu=0.75",
                                               "integrator.method=RK45", *overrides]))
    return sc, sc.rest_at(*SPOT)


def test_the_compiled_steps_are_scipys_rk45_on_flat_ground(monkeypatch):
    # The routes differ only in the order of the sums (loops against numpy's dot). The error
    # estimate is a difference of nearly equal stages, so that rounding moves it by ~1e-8 and
    # the step sizes by a fifth of that; the solution itself stays at rounding's size on flat
    # ground, which is well conditioned.
    sc = scenario.build(config.load(overrides=["integrator.method=RK45"]))
    compiled = sc.simulation.run(sc.start_state(), sc.brake, follow="takeoff")
    _scipy_route(monkeypatch)
    stepped = sc.simulation.run(sc.start_state(), sc.brake, follow="takeoff")
    assert compiled.ok and stepped.ok
    assert compiled.rhs_evaluations == stepped.rhs_evaluations
    assert compiled.t.shape == stepped.t.shape
    assert np.max(np.abs(compiled.t - stepped.t)) < 1e-8
    assert compiled.takeoff.v_h_m_s == pytest.approx(stepped.takeoff.v_h_m_s, rel=1e-12)
    assert compiled.takeoff.theta_h_rad == pytest.approx(stepped.takeoff.theta_h_rad, abs=1e-12)
    assert compiled.takeoff.time_s == pytest.approx(stepped.takeoff.time_s, abs=1e-13)


def test_on_rocks_a_contact_segment_takes_scipys_steps_and_ends_at_the_same_contact_end():
    sc, start = _rocks()
    sim = sc.simulation
    # The first segment after the brake (0.05 s): its state, integrated from the rest.
    run = sim.start(start, sc.brake, follow="takeoff")
    while run.t < sc.brake.breakpoints[-1] - 1e-12:
        run.advance()
    t0, y0 = run.t, run.y.copy()
    evaluations = hop_module._Evaluations()
    fun = sim._fun(sc.brake.phase(t0), evaluations, t0)
    gap_event = sim._events()[0]
    gap_event.direction = 1.0
    atol = hop_module._ATOL
    compiled = integrate(fun, t0, t0 + 1.0, y0, "RK45", 1e-8, atol, math.inf, [gap_event])
    stepped = integrate(fun, t0, t0 + 1.0, y0, "RK45", 1e-8, atol, math.inf, [_without_kernel(gap_event)])
    assert compiled.event == stepped.event == 0 and not compiled.failed
    assert len(compiled.t) == len(stepped.t) > 20
    # As on flat ground the step sizes differ by the error estimate's rounding (here up to
    # ~3e-8 s), and in contact different steps are different discretisations: the states then
    # differ by the integrator's own error (rtol 1e-8, grown through the contact), not by
    # rounding. Measured: 2.7e-8 s, 1.1e-12 s at the contact end, 3e-6 of a state's scale.
    assert np.max(np.abs(compiled.t[:-1] - stepped.t[:-1])) < 1e-7
    assert compiled.t[-1] == pytest.approx(stepped.t[-1], abs=1e-10)
    scale = np.abs(stepped.y).max(axis=1, keepdims=True)
    assert np.max(np.abs(compiled.y - stepped.y) / scale) < 3e-5


def test_the_steps_do_not_depend_on_which_rocks_were_built_before(monkeypatch):
    # A terrain builds its rocks as they are first needed. Here the rover rolls onto rocks the
    # placement did not touch: the compiled loop returns at the first stage that needs one,
    # Python builds it, and the step is taken again from its start. The second run on the same
    # terrain finds them built and must take the same steps.
    overrides = ["terrain.preset=rocks_5_6cm", "contact.friction_mu=0.75", "integrator.method=RK45"]
    start = scenario.build(config.load(overrides=overrides)).rest_at(-0.3220686343904622, -0.530787377351464, 0.0)
    fresh = scenario.build(config.load(overrides=overrides))
    stops = []
    advance = dopri.advance

    def watched(*arguments):
        out = advance(*arguments)
        stops.append(out[0])
        return out
    monkeypatch.setattr(dopri, "advance", watched)
    building = fresh.simulation.run(start, fresh.brake, follow="takeoff")
    assert stops.count(dopri.MISSING) >= 3
    stops.clear()
    built = fresh.simulation.run(start, fresh.brake, follow="takeoff")
    assert dopri.MISSING not in stops
    assert built.ok and np.array_equal(built.t, building.t) and np.array_equal(built.y, building.y)
    assert built.rhs_evaluations == building.rhs_evaluations


def test_the_dense_output_is_scipys_quartic():
    def fun(t, y):
        return np.array([y[1], -y[0] + math.sin(3 * t)])
    solver = RK45(fun, 0.0, np.array([1.0, 0.0]), 5.0, rtol=1e-6, atol=1e-9)
    solver.step()
    solver.step()
    reference = solver.dense_output()
    sol = dopri.dense(solver.t_old, solver.t, reference.y_old, solver.K)
    for s in np.linspace(solver.t_old, solver.t, 7):
        assert sol(s) == pytest.approx(reference(s), rel=1e-14, abs=1e-16)


def test_a_budget_of_evaluations_stops_the_compiled_steps_with_the_stalled_message():
    sc, start = _rocks("integrator.max_rhs_evaluations=300")
    result = sc.simulation.run(start, sc.brake, follow="takeoff")
    assert not result.ok
    assert "more than integrator.max_rhs_evaluations = 300 right-hand-side evaluations" in result.error
    assert 300 < result.rhs_evaluations <= 306


def test_rk45_is_a_choice_of_the_integrator_and_a_misspelt_one_is_refused():
    assert "RK45" in integrate_module._SOLVERS
    with pytest.raises(config.ConfigError, match="must be LSODA, BDF, Radau or RK45"):
        scenario.build(config.load(overrides=["integrator.method=rk45"]))


def test_a_backward_or_empty_stretch_is_stepped_by_scipy():
    # The compiled loop steps forward only; trajectory() may be asked to go back in time.
    sc = scenario.build(config.load(overrides=["integrator.method=RK45"]))
    sim = sc.simulation
    t, y = sim.trajectory(sc.start_state(), 0.01, sc.brake)
    back_t, back_y = sim.trajectory(y[:, -1], 0.0, sc.brake, t0=0.01)
    assert back_t[-1] == 0.0 and len(back_t) > 2
    assert np.max(np.abs(back_y[0:3, -1] - sc.start_state()[0:3])) < 1e-9
    still_t, _ = sim.trajectory(sc.start_state(), 0.0)
    assert list(still_t) == [0.0, 0.0]


def test_a_stage_the_python_route_cannot_help_ends_the_segment_with_a_reason(monkeypatch):
    # On a fresh terrain the compiled loop meets rocks not built yet; a Python route that builds
    # nothing would have it retry the same stage for ever.
    overrides = ["terrain.preset=rocks_5_6cm", "contact.friction_mu=0.75", "integrator.method=RK45"]
    start = scenario.build(config.load(overrides=overrides)).rest_at(-0.3220686343904622, -0.530787377351464, 0.0)
    fresh = scenario.build(config.load(overrides=overrides))
    sim = fresh.simulation
    real = hop_module.right_hand_side

    def stuck(*arguments, **keywords):
        fun = real(*arguments, **keywords)
        fun.python_route = lambda _t, _y: None
        return fun
    monkeypatch.setattr(hop_module, "right_hand_side", stuck)
    result = sim.run(start, fresh.brake, follow="takeoff")
    assert not result.ok
    assert "the compiled right-hand side cannot be evaluated where the Python route can" in result.error
