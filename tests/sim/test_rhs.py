"""The integrator's right-hand side in one compiled call (``sim/rhs.py``) against the terrain's
wrench and the equations of motion evaluated one after the other."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hop_sim import config, scenario
from hop_sim.model.terrain import make_terrain
from hop_sim.sim.dynamics import derivative, wheel_momentum
from hop_sim.sim.hop import HopSimulation
from hop_sim.sim.rhs import Evaluations, contact_derivative, right_hand_side


def _python_route(sim: HopSimulation, piece, t_ref: float, t: float, y: np.ndarray) -> np.ndarray:
    """``terrain.wrench`` then ``dynamics.derivative``, as the integrator called them before."""
    model, gravity = sim.model, sim.gravity
    force, moment = sim.terrain.wrench(sim.hull, y, sim.contact, gravity.spin_rad_s)
    h_ref, h_rate = wheel_momentum(t_ref, model, piece)
    return derivative(y, model.mass_kg, model.inertia, model.inertia_inv, gravity.acceleration(y[0:3]),
                      gravity.spin_rad_s, gravity.center_m, force, moment, h_ref + (t - t_ref) * h_rate, h_rate)


def _states_in_contact(sim: HopSimulation, y0: np.ndarray, count: int) -> list[np.ndarray]:
    """``y0`` pushed 0-2 mm down, tilted up to 0.1 rad and set moving: states that press the
    hull into the ground and, on rocks, into the rocks around it."""
    rng = np.random.default_rng(3)
    states = []
    for _ in range(count):
        y = y0.copy()
        y[0:3] += rng.uniform(-1e-3, 1e-3, 3) - (0.0, 0.0, 1e-3)
        y[3:6] = rng.normal(size=3) * 0.01
        y[6:10] = (Rotation.from_rotvec(rng.normal(size=3) * 0.05) * Rotation.from_quat(y0[6:10])).as_quat()
        y[10:13] = rng.normal(size=3) * 0.3
        states.append(y)
    return states


@pytest.mark.parametrize("overrides", [[], ["terrain.preset=rocks_5_6cm"], ["terrain.preset=rocks_1_2cm"],
                                       ["gravity.model=point_mass", "gravity.body=ryugu", "gravity.latitude_deg=0"]],
                         ids=["flat", "rocks_5_6cm", "rocks_1_2cm", "ryugu"])
def test_the_compiled_right_hand_side_is_the_wrench_then_the_equations_of_motion_bit_for_bit(overrides):
    built = scenario.build(config.load(None, ["start.placement=placed", *overrides]))
    sim, brake = built.simulation, built.brake
    y0 = built.start_state()
    evaluations = Evaluations()
    for t_ref, t in ((0.0, 0.01), (0.02, 0.03), (0.3, 0.31)):   # braking, at lock-up, after it
        piece = brake.phase(t_ref)
        fun = right_hand_side(sim.model, sim.gravity, sim.terrain, sim.contact, sim.hull, piece, evaluations,
                              10_000, t_ref)
        for y in _states_in_contact(sim, y0, 40):
            assert np.array_equal(fun(t, y), _python_route(sim, piece, t_ref, t, y))
    assert evaluations.count == 120


def test_a_rock_built_after_the_arguments_were_taken_reads_as_not_built():
    # Building rocks grows the packed arrays; arguments taken before must not be read as
    # holding rocks they do not hold.
    built = scenario.build(config.load(None, ["start.placement=placed"]))
    sim = HopSimulation(built.simulation.model, built.simulation.contact, make_terrain("rocks_5_6cm", seed=0),
                        built.simulation.gravity)
    terrain = sim.terrain
    stale = terrain.wrench_arguments(sim.hull, sim.contact)
    highest = np.argsort(terrain.tops_m)[::-1][:12]
    y = built.start_state()
    dynamics = (sim.model.mass_kg, sim.model.inertia, sim.model.inertia_inv, 0.0, np.zeros(3),
                np.array(sim.gravity.vector_m_s2), np.zeros(3), 0.0, np.zeros(3), np.zeros(3))
    for k in highest:
        y[0:2] = terrain.centers_m[k][0:2]
        y[2] = terrain.tops_m[k] + 0.1 - 1e-3          # the cube's bottom face 1 mm into the rock
        terrain.wrench(sim.hull, y, sim.contact)        # builds the rocks it touches
        assert contact_derivative(0.0, y, dynamics, stale).shape == (0,)
        fresh = terrain.wrench_arguments(sim.hull, sim.contact)
        dy = contact_derivative(0.0, y, dynamics, fresh)
        assert dy[5] > 0.0                              # pushed up by the rock
        assert np.array_equal(dy, _python_route(sim, None, 0.0, 0.0, y))
