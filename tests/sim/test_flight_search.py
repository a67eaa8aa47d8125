"""The touchdown search of a closed-form flight (``flight_events.first_contact``): how many gap
evaluations it takes, and the compiled pose it evaluates the gap at."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from hop_sim import config, scenario
from hop_sim.model.attitude import rotation_matrix
from hop_sim.model.flywheel import BrakeCommand
from hop_sim.model.gravity import UniformGravity
from hop_sim.model.rover import RoverModel
from hop_sim.model.terrain import FlatTerrain, make_terrain
from hop_sim.sim.dynamics import STATE_SIZE
from hop_sim.sim.flight import FreeFlight
from hop_sim.sim.flight_events import first_contact


class _Counted:
    """The ground, counting its gap evaluations; ``is_flat`` as given (False leaves the search
    the rate bound alone, as on a rock field)."""

    def __init__(self, is_flat: bool) -> None:
        self.ground = FlatTerrain()
        self.is_flat = is_flat
        self.gaps = 0

    def gap(self, vertices):
        self.gaps += 1
        return self.ground.gap(vertices)

    def top_height_near(self, x_m, y_m, radius_m):
        return 0.0


def _leaving(vz_m_s: float, height_m: float = 0.1) -> tuple[RoverModel, FreeFlight]:
    """The cube level at ``height_m`` (0.1: its bottom face on the ground, where a contact ends),
    moving at (0.01, 0, ``vz_m_s``) m/s and turning about y at 0.05 rad/s, in 1e-4 m/s^2."""
    model = RoverModel()
    y0 = np.zeros(STATE_SIZE)
    y0[2], y0[3], y0[5], y0[9], y0[11] = height_m, 0.01, vz_m_s, 1.0, 0.05
    return model, FreeFlight.start(0.0, y0, model, UniformGravity(g_m_s2=1e-4), None)


@pytest.mark.parametrize("is_flat, most", [(True, 10), (False, 72)])
def test_a_flight_off_the_ground_is_cleared_in_few_gap_evaluations(is_flat, most):
    # The gap starts at 0 and rises at 1 cm/s; halving every piece down from the whole flight
    # took 22 evaluations with the curvature bound and 83 with the rate bound alone.
    model, flight = _leaving(0.01)
    terrain = _Counted(is_flat)
    assert first_contact(flight, terrain, model.hull_vertices, 30.0) is None
    assert 0 < terrain.gaps <= most


def test_a_corner_tipping_onto_the_ground_is_found_at_the_first_sign_change_in_few_evaluations():
    # 1 mm up, not rising: the turning cube's leading bottom edge meets the ground ~0.2 s in.
    model, flight = _leaving(0.0, height_m=0.1 + 1e-3)
    terrain = _Counted(is_flat=False)
    touchdown = first_contact(flight, terrain, model.hull_vertices, 30.0)
    assert terrain.gaps <= 60  # 86 by halving

    def gap(tau):
        return float(flight.vertices(tau, model.hull_vertices)[:, 2].min())
    taus = np.linspace(0.0, 1.0, 100_001)
    first = int(np.argmax([gap(tau) < 0.0 for tau in taus]))
    assert first > 0
    assert touchdown == pytest.approx(brentq(gap, taus[first - 1], taus[first], xtol=1e-15), abs=1e-12)


def test_compiled_vertices_are_the_quaternion_routes_pose():
    rng = np.random.default_rng(7)
    model = RoverModel()
    for _ in range(50):
        y0 = np.zeros(STATE_SIZE)
        y0[0:6] = rng.normal(size=6) * (0.1, 0.1, 0.1, 0.01, 0.01, 0.01)
        y0[6:10] = Rotation.random(random_state=rng).as_quat()
        y0[10:13] = rng.normal(size=3)
        flight = FreeFlight(0.0, y0, np.array([0.0, 0.0, -1e-4]), rng.normal(size=3) * 80.0)
        tau = float(rng.uniform(0.0, 5.0))
        state = flight.state([tau])[:, 0]
        expected = model.hull_vertices @ rotation_matrix(state[6:10]).T + state[0:3]
        # ~400 rad of nutation in 5 s: the two routes' rounding, ~1e-13 rad, at a corner.
        assert np.abs(flight.vertices(tau, model.hull_vertices) - expected).max() < 1e-12
        assert math.isclose(flight.point_speed_bound(tau, tau, 0.0), float(np.linalg.norm(state[3:6])),
                            rel_tol=1e-15)


class _Uncompiled:
    """``terrain`` without its compiled arguments: ``first_contact`` searches it in Python."""

    def __init__(self, terrain) -> None:
        self.terrain = terrain
        self.is_flat = terrain.is_flat

    def gap(self, vertices):
        return self.terrain.gap(vertices)

    def top_height_near(self, x_m, y_m, radius_m):
        return self.terrain.top_height_near(x_m, y_m, radius_m)


def test_compiled_search_finds_the_closed_form_touchdown_of_a_level_cube_and_the_python_searchs():
    # The cube level, not turning, 5 cm up, thrown up at 1 mm/s in 1e-4 m/s^2: its bottom face
    # (0.1 m below the centre) meets the ground at the root of 0.15 + 0.001 t - 5e-5 t^2 = 0.1.
    model = RoverModel()
    y0 = np.zeros(STATE_SIZE)
    y0[2], y0[3], y0[5], y0[9] = 0.15, 0.002, 0.001, 1.0
    flight = FreeFlight.start(0.0, y0, model, UniformGravity(g_m_s2=1e-4), None)
    closed_form = (0.001 + math.sqrt(0.001**2 + 4 * 5e-5 * 0.05)) / (2 * 5e-5)
    compiled = first_contact(flight, FlatTerrain(), model.hull_vertices, 100.0)
    assert compiled == pytest.approx(closed_form, abs=1e-12)
    assert compiled == first_contact(flight, _Uncompiled(FlatTerrain()), model.hull_vertices, 100.0)


def test_compiled_search_on_a_rock_field_gives_the_python_searchs_touchdown_bit_for_bit():
    # Tumbling and nutating flights from 20 seeded spots over the 5-6 cm rocks, each ending on
    # a rock or the ground (or not within 60 s): both searches evaluate the same gaps.
    sim = _paper_simulation()
    terrain = make_terrain("rocks_5_6cm", seed=0)
    rng = np.random.default_rng(11)
    found = 0
    for _ in range(20):
        y0 = np.zeros(STATE_SIZE)
        y0[0:3] = (*rng.uniform(-0.8, 0.8, 2), 0.25)
        y0[3:6] = (*rng.normal(0.0, 0.01, 2), rng.uniform(-0.003, 0.001))
        y0[6:10] = Rotation.random(random_state=rng).as_quat()
        y0[10:13] = rng.normal(0.0, 0.3, 3)
        # After the brake (t_c = 0.05 s): the braked pair's momentum nutates the rover.
        flight = FreeFlight.start(1.0, y0, sim.model, sim.gravity, BrakeCommand(pair="y").phase(1.0))
        compiled = first_contact(flight, terrain, sim.model.hull_vertices, 61.0)
        assert compiled == first_contact(flight, _Uncompiled(terrain), sim.model.hull_vertices, 61.0)
        found += compiled is not None
    assert found >= 10


def _paper_simulation():
    return scenario.build(config.load(None, [])).simulation
