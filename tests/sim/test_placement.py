"""Placing the rover (sim/placement.py): settled at rest on flat ground and on rocks (held by
Coulomb friction, or by the regularised model's settle), placed level, the quasi-static pivot,
the rigid rest test, and starts off the terrain."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hop_sim import config, scenario
from hop_sim.sim.placement import coulomb_balance, settled_state


def test_settled_rover_on_flat_ground_sinks_mg_over_cl_a():
    sc = scenario.build(config.load())
    y = settled_state(sc.simulation, 0.3, -0.2, 0.7)
    sim = sc.simulation
    assert np.linalg.norm(y[3:6]) < 1e-6 and sim.gap(y) < 0.0
    assert y[0:2] == pytest.approx([0.3, -0.2], abs=1e-12)
    assert 0.1 - y[2] == pytest.approx(sim.model.mass_kg * 1e-4 / (sim.contact.c_l * 0.04), rel=1e-6)


@pytest.mark.parametrize("rest", ["coulomb", "settle"])
def test_rover_settled_at_a_random_position_on_rocks_is_at_rest_in_contact_held_by_friction(rest):
    sc = scenario.build(config.load(overrides=["terrain.preset=rocks_1_2cm", "terrain.seed=2", f"start.rest={rest}"]))
    sim = sc.simulation
    x, y, yaw = np.random.default_rng(8).uniform([-0.8, -0.8, 0.0], [0.8, 0.8, 2 * math.pi])
    state = sc.rest_at(x, y, yaw)
    assert np.linalg.norm(state[3:6]) + sim.hull_radius_m * np.linalg.norm(state[10:13]) < 1e-6
    assert sim.gap(state) < 0.0
    assert np.hypot(state[0] - x, state[1] - y) < 0.02
    elements, force, moment, _, _ = sim.contact_state(state)
    assert np.all(elements.body_id >= 0) and len(set(elements.body_id.tolist())) >= 3  # on rocks
    weight = sim.model.mass_kg * 1e-4
    # The springs carry the weight ...
    assert force[2] == pytest.approx(weight, rel=1e-6)
    # ... and rigid contact with Coulomb friction at the contact patches balances it exactly.
    assert coulomb_balance(sim, state) < 1e-9
    if rest == "settle":
        # The regularised model's rest: no tilting moment, the net load leaning less than mu.
        assert np.abs(moment[:2]).max() < 1e-6 * weight * sim.hull_radius_m
        assert np.hypot(force[0], force[1]) < sim.contact.friction_mu * force[2]


# Starts of the paper study (config/studies/paper.yaml, monte_carlo part, rocks_11_12cm) where the
# quasi-static path leaves the rover on supports Coulomb friction holds but the regularised model,
# creeping under eq. 11, settles for 0.3-4.6 s of wall time and tens of millimetres away.
CREEPING_STARTS = [(-0.2205185214659855, 0.3888198548543782, 0.0), (0.6930724961945174, -0.18456940565468627, 0.0)]


def test_coulomb_rest_is_found_without_integrating_where_the_model_creeps(monkeypatch):
    sc = scenario.build(config.load(overrides=["terrain.preset=rocks_11_12cm", "contact.friction_mu=0.75"]))
    sim = sc.simulation
    settles = []
    real_settle = sim.settle
    monkeypatch.setattr(sim, "settle", lambda *a, **k: settles.append(1) or real_settle(*a, **k))
    weight = sim.model.mass_kg * 1e-4
    for x, y, yaw in CREEPING_STARTS:
        settles.clear()
        state = settled_state(sim, x, y, yaw, rest="coulomb")
        assert not settles
        # At rest: no velocity, the springs carry the weight, rigid Coulomb contact balances it
        # (force and moment, to 1e-9 of the weight), at most 1 mm into the terrain.
        assert not state[3:6].any() and not state[10:13].any()
        elements, force, _, _, _ = sim.contact_state(state)
        assert force[2] == pytest.approx(weight, rel=1e-6)
        assert coulomb_balance(sim, state) < 1e-9
        assert 0.0 < elements.depth.max() < 1e-3
        # The regularised model's own settle was needed at this start, and it ends elsewhere.
        settles.clear()
        crept = settled_state(sim, x, y, yaw, rest="settle")
        assert settles
        assert np.linalg.norm(crept[0:3] - state[0:3]) > 1e-3


def test_coulomb_rest_and_the_take_off_from_it_are_deterministic():
    overrides = ["terrain.preset=rocks_11_12cm", "contact.friction_mu=0.75"]
    x, y, yaw = CREEPING_STARTS[0]
    runs = []
    for _ in range(2):
        sc = scenario.build(config.load(overrides=overrides))
        state = settled_state(sc.simulation, x, y, yaw)
        result = sc.simulation.run(state, sc.brake, follow="takeoff")
        runs.append((state, result.takeoff.v_h_m_s, result.takeoff.theta_h_rad, result.rhs_evaluations))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert runs[0][1:] == runs[1][1:]


def test_coulomb_balance_holds_a_face_and_not_an_edge_with_the_centre_of_mass_beyond_it():
    sc = scenario.build(config.load(overrides=["contact.friction_mu=0.05"]))
    sim = sc.simulation
    # Resting on its face: the normal forces alone balance, whatever mu.
    assert coulomb_balance(sim, sc.resting_state(0.0, 0.0, 0.3)) < 1e-9
    # Tipped 20 degrees onto an edge and pressed in: the centre of mass is beyond the edge.
    state = sc.resting_state(0.0, 0.0, 0.0)
    turn = Rotation.from_rotvec([math.radians(20.0), 0.0, 0.0])
    state[6:10] = turn.as_quat()
    low = (sim.model.hull_vertices @ turn.as_matrix().T)[:, 2].min()
    state[2] = -low - 1e-6
    assert coulomb_balance(sim, state) is None
    # With no contact nothing holds it.
    state[2] = -low + 1e-3
    assert coulomb_balance(sim, state) is None


@pytest.mark.parametrize("preset, clearance_m", [("flat", 0.0), ("rocks_5_6cm", 0.0), ("rocks_5_6cm", 0.002)])
def test_placed_start_is_level_at_rest_pressed_to_carry_the_weight_or_the_clearance_above(preset, clearance_m):
    sc = scenario.build(config.load(overrides=[f"terrain.preset={preset}", "start.placement=placed",
                                               f"start.clearance_m={clearance_m}", "start.x_m=0.3",
                                               "start.y_m=-0.2", "start.yaw_rad=0.4"]))
    state = sc.start_state()
    sim = sc.simulation
    if clearance_m > 0.0:
        # Lowered by the gap until within 1e-9 m of the clearance, never below it.
        assert clearance_m <= sim.gap(state) <= clearance_m + 1e-9
    else:
        # Pressed in until the springs carry the weight (on flat ground, the resting state).
        force = sim.contact_state(state)[1]
        assert force[2] == pytest.approx(sim.model.mass_kg * 1e-4, rel=1e-6)
        if preset == "flat":
            assert state[2] == pytest.approx(sc.resting_state(0.3, -0.2, 0.4)[2], abs=1e-12)
    assert state[0:2] == pytest.approx([0.3, -0.2], abs=0.0)
    assert Rotation.from_quat(state[6:10]).as_rotvec() == pytest.approx([0.0, 0.0, 0.4], abs=1e-15)
    assert not state[3:6].any() and not state[10:13].any()


def test_pivot_is_none_over_the_supports_and_otherwise_the_nearest_edge_turning_the_com_down():
    from hop_sim.sim.placement import _pivot
    tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    assert _pivot(np.array([0.2, 0.2, 0.5]), tri) is None
    # Beyond the hypotenuse: the pivot line is that edge, turned so the centre of mass drops.
    com = np.array([0.8, 0.8, 0.5])
    point, axis = _pivot(com, tri)
    assert abs(axis @ np.array([1.0, -1.0, 0.0]) / math.sqrt(2.0)) == pytest.approx(1.0)
    assert np.cross(axis, com - point)[2] < 0.0
    # Beyond a corner: a horizontal axis square to the corner-to-com direction.
    com = np.array([-0.5, -0.5, 0.5])
    point, axis = _pivot(com, tri)
    assert point == pytest.approx(tri[0]) and axis[2] == 0.0 and axis @ [1.0, 1.0, 0.0] == pytest.approx(0.0)
    assert np.cross(axis, com - point)[2] < 0.0
    # One support: a point pivot.
    point, axis = _pivot(np.array([0.3, 0.0, 0.5]), tri[:1])
    assert point == pytest.approx(tri[0]) and abs(axis[1]) == pytest.approx(1.0)


@pytest.mark.parametrize("preset", ["rocks_3_4cm", "rocks_9_10cm"])
def test_quasi_static_settling_ends_in_static_equilibrium_without_integrating(preset, monkeypatch):
    sc = scenario.build(config.load(overrides=[f"terrain.preset={preset}"]))
    sim = sc.simulation

    def no_dynamics(*_):
        raise AssertionError("the dynamic settle ran")

    rng = np.random.default_rng(5)
    rested = 0
    for x, y, yaw in rng.uniform([-0.7, -0.7, 0.0], [0.7, 0.7, 2 * math.pi], (6, 3)):
        monkeypatch.setattr(sim, "settle", no_dynamics)
        try:
            state = settled_state(sc.simulation, x, y, yaw, rest="settle")
        except AssertionError:
            continue  # a start the quasi-static path hands over (checked elsewhere)
        rested += 1
        _, force, moment, _, _ = sim.contact_state(state)
        weight = sim.model.mass_kg * 1e-4
        assert force[2] == pytest.approx(weight, rel=1e-6)
        assert np.abs(moment[:2]).max() < 1e-6 * weight * sim.hull_radius_m
        assert np.hypot(force[0], force[1]) < sim.contact.friction_mu * force[2]
        assert np.hypot(state[0] - x, state[1] - y) < 0.1
    assert rested >= 4


@pytest.mark.parametrize("x, y, key", [(0.9, 0.0, "start.x_m"), (0.0, -1.5, "start.y_m"),
                                       (math.nan, 0.0, "start.x_m")])
def test_settling_off_the_terrain_raises_naming_the_start_key(x, y, key):
    sc = scenario.build(config.load(overrides=["terrain.preset=rocks_11_12cm"]))
    with pytest.raises(ValueError, match=key):
        settled_state(sc.simulation, x, y, 0.0)

