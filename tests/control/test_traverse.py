"""The traverse to a goal (strategy.traverse, behind /hop_to and the traverse study): its legs,
its budget and its refusals, on a rover whose hops follow eqs. 30-31 exactly, and once on the
simulation."""

import math

import numpy as np
import pytest

from hop_sim import config, scenario
from hop_sim.control import planner, strategy
from hop_sim.control.planner import PlanError
from hop_sim.control.settings import Settings
from hop_sim.model.gravity import UniformGravity

G = 1e-4
THETA = 0.9
K = math.sqrt(0.3 * G / math.sin(2 * THETA)) / 20.0   # the trial at beta 20 flies 0.3 m


def _upright() -> np.ndarray:
    state = np.zeros(13)
    state[2], state[9] = 0.1, 1.0
    return state


def _ideal_hop(calls: list):
    """A rover whose hop at beta flies eq. 31's distance for v_h = K beta along the direction
    its pair and sign give (planner.hop_directions) and rests where it lands."""
    def hop(state, pair, sign, beta):
        calls.append(beta)
        heading = next(h for h, p, s in planner.hop_directions(state[6:10]) if (p, s) == (pair, sign))
        d = (K * beta) ** 2 * math.sin(2 * THETA) / G
        rest = state.copy()
        rest[0] += d * math.cos(heading)
        rest[1] += d * math.sin(heading)
        return strategy.Landed(K * beta, THETA, (float(state[0]), float(state[1]), 0.1), rest)
    return hop


def _traverse(goal, tolerance=0.01, max_hops=10, method="paper", hop=None, calls=None):
    settings = Settings(g_m_s2=G)
    return strategy.traverse(None, UniformGravity(G), _upright(), hop or _ideal_hop(calls if calls is not None else []),
                             goal, tolerance, max_hops, method, "", settings)


def test_a_trial_then_one_planned_hop_reach_the_goal_of_an_ideal_rover():
    calls = []
    done = _traverse((3.0, 0.0), calls=calls)
    assert done.success and done.reason == "" and done.final_distance_m < 1e-9
    assert [leg.trial for leg in done.legs] == [True, False] and done.trial_hops == 1
    assert calls[0] == 20.0
    assert done.legs[0].rest_xy == pytest.approx((0.3, 0.0)) and done.legs[1].aimed_m == pytest.approx(2.7)
    # Re-calibrated by its own hop, at the beta it flew.
    assert done.calibration.beta_trial_rad_s2 == calls[1] and done.calibration.k_m_s == pytest.approx(K)


def test_a_goal_behind_and_aside_is_reached_along_the_nearest_hop_directions():
    done = _traverse((-2.0, 1.5), tolerance=0.05)
    assert done.success, done.reason
    assert done.final_distance_m <= 0.05


def test_the_budget_ends_it_saying_where_the_rover_is():
    done = _traverse((3.0, 0.0), max_hops=1)
    assert not done.success and done.reason == "the budget of 1 hops is spent 2.7 m from the goal"
    assert len(done.legs) == 1 and done.final_xy == pytest.approx((0.3, 0.0))


def test_a_hop_that_does_not_rest_ends_it_with_the_reason():
    def falls_over(state, pair, sign, beta):
        return strategy.Landed(K * beta, THETA, (0.0, 0.0, 0.1), None, "not at rest within hop.max_time_s")
    done = _traverse((3.0, 0.0), hop=falls_over)
    assert not done.success and done.reason == "hop 1 failed: not at rest within hop.max_time_s"
    assert done.legs == ()


@pytest.mark.parametrize("goal, tolerance, max_hops, method, words", [
    ((math.nan, 0.0), 0.5, 10, "paper", "goal (nan, 0.0) m: must be finite numbers"),
    ((60.0, 0.0), 0.5, 10, "paper", "goal 60 m away is beyond range (hop_to_range_m = 50 m)"),
    ((1.0, 0.0), 0.0, 10, "paper", "tolerance = 0.0 m: must be a finite number > 0"),
    ((1.0, 0.0), 0.5, 0, "paper", "max_hops = 0: must be an integer >= 1"),
    ((1.0, 0.0), 0.5, 10, "flat", "method = 'flat': available methods are paper, shooting, model")])
def test_a_bad_goal_is_refused_before_any_hop(goal, tolerance, max_hops, method, words):
    calls = []
    with pytest.raises(PlanError, match=f"^{words}".replace("(", r"\(").replace(")", r"\)")):
        _traverse(goal, tolerance, max_hops, method, calls=calls)
    assert calls == []


def test_on_the_simulation_the_model_planner_reaches_a_goal_on_flat_ground():
    sc = scenario.build(config.load())
    settings = Settings(follow="rest")
    sim = sc.simulation
    done = strategy.traverse(sim, sim.gravity, sc.start_state(), strategy.simulated_hop(sim, settings), (3.0, 0.0), 0.5,
                             10, "model", "touchdown", settings)
    assert done.success, done.reason
    assert done.final_distance_m <= 0.5 and done.legs[0].trial


def test_the_model_corrects_itself_by_the_calibrating_hop_made_as_it_was_made():
    # From this flat-ground start towards (1.99, 1.45) m the fifth hop, a trial, tips the cube
    # from body -x up onto its top (-z up): the next hop brakes the x pair, whose axis was
    # vertical before the trial. The model's correction repeats the trial with the trial's own
    # pair (y); repeated with the x pair from there it barely moved (v_h 1.4e-5 m/s), the
    # correction came out ~2,000x and every predicted hop flew off ("lands nowhere").
    sc = scenario.build(config.load(overrides=["start.x_m=0.1566161051102246", "start.y_m=0.6446413931084403"]))
    settings = Settings(follow="rest")
    sim = sc.simulation
    done = strategy.traverse(sim, sim.gravity, sc.start_state(), strategy.simulated_hop(sim, settings),
                             (1.9876430340186277, 1.4492160544123251), 0.5, 10, "model", "touchdown", settings)
    assert done.success, done.reason
    assert [leg.trial for leg in done.legs][:5] == [True, False, True, False, True]


def test_a_plan_refused_on_a_weak_hops_calibration_is_answered_by_a_fresh_trial():
    """A planned hop that barely takes off (v_h 1/50 of eq. 30's, as off a rock edge) calibrates
    a k so low that the next plan asks beta > beta_max: the traverse makes a trial hop there
    and goes on, instead of ending."""
    calls = []
    ideal = _ideal_hop(calls)

    def weak_second(state, pair, sign, beta):
        landed = ideal(state, pair, sign, beta)
        if len(calls) == 2:
            return strategy.Landed(landed.v_h_m_s / 50.0, THETA, landed.takeoff_m, state.copy())
        return landed
    done = _traverse((3.0, 0.0), hop=weak_second, calls=calls)
    assert done.success, done.reason
    assert [leg.trial for leg in done.legs] == [True, False, True, False]
    assert calls[2] == 20.0 and done.final_distance_m < 1e-9


def test_a_plan_refused_on_a_trials_calibration_ends_the_traverse():
    def weak(state, pair, sign, beta):
        landed = _ideal_hop([])(state, pair, sign, beta)
        return strategy.Landed(landed.v_h_m_s / 50.0, THETA, landed.takeoff_m, landed.rest_state)
    done = _traverse((3.0, 0.0), hop=weak)
    assert not done.success and done.reason.startswith("hop 2: ") and "beta" in done.reason
    assert [leg.trial for leg in done.legs] == [True]


def test_stopping_in_the_rest_ensemble_ends_the_traverse_stopped_keeping_its_calibration():
    # Asked at the top of each leg, before each hop and before each ensemble member's hop: the
    # fourth ask is the first member's trial of the second leg's rest ensemble.
    sc = scenario.build(config.load())
    settings = Settings(follow="rest")
    sim = sc.simulation
    asked, hops = [], []

    def hop(state, pair, sign, beta):
        hops.append(beta)
        return strategy.simulated_hop(sim, settings)(state, pair, sign, beta)

    def stopping() -> bool:
        asked.append(True)
        return len(asked) >= 4

    done = strategy.traverse(sim, sim.gravity, sc.start_state(), hop, (3.0, 0.0), 0.5, 10, "model", "rest", settings,
                             uncertainty=strategy.RestUncertainty(members=2), stopping=stopping)
    assert not done.success and done.reason == "stopped"
    assert len(asked) == 4 and hops == [settings.beta_trial_rad_s2] and len(done.legs) == 1
    # The second leg was a planned one (the fourth ask was not the one before a second trial).
    assert not strategy.needs_trial(done.calibration, *done.final_xy, settings)
    assert done.calibration is not None and done.calibration.beta_trial_rad_s2 == settings.beta_trial_rad_s2
