"""The model-based planner (``method = model``: control/planner.plan_hop_model with
strategy.model_predictor): beta from the hops the model predicts, corrected by the trial.
Against the paper's strategy on a fixed set of rock starts, and its root-finding."""

import math

import numpy as np
import pytest
from scipy.stats import wilcoxon

from hop_sim import config, scenario
from hop_sim.control import planner, strategy
from hop_sim.control.settings import Settings

TARGET_M = 2.0


def _errors(preset: str, spots, methods=("paper", "model")):
    sc = scenario.build(config.load(overrides=[f"terrain.preset={preset}", "contact.friction_mu=0.75"]))
    settings = Settings(follow="touchdown")
    out = {m: [] for m in methods}
    for x, y, yaw, heading in spots:
        state = sc.rest_at(x, y, yaw) if preset != "flat" else sc.start_state()
        _, outcomes = strategy.play(sc.simulation, state, heading, [TARGET_M], methods, settings)
        for o in outcomes:
            assert o.error is None, (o.method, o.error)
            out[o.method].append(o.hop.result.touchdown.distance_m / TARGET_M - 1.0)
    return {m: np.array(e) for m, e in out.items()}


def test_the_model_planner_beats_the_papers_strategy_on_rock_starts():
    # Eight fixed starts on the 5-6 cm rocks, headings drawn with them: paired hops (same spot,
    # heading and trial). The paper's strategy errs by ~11 % on rocks (docs/control.md); the
    # model's first touchdown is its own prediction up to the root-finding's 2e-4 in beta and
    # the model's chaos in beta. One-sided Wilcoxon signed-rank test on |e| (n = 8: all eight
    # better gives p = 1/256).
    rng = np.random.default_rng(17)
    spots = [(*rng.uniform(-0.5, 0.5, 2), rng.uniform(0, 2 * math.pi), rng.uniform(-math.pi, math.pi))
             for _ in range(8)]
    errors = _errors("rocks_5_6cm", spots)
    paper, model = np.abs(errors["paper"]), np.abs(errors["model"])
    assert wilcoxon(paper, model, alternative="greater").pvalue < 0.01
    assert np.median(model) < 0.03 and np.median(paper) > 0.03


def test_on_flat_ground_the_model_lands_within_a_percent():
    # The paper's strategy is 1.5 % short here (k falls with beta, and the corner touches down
    # before the centre of mass is back at its take-off height); the model predicts both.
    errors = _errors("flat", [(0.0, 0.0, 0.0, 0.0)])
    assert abs(errors["model"][0]) < 0.01
    assert abs(errors["model"][0]) < 0.1 * abs(errors["paper"][0])


def test_model_planning_brackets_then_refines_a_known_law():
    # A predicted distance d = c beta^2 (eq. 31's shape) has the root sqrt(target / c).
    c = 1e-4

    def predict(beta):
        return planner.Prediction(c * beta * beta, 3e-4 * beta, 0.9, 10.0)
    for guess in (5.0, 100.0, 900.0):
        p = planner.plan_hop_model(2.0, predict, guess, 1000.0, 500.0, 0.05)
        assert p.beta_rad_s2 == pytest.approx(math.sqrt(2.0 / c), rel=planner.MODEL_BETA_RTOL)


def test_model_planning_refuses_a_target_beyond_beta_max_and_a_jump():
    def predict(beta):
        return planner.Prediction(1e-4 * beta * beta, 3e-4 * beta, 0.9, 10.0)
    with pytest.raises(planner.PlanError, match="exceeds beta_max = 100"):
        planner.plan_hop_model(2.0, predict, 50.0, 100.0, 500.0, 0.05)

    def jumps(beta):            # no beta lands between 1 m and 3 m
        return planner.Prediction(1.0 if beta < 50.0 else 3.0, 3e-4 * beta, 0.9, 10.0)
    with pytest.raises(planner.PlanError, match="jumps across it"):
        planner.plan_hop_model(2.0, jumps, 20.0, 1000.0, 500.0, 0.05)
