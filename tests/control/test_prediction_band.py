"""The band of a prediction (``strategy.prediction_band``, ``/plan_hop``'s ``ensemble``): the
model and N perturbed models of it (``hop_sim.sim.uncertainty``), each corrected by the trial,
at the planned beta to the first touchdown. A seed gives the same band; the band is ordered,
holds the central prediction on flat ground and is narrow there; the members are those of the
take-off ensemble's draws (model and tilt); bad sizes and a point-mass field are refused."""

import math

import numpy as np
import pytest

from hop_sim import config, scenario
from hop_sim.control import planner, strategy
from hop_sim.control.planner import PlanError
from hop_sim.control.settings import Settings
from hop_sim.sim import uncertainty
from hop_sim.study import ensemble

NAMES = ("distance_m", "v_h_m_s", "theta_h_rad")


@pytest.fixture(scope="module")
def flat():
    """The default flat-ground model, its trial from the start and the paper's plan for 1 m."""
    built = scenario.build(config.load())
    sim, state, settings = built.simulation, built.start_state(), Settings()
    pair, sign, heading = strategy.direction(0.0, state)
    cal, _trial = strategy.trial(sim, state, pair, sign, settings)
    plan = strategy.plan("paper", 1.0, cal, sim.gravity, settings, heading, state[:2])
    return sim, state, pair, sign, settings, cal, plan


def _band(flat, members: int, seed: int = 0) -> strategy.PredictionBand:
    sim, state, pair, sign, settings, cal, plan = flat
    return strategy.prediction_band(sim, state, pair, sign, settings, cal, plan.beta_rad_s2, members, seed=seed)


def test_a_seed_gives_the_same_band_and_a_larger_one_starts_with_its_members(flat):
    a, b = _band(flat, 8), _band(flat, 8)
    assert a == b
    assert _band(flat, 10).members[:8] == a.members
    other = _band(flat, 8, seed=1)
    assert other.central == a.central and other.members != a.members


def test_on_flat_ground_the_band_is_ordered_holds_the_model_and_is_narrow(flat):
    sim, state, pair, sign, settings, cal, plan = flat
    band = _band(flat, 8)
    # The central prediction is model_predictor's at the plan's beta (the same trial correction).
    assert band.central == strategy.model_predictor(sim, state, pair, sign, settings, cal)(plan.beta_rad_s2)
    assert len(band.touched_down) == 8
    c = band.central
    for name in NAMES:
        low, high = band.band(name)
        assert low <= getattr(c, name) <= high, name
    # Bounds on every member, from the perturbations one at a time at their extremes (flat,
    # 1 m, measured): the trial's correction takes k out, so v_h moves only by how far it is
    # from proportional to beta: Young's modulus +0.52 / -0.40 %, damping +0.28 / -0.33 %,
    # v_eps -0.48 %, rtol and tilt < 1e-6; summed, 1.3 %. theta_h: the tilt about y 0.05 deg,
    # v_eps 0.033 deg, the others 0.001 deg; summed 0.085 deg. The distance: 0.9 + 1.3 + 0.8
    # + 0.2 (tilt) %, summed 3.3 %. (64 members' 5-95 % bands: v_h +-0.49 %, theta_h
    # +-0.045 deg, distance +-1.2 %.)
    for m in band.touched_down:
        assert m.v_h_m_s == pytest.approx(c.v_h_m_s, rel=0.015)
        assert abs(m.theta_h_rad - c.theta_h_rad) <= math.radians(0.1)
        assert m.distance_m == pytest.approx(c.distance_m, rel=0.035)
    low, high = band.band("v_h_m_s")
    assert 0.0 < (high - low) / c.v_h_m_s < 0.02


def test_the_members_are_the_take_off_ensembles_models_and_tilts(flat):
    sim = flat[0]
    cfg = config.load()
    drawn = ensemble.draw_members(cfg, 4, seed=7)
    for i, overrides in enumerate(drawn):
        member = uncertainty.perturbed(sim, uncertainty.draws(7, i))
        assert member.contact.youngs_modulus_pa == overrides["contact.youngs_modulus_pa"]
        assert member.contact.damping_n_s_m3 == overrides["contact.damping_n_s_m3"]
        assert member.contact.v_eps_m_s == overrides["contact.v_eps_m_s"]
        assert member.integrator.rtol == overrides["integrator.rtol"]
        tilt = (overrides[ensemble.TILT_X], overrides[ensemble.TILT_Y])
        assert np.allclose(member.gravity.direction, ensemble.tilted(sim, tilt).gravity.direction, rtol=0, atol=0)
        assert member.terrain is sim.terrain and member.model is sim.model
        assert member.contact.friction_mu == sim.contact.friction_mu


def test_fewer_than_two_members_that_touched_down_give_no_band():
    hop = planner.Prediction(1.0, 0.01, 1.1, 200.0)
    assert all(math.isnan(x) for x in strategy.PredictionBand(30.0, hop, (hop, None, None)).band("v_h_m_s"))
    assert strategy.PredictionBand(30.0, hop, (hop, hop)).band("v_h_m_s") == (0.01, 0.01)


@pytest.mark.parametrize("members, reason", [(0, None), (2, None), (64, None), (1, "ensemble = 1: must be 0"),
                                             (65, "ensemble = 65: must be 0")])
def test_check_ensemble(members, reason):
    if reason is None:
        assert strategy.check_ensemble(members) == members
    else:
        with pytest.raises(PlanError, match=reason):
            strategy.check_ensemble(members)


def test_a_band_in_a_point_mass_field_is_refused_before_any_hop():
    sim = scenario.build(config.merge({"gravity.model": "point_mass", "gravity.body": "ryugu"})).simulation
    assert strategy.check_ensemble(0, sim.gravity) == 0
    with pytest.raises(PlanError, match="ensemble = 8: the band tilts the model's gravity, which must be uniform"):
        strategy.check_ensemble(8, sim.gravity)
    with pytest.raises(PlanError, match="must be uniform"):
        strategy.prediction_band(sim, np.zeros(13), "x", 1.0, Settings(), planner.calibrate(0.01, 20.0, 1.1, 0.0, 0.0),
                                 30.0, 4)


def test_stopping_ends_the_band_before_the_next_members_hops(flat):
    # Asked before the central prediction and before each member: true at the third ask, so
    # the central one and the first member were computed and the band stops there.
    sim, state, pair, sign, settings, cal, plan = flat
    asked = []

    def stopping() -> bool:
        asked.append(True)
        return len(asked) >= 3

    with pytest.raises(strategy.Stopped):
        strategy.prediction_band(sim, state, pair, sign, settings, cal, plan.beta_rad_s2, 8, stopping=stopping)
    assert len(asked) == 3
