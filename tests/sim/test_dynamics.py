"""Rigid-body dynamics (paper eqs. 1, 3-7): attitude convention, invariants, parameters."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from hop_sim.errors import ConfigError
from hop_sim.model.attitude import normalize, quat_derivative, quat_from_rotvec, quat_multiply, rotation_matrix
from hop_sim.model.flywheel import BrakeCommand
from hop_sim.model.gravity import PointMassGravity, UniformGravity
from hop_sim.model.rover import RoverModel
from hop_sim.sim.dynamics import angular_momentum_world, energy, jacobi_integral, rhs

RTOL = 1e-10
ATOL = 1e-12
NO_GRAVITY = UniformGravity(g_m_s2=0.0)

# An asymmetric body whose principal axes are not the body axes (the full tensor is used).
_AXES = Rotation.from_rotvec([0.3, -0.5, 0.2]).as_matrix()
ASYMMETRIC = RoverModel(inertia_kg_m2=_AXES @ np.diag([0.10, 0.13, 0.17]) @ _AXES.T)

# Ryugu: GM 30 m^3/s^2, radius about 450 m, spin period 7.63 h.
RYUGU_GM = 30.0
RYUGU_RADIUS = 450.0
RYUGU_SPIN = np.array([0.0, 0.0, 2.0 * math.pi / (7.63 * 3600.0)])


def state(r=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), q=(0.0, 0.0, 0.0, 1.0), omega=(0.0, 0.0, 0.0)):
    return np.concatenate([r, v, q, omega]).astype(float)


def integrate(y0, t_end, model, gravity, brake=None, wrench_fn=None, t_eval=()):
    """DOP853 restarted at the brake's breakpoints, each interval with its smooth phase of the
    brake law; (t, y) rows at 0, ``t_eval`` and ``t_end``."""
    wanted = sorted(set(t_eval) | {t_end})
    cuts = [0.0] + [b for b in (brake.breakpoints if brake else ()) if 0.0 < b < t_end] + [t_end]
    y = np.asarray(y0, dtype=float)
    ts, ys = [0.0], [y]
    for a, b in zip(cuts[:-1], cuts[1:]):
        points = [t for t in wanted if a < t < b] + [b]
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=RTOL, atol=ATOL,
                        args=(model, gravity, brake and brake.phase(a), wrench_fn),
                        t_eval=points)
        assert sol.success, sol.message
        y = sol.y[:, -1]
        for t, row in zip(sol.t, sol.y.T):
            if t in wanted:
                ts.append(t)
                ys.append(row)
    return np.array(ts), np.array(ys)


# --- quaternion convention (attitude.py) ---------------------------------------------

def test_quaternion_product_composes_rotations_as_scipy_does():
    rng = np.random.default_rng(4)
    for a, b in rng.normal(size=(50, 2, 4)):
        a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
        expected = (Rotation.from_quat(a) * Rotation.from_quat(b)).as_matrix()
        np.testing.assert_allclose(rotation_matrix(quat_multiply(a, b)), expected, atol=1e-15, rtol=0.0)


def test_rotation_matrix_equals_scipy_for_random_quaternions():
    quats = Rotation.random(200, random_state=7).as_quat()
    expected = Rotation.from_quat(quats).as_matrix()
    np.testing.assert_allclose(rotation_matrix(quats), expected, atol=1e-15, rtol=0.0)
    for q, m in zip(quats[:20], expected[:20]):
        np.testing.assert_allclose(rotation_matrix(q), m, atol=1e-15, rtol=0.0)
        np.testing.assert_allclose(rotation_matrix(3.7 * q), m, atol=1e-15, rtol=0.0)


def test_quat_from_rotvec_equals_scipy_sign_included():
    rotvecs = np.vstack([np.random.default_rng(3).normal(size=(50, 3)) * 2.0,
                         [[0.0, 0.0, 0.0], [1e-9, 0.0, 0.0], [0.0, 0.0, 4.0]]])
    np.testing.assert_allclose(quat_from_rotvec(rotvecs), Rotation.from_rotvec(rotvecs).as_quat(),
                               atol=1e-15, rtol=0.0)


def test_normalize_returns_unit_quaternions_and_rejects_zero():
    q = normalize([[1.0, 2.0, 3.0, 4.0], [0.0, 0.0, 0.0, -2.0]])
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, rtol=1e-15)
    with pytest.raises(ValueError, match="zero or non-finite norm"):
        normalize([0.0, 0.0, 0.0, 0.0])


def _paper_eq5_matrix(omega):
    wx, wy, wz = omega
    return np.array([[0, wz, -wy, wx], [-wz, 0, wx, wy], [wy, -wx, 0, wz], [-wx, -wy, -wz, 0]])


def _paper_eq6_matrix(q):
    q1, q2, q3, q4 = q
    return np.array([
        [q1**2 - q2**2 - q3**2 + q4**2, 2 * (q1 * q2 + q3 * q4), 2 * (q1 * q3 - q2 * q4)],
        [2 * (q1 * q2 - q3 * q4), -q1**2 + q2**2 - q3**2 + q4**2, 2 * (q2 * q3 + q1 * q4)],
        [2 * (q1 * q3 + q2 * q4), 2 * (q2 * q3 - q1 * q4), -q1**2 - q2**2 + q3**2 + q4**2],
    ])


def test_papers_eq5_is_our_quaternion_rate_and_eq6_is_our_matrix_transposed():
    rng = np.random.default_rng(11)
    for q in Rotation.random(20, random_state=5).as_quat():
        omega = rng.normal(size=3)
        np.testing.assert_allclose(quat_derivative(q, omega), 0.5 * _paper_eq5_matrix(omega) @ q,
                                   atol=1e-15, rtol=0.0)
        np.testing.assert_allclose(_paper_eq6_matrix(q), rotation_matrix(q).T, atol=1e-15, rtol=0.0)


def test_spin_about_body_z_at_0_3_rad_s_for_2_s_is_the_rotation_by_0_6_rad():
    _, ys = integrate(state(omega=(0.0, 0.0, 0.3)), 2.0, RoverModel(), NO_GRAVITY)
    expected = Rotation.from_rotvec([0.0, 0.0, 0.6])
    assert (Rotation.from_quat(ys[-1, 6:10]) * expected.inv()).magnitude() < 1e-10
    np.testing.assert_allclose(ys[-1, 10:13], [0.0, 0.0, 0.3], atol=1e-13)


def test_body_rate_turns_about_the_body_axis_not_the_terrain_axis():
    # Tilted 90 deg about terrain x, the body z axis points along terrain -y: a body-z spin
    # must turn the rover about terrain -y, R(t) = R0 exp(t [omega]_x).
    r0 = Rotation.from_rotvec([math.pi / 2, 0.0, 0.0])
    omega = np.array([0.0, 0.0, 0.3])
    _, ys = integrate(state(q=r0.as_quat(), omega=omega), 2.0, RoverModel(), NO_GRAVITY)
    expected = r0 * Rotation.from_rotvec(2.0 * omega)
    assert (Rotation.from_quat(ys[-1, 6:10]) * expected.inv()).magnitude() < 1e-10
    np.testing.assert_allclose(expected.as_matrix(),
                               Rotation.from_rotvec([0.0, -0.6, 0.0]).as_matrix() @ r0.as_matrix(),
                               atol=1e-15)


# --- angular momentum (eqs. 3-4) ------------------------------------------------------

TUMBLE = state(q=Rotation.from_rotvec([0.4, 0.1, -0.7]).as_quat(), omega=(0.6, -1.1, 0.9))


@pytest.mark.parametrize("brake", [
    None,
    BrakeCommand(pair="x", omega_f0_rad_s=40.0, beta_rad_s2=0.0,
                 other_speeds_rad_s=(0.0, 0.0, -25.0, 10.0, 0.0, 60.0)),
    BrakeCommand(pair="y", omega_f0_rad_s=523.599, beta_rad_s2=104.72, t_c_s=0.05,
                 t_start_s=0.5, other_speeds_rad_s=(30.0, 30.0, 0.0, 0.0, -15.0, 0.0)),
], ids=["still wheels", "spinning wheels", "braking"])
def test_torque_free_tumble_conserves_world_angular_momentum(brake):
    ts, ys = integrate(TUMBLE, 5.0, ASYMMETRIC, NO_GRAVITY, brake, t_eval=np.linspace(0, 5, 51))
    h = np.array([angular_momentum_world(y, ASYMMETRIC, t, brake) for t, y in zip(ts, ys)])
    scale = np.linalg.norm(h[0])
    assert np.abs(h - h[0]).max() < 1e-9 * scale
    # The body really tumbles: its rates change by a large fraction of themselves.
    assert np.ptp(ys[:, 10:13], axis=0).max() > 0.3


def test_braking_a_free_cube_spins_it_up_at_2_m_r2_beta_over_i():
    model, brake = RoverModel(), BrakeCommand()
    i_yy = 20.0 * 0.2**2 / 6.0
    rate = 2.0 * 0.01 * 104.72 / i_yy
    ts, ys = integrate(state(), 0.2, model, NO_GRAVITY, brake, t_eval=[0.02, 0.05, 0.2])
    np.testing.assert_allclose(ys[1:, 11], rate * np.array([0.02, 0.05, 0.05]), rtol=1e-13)
    np.testing.assert_allclose(ys[1:, [10, 12]], 0.0, atol=1e-12)


def test_free_body_keeps_its_angular_momentum_across_brake_lock_up():
    brake = BrakeCommand(pair="z", omega_f0_rad_s=50.0, beta_rad_s2=100.0, t_c_s=1.0,
                         t_start_s=0.1)
    assert brake.t_lock_s == pytest.approx(0.6, rel=1e-15)
    times = [0.3, 0.6 - 1e-6, 0.6, 0.6 + 1e-6, 0.9, 1.5]
    ts, ys = integrate(TUMBLE, 1.5, ASYMMETRIC, NO_GRAVITY, brake, t_eval=times)
    h = np.array([angular_momentum_world(y, ASYMMETRIC, t, brake) for t, y in zip(ts, ys)])
    assert np.abs(h - h[0]).max() < 1e-9 * np.linalg.norm(h[0])
    after = ts >= 0.6
    np.testing.assert_array_equal([brake.relative_speeds(t) for t in ts[after]], 0.0)
    np.testing.assert_array_equal([brake.relative_accels(t) for t in ts[after]], 0.0)
    # Locked, all the momentum is the shell's: H_body = I omega.
    y = ys[-1]
    np.testing.assert_allclose(rotation_matrix(y[6:10]) @ ASYMMETRIC.inertia @ y[10:13], h[0],
                               rtol=0.0, atol=1e-9 * np.linalg.norm(h[0]))


def test_locked_pair_hands_its_momentum_to_a_resting_cube():
    brake = BrakeCommand(omega_f0_rad_s=5.0, beta_rad_s2=100.0, t_c_s=1.0)
    _, ys = integrate(state(), 1.0, RoverModel(), NO_GRAVITY, brake)
    np.testing.assert_allclose(ys[-1, 10:13], [0.0, 2 * 0.01 * 5.0 / (20 * 0.04 / 6), 0.0],
                               rtol=1e-10, atol=1e-14)


# --- translation (eq. 1) and energy ---------------------------------------------------

def test_free_flight_under_uniform_gravity_follows_the_parabola_and_conserves_energy():
    gravity = UniformGravity()
    y0 = state(r=(0.1, -0.2, 0.3), v=(0.01, 0.02, 0.015),
               q=Rotation.from_rotvec([0.2, 0.3, 0.1]).as_quat(), omega=(0.5, -0.2, 0.8))
    ts, ys = integrate(y0, 300.0, ASYMMETRIC, gravity, t_eval=np.linspace(0, 300, 31))
    expected = y0[0:3] + np.outer(ts, y0[3:6]) - 0.5e-4 * np.outer(ts**2, [0, 0, 1])
    np.testing.assert_allclose(ys[:, 0:3], expected, rtol=0.0, atol=1e-9)
    e = np.array([energy(y, ASYMMETRIC, gravity) for y in ys])
    assert np.abs(e - e[0]).max() < 1e-10 * np.abs(e[0])


def _ryugu_start():
    return state(r=(RYUGU_RADIUS, 0.0, 0.0), v=(0.05, 0.2, 0.05),
                 q=Rotation.from_rotvec([0.1, 0.2, 0.3]).as_quat(), omega=(0.02, -0.01, 0.03))


def test_jacobi_integral_is_conserved_on_a_ryugu_like_spinning_asteroid():
    gravity = PointMassGravity(RYUGU_GM, spin_rad_s=RYUGU_SPIN)
    ts, ys = integrate(_ryugu_start(), 1.0e4, ASYMMETRIC, gravity,
                       t_eval=np.linspace(0.0, 1.0e4, 41))
    assert np.linalg.norm(ys[:, 0:3], axis=1).min() > 300.0
    c = np.array([jacobi_integral(y, gravity) for y in ys])
    assert np.abs(c - c[0]).max() < 1e-9 * np.abs(c[0])
    # The spin matters: the energy relative to the frame alone is not conserved.
    e = np.array([energy(y, ASYMMETRIC, gravity) for y in ys])
    assert np.ptp(e) > 1e-3 * np.abs(e[0])


@pytest.mark.parametrize("center", [(0.0, 0.0, 0.0), (-RYUGU_RADIUS, 0.0, 0.0)],
                         ids=["asteroid frame", "terrain frame on the equator"])
def test_motion_in_the_spinning_frame_is_the_inertial_motion_seen_from_it(center):
    # Inertial frame = asteroid frame at t = 0, both centred on the asteroid. The spinning
    # frame's coordinates are offset by `center`: with the asteroid's centre off the frame's
    # spin axis through the origin, the centrifugal term must be taken about `center`.
    center = np.array(center)
    y0 = _ryugu_start()
    y_inertial = y0.copy()
    y_inertial[3:6] += np.cross(RYUGU_SPIN, y0[0:3])
    y_spinning = y0.copy()
    y_spinning[0:3] += center
    t_eval = np.linspace(0.0, 6000.0, 13)
    _, ys_in = integrate(y_inertial, 6000.0, ASYMMETRIC, PointMassGravity(RYUGU_GM),
                         t_eval=t_eval)
    _, ys_rot = integrate(y_spinning, 6000.0, ASYMMETRIC,
                          PointMassGravity(RYUGU_GM, center_m=center, spin_rad_s=RYUGU_SPIN),
                          t_eval=t_eval)
    for t, y_in, y_rot in zip(t_eval, ys_in, ys_rot):
        frame = Rotation.from_rotvec(-RYUGU_SPIN * t)  # inertial -> spinning components
        np.testing.assert_allclose(y_rot[0:3], center + frame.apply(y_in[0:3]), rtol=0, atol=1e-6)
        attitude = frame * Rotation.from_quat(y_in[6:10])
        assert (Rotation.from_quat(y_rot[6:10]) * attitude.inv()).magnitude() < 1e-9
        np.testing.assert_allclose(y_rot[10:13], y_in[10:13], rtol=0, atol=1e-11)


def test_a_shell_co_rotating_with_the_asteroid_keeps_its_attitude_in_the_asteroid_frame():
    gravity = PointMassGravity(RYUGU_GM, spin_rad_s=RYUGU_SPIN)
    q0 = Rotation.from_rotvec([0.3, -0.4, 0.5]).as_quat()
    omega = rotation_matrix(q0).T @ RYUGU_SPIN
    y0 = state(r=(RYUGU_RADIUS, 0.0, 0.0), q=q0, omega=omega)
    np.testing.assert_allclose(rhs(0.0, y0, RoverModel(), gravity)[6:10], 0.0, atol=1e-20)


@pytest.mark.parametrize("preset", ["flat", "rocks_5_6cm"])
def test_a_rover_resting_on_bennus_equator_stays_at_rest_in_the_spinning_frame(preset):
    # Bennu's equator: the centrifugal term takes half of gravity, and the ground turns with
    # the frame. At rest the springs carry the apparent weight, the shell turns with the frame
    # (omega = R^T Omega) and its contacts do not slide, so nothing moves; before, the start
    # was sunk for the full weight and counter-rotated at -Omega (4e-4 rad/s), which friction
    # dragged into a 3.6e-5 m/s roll within 5 s.
    from hop_sim import config, scenario
    from hop_sim.sim.ballistic import effective_acceleration
    from hop_sim.sim.dynamics import rate_in_frame

    sc = scenario.build(config.load(overrides=["gravity.model=point_mass", "gravity.body=bennu",
                                               "gravity.latitude_deg=0", f"terrain.preset={preset}",
                                               # The stiff solver: an explicit one (RK45) at rest on the
                                               # springs steps at its stability limit and holds the
                                               # speed to 1e-8 m/s, not to the 4.5e-11 of the frame.
                                               "integrator.method=LSODA"]))
    sim = sc.simulation
    y0 = sc.start_state()
    apparent = effective_acceleration(sim.gravity, y0[0:3])
    assert -apparent[2] == pytest.approx(0.5 * -sim.gravity.acceleration(y0[0:3])[2], rel=0.02)
    assert np.abs(rate_in_frame(y0, sim.gravity)).max() < 1e-20
    _, force, _, _, friction = sim.contact_state(y0)
    # On rocks the static finish holds the vertical load to its residual (the moments share it).
    assert force[2] == pytest.approx(-sim.model.mass_kg * apparent[2], rel=1e-6 if preset == "flat" else 1e-5)
    assert np.abs(friction).max() < 1e-12 * force[2]
    t, y = sim.trajectory(y0, 5.0)
    speed = np.linalg.norm(y[3:6], axis=0) + sim.hull_radius_m * np.linalg.norm(rate_in_frame(y, sim.gravity), axis=0)
    # Flat ground: 4.5e-11 m/s. On rocks the regularised friction of eq. 11 lets the settled
    # rover creep, as in the paper's uniform field (2.1e-5 m/s at this spot there, 8.8e-6 m/s
    # here in half the apparent gravity).
    assert speed.max() < (1e-9 if preset == "flat" else 2e-5)


def test_contact_force_and_terrain_frame_moment_enter_as_f_over_m_and_r_transpose_m():
    model = ASYMMETRIC
    q = Rotation.from_rotvec([math.pi / 2, 0.0, 0.0]).as_quat()
    force, moment = np.array([0.2, -0.1, 0.4]), np.array([0.0, 0.0, 0.01])
    dy = rhs(0.0, state(q=q), model, UniformGravity(), None, lambda t, y: (force, moment))
    np.testing.assert_allclose(dy[3:6], force / 20.0 + [0.0, 0.0, -1.0e-4], rtol=1e-14)
    body_moment = np.array([0.0, 0.01, 0.0])  # terrain +z is body +y after +90 deg about x
    np.testing.assert_allclose(dy[10:13], np.linalg.solve(model.inertia, body_moment),
                               rtol=1e-12)


@pytest.mark.parametrize("gravity", [
    UniformGravity(g_m_s2=2.0e-4, direction=(1.0, 0.0, -1.0)),
    PointMassGravity(RYUGU_GM, center_m=(0.0, 0.0, -RYUGU_RADIUS)),
])
def test_gravity_is_minus_the_gradient_of_its_potential(gravity):
    r, h = np.array([3.0, -2.0, 1.5]), 1e-3
    grad = [(gravity.potential(r + h * e) - gravity.potential(r - h * e)) / (2 * h)
            for e in np.eye(3)]
    np.testing.assert_allclose(gravity.acceleration(r), -np.array(grad), rtol=1e-8)
    batch = np.array([r, 2 * r])
    np.testing.assert_allclose(gravity.acceleration(batch)[0], gravity.acceleration(r), rtol=1e-15)


# --- parameters (rover.py, gravity.py) ------------------------------------------------

def test_default_rover_is_the_papers_20_kg_cube_of_edge_0_2_m():
    model = RoverModel()
    np.testing.assert_allclose(model.inertia, np.eye(3) * 20.0 * 0.04 / 6.0, rtol=1e-15)
    assert model.mass_kg == 20.0
    assert model.hull_vertices.shape == (8, 3)
    np.testing.assert_allclose(np.abs(model.hull_vertices), 0.1, rtol=1e-15)


def test_com_offset_shifts_the_hull_into_the_body_frame():
    offset = (0.01, -0.02, 0.03)
    model = RoverModel(com_offset_m=offset, inertia_kg_m2=np.diag([0.13, 0.14, 0.12]))
    cube = RoverModel().hull_vertices
    np.testing.assert_allclose(model.hull_vertices, cube - offset, rtol=0, atol=1e-17)


@pytest.mark.parametrize("kwargs, key, allowed", [
    ({"mass_kg": -1.0}, "rover.mass_kg", "must be a finite number > 6 kg"),
    ({"mass_kg": math.nan}, "rover.mass_kg", "must be a finite number > 6 kg"),
    ({"mass_kg": 5.0}, "rover.mass_kg", "must be a finite number > 6 kg"),
    ({"edge_m": 0.0}, "rover.edge_m", "must be a finite number > 0"),
    ({"inertia_kg_m2": np.diag([0.1, -0.1, 0.1])}, "rover.inertia_kg_m2", "positive definite"),
    ({"inertia_kg_m2": [[0.1, 0.2, 0], [0.2, 0.1, 0], [0, 0, 0.1]]}, "rover.inertia_kg_m2",
     "positive definite"),
    ({"inertia_kg_m2": np.diag([0.05, 0.05, 0.12])}, "rover.inertia_kg_m2", "triangle inequality"),
    ({"inertia_kg_m2": [[0.1, 0.01, 0], [0, 0.1, 0], [0, 0, 0.1]]}, "rover.inertia_kg_m2",
     "symmetric"),
    ({"inertia_kg_m2": np.diag([0.1, math.nan, 0.1])}, "rover.inertia_kg_m2", "finite"),
    ({"inertia_kg_m2": np.eye(2)}, "rover.inertia_kg_m2", "3x3"),
    ({"inertia_kg_m2": np.eye(3) * 1333.0}, "rover.inertia_kg_m2", "check the units"),
    ({"vertices_m": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]}, "rover.vertices_m",
     "must span a solid"),
    ({"vertices_m": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "inertia_kg_m2": np.eye(3) * 0.1},
     "rover.vertices_m", "must span a solid"),
    ({"vertices_m": RoverModel().hull_vertices}, "rover.inertia_kg_m2", "must be given"),
    ({"com_offset_m": (0.2, 0.0, 0.0), "inertia_kg_m2": np.eye(3) * 0.1}, "rover.com_offset_m",
     "inside the hull"),
    ({"com_offset_m": (0.0, math.inf, 0.0)}, "rover.com_offset_m", "finite"),
])
def test_invalid_rover_parameters_raise_naming_their_key(kwargs, key, allowed):
    with pytest.raises(ConfigError, match=rf"^{key} = .*: .*{allowed}") as info:
        RoverModel(**kwargs)
    assert info.value.key == key
    assert isinstance(info.value, ValueError)


def test_a_flat_body_on_the_triangle_inequality_boundary_is_accepted():
    model = RoverModel(inertia_kg_m2=np.diag([0.05, 0.08, 0.13]))
    assert model.inertia[2, 2] == 0.13


@pytest.mark.parametrize("make, key", [
    (lambda: UniformGravity(g_m_s2=-1e-4), "gravity.g_m_s2"),
    (lambda: UniformGravity(g_m_s2=math.nan), "gravity.g_m_s2"),
    (lambda: UniformGravity(direction=(0.0, 0.0, 0.0)), "gravity.direction"),
    (lambda: UniformGravity(direction=(0.0, 1.0)), "gravity.direction"),
    (lambda: PointMassGravity(0.0), "gravity.gm_m3_s2"),
    (lambda: PointMassGravity(math.inf), "gravity.gm_m3_s2"),
    (lambda: PointMassGravity(30.0, spin_rad_s=(0.0, 0.0, math.nan)), "gravity.spin_rad_s"),
    (lambda: PointMassGravity(30.0, center_m=(1.0, 2.0)), "gravity.center_m"),
])
def test_invalid_gravity_parameters_raise_naming_their_key(make, key):
    with pytest.raises(ConfigError, match=rf"^{key} = .*: must") as info:
        make()
    assert info.value.key == key
