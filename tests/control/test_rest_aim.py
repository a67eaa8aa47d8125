"""Aiming at the rest point (``aim: rest``; the study's ``model_rest``): the ensemble of
perturbed models (strategy.RestUncertainty, member_simulations, rest_predictor) and the plan
that puts its median rest distance on the target (strategy.plan_rest)."""

import math

import numpy as np
import pytest

from hop_sim import config, scenario
from hop_sim.control import planner, strategy
from hop_sim.control.planner import PlanError
from hop_sim.control.settings import Settings


@pytest.fixture(scope="module")
def flat():
    return scenario.build(config.load())


def test_members_are_reproducible_within_their_bands_and_nested(flat):
    sim = flat.simulation
    u = strategy.RestUncertainty(members=6, seed=3)
    a, b = strategy.member_simulations(sim, u), strategy.member_simulations(sim, u)
    assert [m.contact for m in a] == [m.contact for m in b]
    bigger = strategy.member_simulations(sim, strategy.RestUncertainty(members=9, seed=3))
    assert [m.contact for m in bigger[:6]] == [m.contact for m in a]
    other = strategy.member_simulations(sim, strategy.RestUncertainty(members=6, seed=4))
    assert [m.contact for m in other] != [m.contact for m in a]
    for m in bigger:
        assert 1 / 1.2 <= m.contact.friction_mu / sim.contact.friction_mu <= 1.2
        assert 1 / 1.5 <= m.contact.damping_n_s_m3 / sim.contact.damping_n_s_m3 <= 1.5
        assert 1 / 2.0 <= m.contact.v_eps_m_s / sim.contact.v_eps_m_s <= 2.0
        assert m.contact.youngs_modulus_pa == sim.contact.youngs_modulus_pa   # the resting state stays at rest
        assert m.terrain is sim.terrain and m.model is sim.model


@pytest.mark.parametrize("kwargs, words", [
    ({"members": 1}, "members = 1"), ({"members": 2.5}, "members = 2.5"),
    ({"friction_factor": 0.9}, "friction_factor = 0.9"), ({"v_eps_factor": math.nan}, "v_eps_factor = nan")])
def test_a_bad_rest_uncertainty_is_refused_naming_the_value(kwargs, words):
    with pytest.raises(PlanError, match=words.replace(".", r"\.")):
        strategy.RestUncertainty(**kwargs)


@pytest.mark.parametrize("aim, method, reason", [
    ("", "paper", None), ("touchdown", "shooting", None), ("rest", "model", None),
    ("rest", "paper", "needs method = 'model'"), ("Rest", "model", "must be touchdown or rest")])
def test_check_aim(aim, method, reason):
    if reason is None:
        assert strategy.check_aim(aim, method) == (aim or "touchdown")
    else:
        with pytest.raises(PlanError, match=reason):
            strategy.check_aim(aim, method)


def _known_rest(ratio: float, spread: float):
    """A hop whose first touchdown is c beta^2 and whose members rest at ratio x that times
    1 + spread x (a fixed set of offsets with median 0)."""
    c = 1e-3
    offsets = np.linspace(-1.0, 1.0, 9)

    def touchdown(beta):
        return planner.Prediction(c * beta * beta, 3e-4 * beta, 0.9, 10.0)

    def rest(beta):
        d = c * beta * beta
        rests = tuple(ratio * d * (1.0 + spread * o) for o in offsets)
        return strategy.RestPrediction(beta, (d,) * len(rests), rests, tuple((r, 0.0, 0.1) for r in rests), 0)
    return touchdown, rest


def test_plan_rest_puts_the_median_on_the_target_for_a_known_rest_law():
    # Rest = 1.6 x first touchdown (the flat-ground order of magnitude): the first round aims
    # the touchdown at the target (median 1.6 x target), the second at target / 1.6, where the
    # median is the target to the model planner's 2e-4 in beta (so ~4e-4 in distance).
    calibration = planner.calibrate(3e-4 * 20.0, 20.0, 0.9, 0.0, 0.0)
    touchdown, rest = _known_rest(1.6, 0.4)
    plan, prediction = strategy.plan_rest(2.0, calibration, touchdown, rest, Settings())
    assert prediction.median_m == pytest.approx(2.0, rel=1e-3)
    assert prediction.beta_rad_s2 == plan.beta_rad_s2
    assert plan.beta_rad_s2 == pytest.approx(math.sqrt(2.0 / 1.6 / 1e-3), rel=1e-3)
    low, high = prediction.band_m
    assert low == pytest.approx(2.0 * (1 - 0.4 * 0.9), rel=1e-3) and high == pytest.approx(2.0 * (1 + 0.4 * 0.9), rel=1e-3)
    assert prediction.point == pytest.approx((prediction.median_m, 0.0, 0.1))


@pytest.fixture(scope="module")
def flat_trial(flat):
    """The flat-ground start, its hop direction along +x and the trial's calibration there."""
    settings = Settings(follow="rest")
    state = flat.start_state()
    pair, sign, _ = strategy.direction(0.0, state)
    calibration, _ = strategy.trial(flat.simulation, state, pair, sign, settings)
    return flat, settings, state, pair, sign, calibration


def test_the_rest_ensemble_on_flat_ground_is_deterministic_and_settles(flat_trial):
    # Four members from the flat-ground start, each corrected by its own trial: every one
    # takes off, touches down and comes to rest; the same call twice gives the same numbers.
    sc, settings, state, pair, sign, calibration = flat_trial
    u = strategy.RestUncertainty(members=4)
    first = strategy.rest_predictor(sc.simulation, state, pair, sign, settings, calibration, u)(40.0)
    again = strategy.rest_predictor(sc.simulation, state, pair, sign, settings, calibration, u)(40.0)
    assert first == again
    assert first.unsettled == 0 and len(first.rest_m) == 4
    low, high = first.band_m
    assert low <= first.median_m <= high
    # Corrected by the trial, the members' first touchdowns agree far better than their rests.
    assert np.ptp(first.touchdown_m) < 0.25 * np.ptp(first.rest_m)


def test_stopping_ends_the_rest_ensemble_before_the_next_members_hop(flat_trial):
    # Asked before each member's hop: true at the third ask, the first two members' trials ran
    # and no other hop does; a predictor whose stopping turns true later stops at its next beta.
    sc, settings, state, pair, sign, calibration = flat_trial
    u = strategy.RestUncertainty(members=4)
    asked = []

    def stopping() -> bool:
        asked.append(True)
        return len(asked) >= 3

    with pytest.raises(strategy.Stopped):
        strategy.rest_predictor(sc.simulation, state, pair, sign, settings, calibration, u, stopping=stopping)
    assert len(asked) == 3
    stop = []
    predict = strategy.rest_predictor(sc.simulation, state, pair, sign, settings, calibration, u,
                                      stopping=lambda: bool(stop))
    stop.append(True)
    with pytest.raises(strategy.Stopped, match="stopped"):
        predict(40.0)
