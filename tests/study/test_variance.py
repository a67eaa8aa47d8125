"""The sensitivity study's variance decomposition (report.variance) on synthetic data whose
answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from hop_sim.report.variance import PARTS, decompose

SHAPE = (3, 5, 4, 6)   # terrains, spots per terrain, poses per spot, models


def _centred(a: np.ndarray, axes: tuple[int, ...]) -> np.ndarray:
    """``a`` less its mean over each of ``axes`` in turn: a part orthogonal to those below it."""
    for axis in axes:
        a = a - a.mean(axis=axis, keepdims=True)
    return a


def _parts(rng: np.random.Generator, scale: dict[str, float]) -> dict[str, np.ndarray]:
    """One exactly orthogonal part per term of the design, each broadcast to ``SHAPE``."""
    t, s, p, m = SHAPE
    raw = {"terrain": (t, 1, 1, 1), "spot": (t, s, 1, 1), "pose": (t, s, p, 1), "model": (1, 1, 1, m),
           "model_x_terrain": (t, 1, 1, m), "model_x_spot": (t, s, 1, m), "model_x_pose": (t, s, p, m)}
    centre = {"terrain": (0,), "spot": (1,), "pose": (2,), "model": (3,), "model_x_terrain": (0, 3),
              "model_x_spot": (1, 3), "model_x_pose": (2, 3)}
    return {k: np.broadcast_to(scale[k] * _centred(rng.normal(size=raw[k]), centre[k]), SHAPE) for k in PARTS}


def test_each_part_gets_exactly_its_own_sum_of_squares():
    rng = np.random.default_rng(7)
    scale = dict(zip(PARTS, (3.0, 2.0, 0.5, 1.0, 0.25, 0.7, 0.1)))
    parts = _parts(rng, scale)
    y = 0.02 + sum(parts.values())
    d = decompose(y)
    for name, part in parts.items():
        assert d.sums[name] == pytest.approx(float((part ** 2).sum()), rel=1e-10), name
    assert sum(d.sums.values()) == pytest.approx(d.total, rel=1e-12)
    assert sum(d.shares.values()) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("only", PARTS)
def test_data_made_of_one_part_are_all_that_part(only):
    rng = np.random.default_rng(3)
    y = 5.0 + _parts(rng, {k: 1.0 for k in PARTS})[only]
    shares = decompose(y).shares
    assert shares[only] == pytest.approx(1.0, abs=1e-12)
    assert sum(v for k, v in shares.items() if k != only) == pytest.approx(0.0, abs=1e-12)


def test_the_sums_add_up_to_the_total_on_any_data():
    y = np.random.default_rng(11).lognormal(size=SHAPE)
    d = decompose(y)
    assert sum(d.sums.values()) == pytest.approx(float(((y - y.mean()) ** 2).sum()), rel=1e-12)
    assert sum(d.dof.values()) == y.size - 1


def test_one_terrain_has_no_terrain_parts():
    y = np.random.default_rng(5).normal(size=(1, 8, 3, 4))
    d = decompose(y)
    assert d.sums["terrain"] == pytest.approx(0.0, abs=1e-20)
    assert d.sums["model_x_terrain"] == pytest.approx(0.0, abs=1e-20)
    assert sum(d.shares.values()) == pytest.approx(1.0, abs=1e-12)


def test_components_recover_the_variances_of_a_random_effects_model():
    """Effects drawn with known variances on a large design: the method-of-moments estimates
    within 15 % of them (each is estimated from >= 300 degrees of freedom but the terrain's and
    the model's, which are left out here as too few levels to test)."""
    t, s, p, m = 2, 150, 6, 8
    sd = {"spot": 2.0, "pose": 0.5, "model_x_spot": 0.8, "model_x_pose": 0.3}
    rng = np.random.default_rng(2026)
    y = (rng.normal(0, sd["spot"], (t, s, 1, 1)) + rng.normal(0, sd["pose"], (t, s, p, 1))
         + rng.normal(0, sd["model_x_spot"], (t, s, 1, m)) + rng.normal(0, sd["model_x_pose"], (t, s, p, m)))
    comp = decompose(y).components()
    for name, value in sd.items():
        assert comp[name] == pytest.approx(value ** 2, rel=0.15), name


@pytest.mark.parametrize("y, message", [(np.zeros((2, 3, 4)), "shape"), (np.zeros((1, 0, 2, 2)), "shape"),
                                         (np.full((1, 2, 2, 2), np.nan), "not finite")])
def test_bad_data_are_refused_by_name(y, message):
    with pytest.raises(ValueError, match=message):
        decompose(y)
