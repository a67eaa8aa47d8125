"""The closed-form free flight against the integrated equations of motion, and in whole hops."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from hop_sim import config, scenario
from hop_sim.model.flywheel import BrakeCommand
from hop_sim.model.gravity import PointMassGravity, UniformGravity
from hop_sim.model.rover import RoverModel
from hop_sim.model.terrain import make_terrain
from hop_sim.sim.dynamics import STATE_SIZE, angular_momentum_world, rhs
from hop_sim.sim.flight import FlightUnresolved, FreeFlight, PointMassFlight
from hop_sim.sim.flight_events import (
    CONTACT_TOL_M,
    MAX_GAP_EVALUATIONS,
    FlightGrazes,
    apex_time,
    clearance_time,
    first_contact,
)
from hop_sim.sim.hop import HopSimulation

T0_S, FLIGHT_S = 1.0, 100.0
RYUGU_EQUATOR = ["gravity.model=point_mass", "gravity.body=ryugu", "gravity.latitude_deg=0"]


def _paper() -> scenario.Scenario:
    return scenario.build(config.load(None, []))


def _flight_path(sc: scenario.Scenario, analytic: bool) -> HopSimulation:
    s = sc.simulation
    return HopSimulation(s.model, s.contact, s.terrain, s.gravity,
                         dataclasses.replace(s.integrator, analytic_flight=analytic), s.hop)


def _tumbling(sim: HopSimulation, vz_m_s: float, flight_s: float, samples: int):
    """The paper's rover in flight from (0.1, -0.2, 0.3) m, tumbling at 0.62 rad/s, its y
    pair still at the paper's post-brake 518 rad/s and the x and z pairs spun too (so h_f
    lies off every axis), rising at ``vz_m_s``: ``(sim, its FreeFlight.start, DOP853 of
    dynamics.rhs over flight_s at rtol 1e-13 with the gap and the apex along the local
    vertical as events)``."""
    brake = BrakeCommand(pair="y", other_speeds_rad_s=(30.0, 30.0, 0.0, 0.0, -50.0, -50.0))
    piece = brake.phase(T0_S)  # released: the wheels no longer accelerate
    y0 = np.zeros(STATE_SIZE)
    y0[0:3] = (0.1, -0.2, 0.3)
    y0[3:6] = (0.012, -0.004, vz_m_s)
    y0[6:10] = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_quat()
    y0[10:13] = (0.3, -0.2, 0.5)

    def gap(_t, y, *_):
        return sim.gap(y)
    gap.direction = -1.0

    def rising(_t, y, *_):  # along the local vertical, as hop.up_direction
        return -float(y[3:6] @ sim.gravity.acceleration(y[0:3]))
    rising.direction = -1.0

    times = np.linspace(T0_S, T0_S + flight_s, samples)
    # DOP853's own error in the rates after 100 s is 8e-10 rad/s at rtol 1e-12, too close to
    # the 1e-9 asserted; at 1e-13 it is 8e-11.
    sol = solve_ivp(rhs, (T0_S, T0_S + flight_s), y0, method="DOP853", rtol=1e-13, atol=1e-15,
                    t_eval=times, events=[gap, rising], args=(sim.model, sim.gravity, piece, None))
    assert sol.status == 0, sol.message
    return sim, FreeFlight.start(T0_S, y0, sim.model, sim.gravity, piece), sol


@pytest.fixture(scope="module")
def tumbling_flight():
    """The tumbling rover 100 s in uniform gravity, its centre of mass rising 2 cm from 0.3 m
    to an apex 20 s in, then falling until a corner meets the ground 77 s in (and, with no
    contact force, on through it)."""
    return _tumbling(_paper().simulation, 0.002, FLIGHT_S, 201)


def test_closed_form_flight_follows_dop853_through_100_s_of_nutation(tumbling_flight):
    _, flight, sol = tumbling_flight
    assert np.linalg.norm(flight.nutation_rad_s) == pytest.approx(78.5, abs=0.5)  # |h_f| / I0
    exact = flight.state(sol.t)
    assert np.abs(exact[0:3] - sol.y[0:3]).max() < 1e-9
    turn = Rotation.from_quat(exact[6:10].T).inv() * Rotation.from_quat(sol.y[6:10].T)
    assert turn.magnitude().max() < 1e-8
    assert np.abs(exact[10:13] - sol.y[10:13]).max() < 1e-9
    # Same sign as the integrated quaternion, not only the same rotation.
    assert np.abs(exact[6:10] - sol.y[6:10]).max() < 1e-8


def test_touchdown_and_apex_fall_where_the_integrated_flight_has_them(tumbling_flight):
    sim, flight, sol = tumbling_flight
    touchdown = first_contact(flight, sim.terrain, sim.model.hull_vertices, T0_S + FLIGHT_S)
    assert touchdown == pytest.approx(sol.t_events[0][0], abs=1e-6)
    # The attitude has turned by ~6000 rad in the closed form's rotations by then: its last
    # digit is ~1e-12 rad, ~2e-13 m at a corner.
    assert sim.gap(flight.state([touchdown])[:, 0]) == pytest.approx(0.0, abs=1e-12)
    assert apex_time(flight) == pytest.approx(sol.t_events[1][0], abs=1e-6)


def test_touchdown_on_a_rock_is_where_the_integrated_flight_has_it():
    # The rover drifts onto the tallest rock of a seeded field, tumbling and nutating; the
    # rock's separating-axis gap has only the rate bound (flight.py), so check it in practice.
    sim = _paper().simulation
    terrain = make_terrain("rocks_5_6cm", seed=0)
    rock = terrain.centers_m[int(np.argmax(terrain.tops_m))]
    piece = BrakeCommand(pair="y").phase(T0_S)
    y0 = np.zeros(STATE_SIZE)
    y0[0:3] = (rock[0] - 0.3, rock[1] + 0.05, 0.35)
    y0[3:6] = (0.02, 0.0, 0.0)
    y0[6:10] = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_quat()
    y0[10:13] = (0.3, -0.2, 0.5)
    # Start 10 s before the touch, 57 s into the flight from y0, to keep DOP853 short.
    start = FreeFlight.start(0.0, y0, sim.model, sim.gravity, piece).state([47.0])[:, 0]
    flight = FreeFlight.start(T0_S, start, sim.model, sim.gravity, piece)
    hull = sim.model.hull_vertices

    def gap(_t, y, *_):
        return terrain.gap(hull @ Rotation.from_quat(y[6:10]).as_matrix().T + y[0:3])
    gap.direction, gap.terminal = -1.0, True

    sol = solve_ivp(rhs, (T0_S, T0_S + 20.0), start, method="DOP853", rtol=1e-12, atol=1e-14,
                    events=gap, args=(sim.model, sim.gravity, piece, None))
    touchdown = first_contact(flight, terrain, hull, T0_S + 20.0)
    assert touchdown == pytest.approx(sol.t_events[0][0], abs=1e-6)
    assert flight.vertices(touchdown - T0_S, hull)[:, 2].min() > 0.02  # on the rock, not the ground


def test_clearance_is_where_the_com_rises_through_one_hull_radius_over_flat_ground():
    sim = _paper().simulation
    y0 = np.zeros(STATE_SIZE)
    y0[2], y0[5], y0[9] = 0.1, 0.03, 1.0
    flight = FreeFlight.start(0.0, y0, sim.model, sim.gravity, None)
    rho, g = sim.hull_radius_m, 1.0e-4
    expected = (0.03 - math.sqrt(0.03**2 - 2.0 * g * (rho - 0.1))) / g
    assert clearance_time(flight, sim.terrain, rho, apex_time(flight)) == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("depth_m, touches", [(1e-11, True), (10 * CONTACT_TOL_M, True), (-1e-11, False)])
def test_a_grazing_edge_is_found_if_it_dips_deeper_than_the_contact_tolerance(depth_m, touches):
    # No gravity, wheels still: the cube turns about x at 0.5 rad/s above the ground, its
    # lowest edge sweeping down to (CoM height - a / sqrt 2) at 45 deg (t = pi / 2 s), for a
    # few tens of microseconds below z = 0: a touch that stepping by milliseconds would miss.
    model = RoverModel()
    y0 = np.zeros(STATE_SIZE)
    y0[2] = 0.1 * math.sqrt(2.0) - depth_m
    y0[9], y0[10] = 1.0, 0.5
    flight = FreeFlight.start(0.0, y0, model, UniformGravity(g_m_s2=0.0), None)
    touchdown = first_contact(flight, _paper().simulation.terrain, model.hull_vertices, 3.0)
    if touches:
        dip_s = math.sqrt(2.0 * depth_m / (0.1 * math.sqrt(2.0))) / 0.5
        assert touchdown == pytest.approx(math.pi / 2 - dip_s, abs=1e-9)
    else:
        assert touchdown is None


class _Skimming:
    """A terrain the hull skims at a picometre, wherever it is: no piece of a flight can be
    cleared by the rate bound unless it is shorter than about 2e-11 s."""

    is_flat = False

    def __init__(self) -> None:
        self.gaps = 0

    def gap(self, vertices):
        self.gaps += 1
        return 1e-12

    def top_height_near(self, x_m, y_m, radius_m):
        return 1.0


def test_a_flight_skimming_the_terrain_is_given_up_after_the_evaluation_budget():
    model = RoverModel()
    y0 = np.zeros(STATE_SIZE)
    y0[2], y0[4], y0[9], y0[11] = 0.1, 3e-5, 1.0, 0.78
    flight = FreeFlight.start(0.0, y0, model, UniformGravity(g_m_s2=1e-4), None)
    terrain = _Skimming()
    with pytest.raises(FlightGrazes, match=f"{MAX_GAP_EVALUATIONS} gap evaluations"):
        first_contact(flight, terrain, model.hull_vertices, 0.02)
    assert terrain.gaps == MAX_GAP_EVALUATIONS
    # The hop leaves such a flight to the integrator.
    sim = HopSimulation(model, _paper().simulation.contact, terrain, UniformGravity(g_m_s2=1e-4))
    assert sim._fly(flight, 0.02, watching_apex=False) is None


def test_closed_form_applies_only_to_uniform_gravity_an_isotropic_rover_and_idle_wheels():
    y0 = np.zeros(STATE_SIZE)
    y0[2], y0[9] = 1.0, 1.0
    cube, uniform, brake = RoverModel(), UniformGravity(), BrakeCommand(pair="y")
    assert FreeFlight.start(0.0, y0, cube, uniform, None) is not None
    assert FreeFlight.start(0.2, y0, cube, uniform, brake.phase(0.2)) is not None  # released
    assert FreeFlight.start(0.01, y0, cube, uniform, brake.phase(0.01)) is None  # braking
    point_mass = PointMassGravity(gm_m3_s2=30.0, center_m=(0, 0, -450), spin_rad_s=(0, 2e-4, 0))
    assert isinstance(FreeFlight.start(0.0, y0, cube, point_mass, None), PointMassFlight)
    assert isinstance(FreeFlight.start(0.0, y0, cube, uniform, None), FreeFlight)
    assert FreeFlight.start(0.01, y0, cube, point_mass, brake.phase(0.01)) is None  # braking
    oblate = RoverModel(inertia_kg_m2=np.diag([0.13, 0.13, 0.12]), vertices_m=cube.hull_vertices)
    assert FreeFlight.start(0.0, y0, oblate, uniform, None) is None
    assert FreeFlight.start(0.0, y0, oblate, point_mass, None) is None


@pytest.mark.parametrize("overrides, touchdown_s", [([], 590.63), (RYUGU_EQUATOR, 496.94)],
                         ids=["uniform gravity", "Ryugu equator"])
def test_first_touchdown_of_the_paper_hop_is_the_integrated_one(overrides, touchdown_s):
    # Compared at rtol 1e-10, where the integrator's own error is small. At the default 1e-8
    # LSODA carries ~1e-5 s of error into this 590 s flight, and how much depends on its step
    # sequence: a change of the take-off state by rounding (the contact wrench's summation
    # order) moved the difference from 1.4e-6 to 1.7e-5 s. It shrinks with the tolerance
    # (1.4e-7 s at rtol 1e-9, 1.1e-9 s at 1e-10): the integrator converges to the closed form.
    # On Ryugu's equator (point-mass gravity, spinning frame; 497 s) the paths touch down
    # 6e-10 s and 1e-11 m apart at rtol 1e-10 (5.6e-6 s and 1.5e-8 m at 1e-8); the closed-form
    # path takes 608 rhs evaluations (the contacts) and 244 of the centre of mass' 6-D rhs,
    # 0.02 s, the integrated one 219,826 rhs evaluations, 4.8 s.
    # The reference is LSODA's high-order Adams steps: over 500 s of flight RK45's 5th order at
    # rtol 1e-10 leaves 2.3e-11 m/s in the touchdown velocity.
    sc = scenario.build(config.load(None, [*overrides, "integrator.method=LSODA"]))
    s = sc.simulation

    def path(analytic: bool) -> HopSimulation:
        settings = dataclasses.replace(s.integrator, rtol=1e-10, analytic_flight=analytic)
        return HopSimulation(s.model, s.contact, s.terrain, s.gravity, settings, s.hop)

    exact = path(True).run(sc.start_state(), sc.brake, follow="touchdown")
    stepped = path(False).run(sc.start_state(), sc.brake, follow="touchdown")
    assert exact.ok and stepped.ok, (exact.error, stepped.error)
    assert exact.takeoff == stepped.takeoff
    assert exact.touchdown.time_s == pytest.approx(touchdown_s, abs=0.01)
    assert exact.touchdown.time_s == pytest.approx(stepped.touchdown.time_s, abs=1e-8)
    assert exact.touchdown.distance_m == pytest.approx(stepped.touchdown.distance_m, abs=1e-9)
    assert np.allclose(exact.touchdown.velocity_m_s, stepped.touchdown.velocity_m_s, rtol=0, atol=1e-11)
    assert exact.rhs_evaluations < 0.01 * stepped.rhs_evaluations


def test_the_paper_hop_comes_to_rest_in_a_fraction_of_the_rhs_budget():
    # The bounces are chaotic: the integrated path's 6e-6 s touchdown error grows ~300-fold
    # in the first bounce (its second touchdown is 2 ms off), so only the first touchdown is
    # compared between the paths (above). Both come to rest near 8.1 m: with the integrated
    # flight at 8.07 m after 112 bounces, 524k rhs evaluations and 39 s
    # (benchmarks/bench_hop.py), which is why it is not rerun here.
    sc = _paper()
    result = sc.run("rest")
    assert result.ok, result.error
    assert result.touchdown.distance_m < result.settled.distance_m < result.touchdown.distance_m + 1.0
    assert result.bounces > 10
    assert result.rhs_evaluations < 0.1 * sc.simulation.integrator.max_rhs_evaluations
    assert np.all(np.diff(result.t) >= 0.0)
    # Between contacts the samples are of the exact flight: in each, the centre of mass keeps
    # its energy and the rover its angular momentum about it.
    model, wheels = sc.simulation.model, sc.brake.phase(result.takeoff.time_s)
    for (_, end), (start, _) in zip(result.contact_intervals[:-1], result.contact_intervals[1:]):
        y = result.y[:, (result.t >= end) & (result.t <= start)]
        specific = 0.5 * (y[3:6] ** 2).sum(axis=0) + 1.0e-4 * y[2]
        assert np.ptp(specific) < 1e-15
        momentum = np.array([angular_momentum_world(state, model, 0.0, wheels) for state in y.T])
        assert np.abs(momentum - momentum[0]).max() < 1e-12 * np.linalg.norm(momentum[0])


# --- point-mass gravity in a spinning frame -------------------------------------------------
RYUGU_FLIGHT_S = 130.0


def _ryugu() -> scenario.Scenario:
    return scenario.build(config.load(None, RYUGU_EQUATOR))


@pytest.fixture(scope="module")
def ryugu_flight():
    """The same tumbling gyrostat on Ryugu's equator (GM = 30 m^3/s^2, the frame spinning at
    2.29e-4 rad/s about +y, horizontal there): its centre of mass rises from 0.3 m to an apex
    50 s in and a corner meets the ground 124 s in."""
    return _tumbling(_ryugu().simulation, 0.006, RYUGU_FLIGHT_S, 131)


def test_point_mass_flight_follows_dop853_in_ryugus_spinning_field(ryugu_flight):
    sim, flight, sol = ryugu_flight
    assert isinstance(flight, PointMassFlight)
    assert np.linalg.norm(flight.nutation_rad_s) == pytest.approx(78.5, abs=0.5)
    exact = flight.state(sol.t)
    # Measured over the 130 s: 2.4e-12 m, 1.2e-15 m/s, 4.3e-12 rad (1.8e-12 in the quaternion),
    # 1.0e-10 rad/s (DOP853's own error in the rates, as in uniform gravity).
    assert np.abs(exact[0:3] - sol.y[0:3]).max() < 1e-9
    assert np.abs(exact[3:6] - sol.y[3:6]).max() < 1e-11
    turn = Rotation.from_quat(exact[6:10].T).inv() * Rotation.from_quat(sol.y[6:10].T)
    assert turn.magnitude().max() < 1e-8
    assert np.abs(exact[6:10] - sol.y[6:10]).max() < 1e-8
    assert np.abs(exact[10:13] - sol.y[10:13]).max() < 1e-9
    # The convention: the attitude in the frame is the inertial one turned back by the frame's
    # rotation since the start, exp(-tau [Omega]x) R_inertial; leaving that turn out is off by
    # |Omega| tau (0.03 rad at the end).
    tau = sol.t - T0_S
    inertial = Rotation.from_rotvec(tau[:, None] * sim.gravity.spin_rad_s) * Rotation.from_quat(exact[6:10].T)
    drift = (inertial.inv() * Rotation.from_quat(sol.y[6:10].T)).magnitude()
    assert drift == pytest.approx(np.linalg.norm(sim.gravity.spin_rad_s) * tau, rel=1e-6, abs=1e-9)
    # The centre of mass costs a few hundred evaluations of its 6-D right-hand side.
    assert flight.com_evaluations < 1000


def test_point_mass_touchdown_and_apex_are_the_integrated_ones(ryugu_flight):
    sim, flight, sol = ryugu_flight
    touchdown = first_contact(flight, sim.terrain, sim.model.hull_vertices, T0_S + RYUGU_FLIGHT_S)
    assert 100.0 < touchdown - T0_S < RYUGU_FLIGHT_S
    # Measured: 3e-14 s apart (the apex 2e-13 s); the gap there is 4e-16 m.
    assert touchdown == pytest.approx(sol.t_events[0][0], abs=1e-6)
    assert sim.gap(flight.state([touchdown])[:, 0]) == pytest.approx(0.0, abs=1e-11)
    assert apex_time(flight) == pytest.approx(sol.t_events[1][0], abs=1e-6)
    # The bounds the search clears pieces with hold on the flight's samples.
    radius = sim.hull_radius_m
    exact = flight.state(np.linspace(T0_S, T0_S + RYUGU_FLIGHT_S, 2001))
    speed = np.linalg.norm(exact[3:6], axis=0)
    assert speed.max() <= flight.point_speed_bound(0.0, RYUGU_FLIGHT_S, 0.0)
    assert flight.lowest_com_height(0.0, RYUGU_FLIGHT_S) <= exact[2].min()
    tau = np.linspace(0.0, RYUGU_FLIGHT_S, 2001)
    near_apex = (tau >= 40.0) & (tau <= 60.0)
    assert flight.lowest_com_height(40.0, 60.0) <= exact[2, near_apex].min()
    accel = np.gradient(exact[3:6], tau, axis=1)
    assert np.linalg.norm(accel, axis=0).max() <= flight.point_accel_bound(0.0)
    assert flight.point_accel_bound(radius) > flight.point_accel_bound(0.0)


def test_point_mass_flight_gives_up_at_its_horizon_without_a_touchdown():
    # A terrain the hull never reaches (a pit 1 km deep): the search stops where the centre of
    # mass is two hull radii under z = 0 and leaves the flight to the integrator.
    class Pit:
        is_flat = False

        def gap(self, vertices):
            return float(vertices[:, 2].min()) + 1000.0

        def top_height_near(self, x_m, y_m, radius_m):
            return -1000.0

    sim = _ryugu().simulation
    y0 = np.zeros(STATE_SIZE)
    y0[2], y0[5], y0[9] = 0.3, 0.001, 1.0
    flight = FreeFlight.start(0.0, y0, sim.model, sim.gravity, None)
    with pytest.raises(FlightUnresolved, match="hull radii below"):
        first_contact(flight, Pit(), sim.model.hull_vertices, 50_000.0)
    assert flight.reach(50_000.0) < 200.0
