"""Elastic-foundation contact forces, paper eqs. 8-14 (contact.py on top of geometry.py)."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hop_sim.model.contact import ContactParams, contact_wrench
from hop_sim.model.geometry import (
    ContactElements,
    ConvexPolyhedron,
    ground_contact_elements,
    polyhedron_contact_elements,
)

EDGE = 0.2
CUBE = ConvexPolyhedron.cube(EDGE)
PARAMS = ContactParams()
ZERO = np.zeros(3)
UP = np.array([0.0, 0.0, 1.0])


def one_element(center=(0.0, 0.0, 0.0), area=1e-3, depth=1e-3, normal=UP):
    return ContactElements(
        np.array([center], float),
        np.array([normal], float),
        np.array([area]),
        np.array([depth]),
        np.array([0]),
    )


# --- parameters ---------------------------------------------------------------------------


def test_table_1_layer_stiffness_is_5_06e7_n_per_m3():
    assert PARAMS.c_l == pytest.approx(5.06e7, rel=1e-3)


@pytest.mark.parametrize(
    "key, value, allowed",
    [
        ("youngs_modulus_pa", 0.0, "> 0"),
        ("youngs_modulus_pa", math.inf, "finite"),
        ("poisson_ratio", 0.7, "in (0, 0.5)"),
        ("poisson_ratio", 0.5, "in (0, 0.5)"),
        ("poisson_ratio", 0.0, "in (0, 0.5)"),
        ("layer_thickness_m", -0.02, "> 0"),
        ("damping_n_s_m3", -1.0, ">= 0"),
        ("damping_depth_m", 0.0, "> 0"),
        ("friction_mu", -0.1, ">= 0"),
        ("friction_mu", math.nan, "finite"),
        ("v_eps_m_s", 0.0, "> 0"),
        ("v_eps_m_s", "1e-3", "number"),
        ("friction_mu", True, "number"),
    ],
)
def test_invalid_parameter_raises_naming_its_key_and_range(key, value, allowed):
    with pytest.raises(ValueError) as info:
        ContactParams(**{key: value})
    message = str(info.value)
    assert message.startswith(f"contact.{key} = {value!r}: must be")
    assert allowed in message


def test_poisson_ratio_message_reads_as_documented():
    with pytest.raises(
        ValueError, match=r"^contact\.poisson_ratio = 0\.7: must be in \(0, 0\.5\)$"
    ):
        ContactParams(poisson_ratio=0.7)


def test_zero_damping_and_friction_are_allowed():
    p = ContactParams(damping_n_s_m3=0, friction_mu=0)
    assert p.damping_n_s_m3 == 0.0 and isinstance(p.friction_mu, float)


# --- normal force: spring, damping, no tension --------------------------------------------


def test_element_at_rest_carries_the_spring_force_cl_a_u():
    w = contact_wrench(one_element(area=2e-3, depth=3e-4), ZERO, ZERO, ZERO, PARAMS)
    assert w.normal_force[0] == pytest.approx(PARAMS.c_l * 2e-3 * 3e-4, rel=1e-12)
    np.testing.assert_allclose(w.force, [0.0, 0.0, PARAMS.c_l * 2e-3 * 3e-4], rtol=1e-12)
    np.testing.assert_array_equal(w.friction_force, 0.0)


@pytest.mark.parametrize("depth", [1e-3, 0.02, 0.05])
def test_damping_grows_with_depth_until_the_damping_depth(depth):
    approach = 1e-3
    w = contact_wrench(
        one_element(area=1e-3, depth=depth), [0.0, 0.0, -approach], ZERO, ZERO, PARAMS
    )
    spring = PARAMS.c_l * 1e-3 * depth
    damping = PARAMS.damping_n_s_m3 * 1e-3 * approach * min(depth / PARAMS.damping_depth_m, 1.0)
    assert w.normal_force[0] == pytest.approx(spring + damping, rel=1e-12)


def test_pulling_out_fast_gives_no_tension():
    w = contact_wrench(one_element(depth=1e-4), [0.3, 0.0, 1.0], ZERO, ZERO, PARAMS)
    assert w.normal_force[0] == 0.0
    np.testing.assert_array_equal(w.force, 0.0)
    np.testing.assert_array_equal(w.friction_force, 0.0)


# --- friction -----------------------------------------------------------------------------


@pytest.mark.parametrize("ratio", [1.0, 2.0, 1e3])
def test_sliding_at_or_above_v_eps_gives_exactly_mu_fn_against_the_slip(ratio):
    slip = np.array([3.0, -4.0, 0.0]) / 5.0 * ratio * PARAMS.v_eps_m_s
    w = contact_wrench(one_element(), slip, ZERO, ZERO, PARAMS)
    expected = -PARAMS.friction_mu * w.normal_force[0] * slip / np.linalg.norm(slip)
    np.testing.assert_allclose(w.friction_force[0], expected, rtol=1e-12)


@pytest.mark.parametrize("s", [0.0, 1e-6, 0.3, 0.999])
def test_slow_slip_below_v_eps_follows_the_quadratic(s):
    slip = np.array([0.0, 1.0, 0.0]) * s * PARAMS.v_eps_m_s
    w = contact_wrench(one_element(), slip, ZERO, ZERO, PARAMS)
    magnitude = PARAMS.friction_mu * w.normal_force[0] * s * (2.0 - s)
    np.testing.assert_allclose(w.friction_force[0], [0.0, -magnitude, 0.0], rtol=1e-12, atol=0.0)


def test_friction_ignores_the_normal_velocity_and_opposes_the_tangential_part():
    n = np.array([0.0, 0.6, 0.8])
    tangential = np.array([1.0, 0.0, 0.0]) * 5 * PARAMS.v_eps_m_s
    w = contact_wrench(one_element(normal=n), tangential - 1e-4 * n, ZERO, ZERO, PARAMS)
    expected = -PARAMS.friction_mu * w.normal_force[0] * np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(
        w.friction_force[0], expected, rtol=1e-12, atol=1e-14 * np.abs(expected).max()
    )
    assert w.friction_force[0] @ n == pytest.approx(0.0, abs=1e-15 * np.abs(expected).max())


def test_spinning_rover_slips_at_omega_cross_lever():
    # Rover spinning about z; element 0.1 m off the axis slides tangentially at 0.1 * omega.
    omega = np.array([0.0, 0.0, 0.05])
    w = contact_wrench(one_element(center=(0.1, 0.0, 0.0)), ZERO, omega, ZERO, PARAMS)
    slip = np.cross(omega, [0.1, 0.0, 0.0])
    np.testing.assert_allclose(
        w.friction_force[0],
        -PARAMS.friction_mu * w.normal_force[0] * slip / np.linalg.norm(slip),
        rtol=1e-12,
    )


# --- moments ------------------------------------------------------------------------------


def test_off_centre_element_gives_moment_lever_cross_force():
    c = np.array([0.07, -0.04, -0.1])
    r = np.array([0.01, 0.02, 0.0])
    w = contact_wrench(one_element(center=c), [0.02, 0.01, -0.001], [0.1, -0.2, 0.3], r, PARAMS)
    f = w.normal_force[0] * UP + w.friction_force[0]
    np.testing.assert_allclose(w.force, f, rtol=1e-12)
    np.testing.assert_allclose(w.moment, np.cross(c - r, f), rtol=1e-12)


def test_wrench_sums_elements_and_their_moments():
    rng = np.random.default_rng(11)
    k = 9
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    el = ContactElements(
        rng.normal(size=(k, 3)) * 0.1,
        n,
        rng.uniform(0, 1e-3, k),
        rng.uniform(0, 3e-2, k),
        np.zeros(k, int),
    )
    v, omega, r = rng.normal(size=3) * 1e-3, rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.1
    w = contact_wrench(el, v, omega, r, PARAMS)
    f = w.normal_force[:, None] * n + w.friction_force
    np.testing.assert_allclose(w.force, f.sum(axis=0), rtol=1e-12)
    np.testing.assert_allclose(
        w.moment, np.cross(el.centers - r, f).sum(axis=0), rtol=1e-12, atol=1e-15
    )


def test_no_elements_give_zero_wrench():
    w = contact_wrench(ContactElements.empty(), [1.0, 0, 0], [0, 1.0, 0], ZERO, PARAMS)
    np.testing.assert_array_equal(w.force, 0.0)
    np.testing.assert_array_equal(w.moment, 0.0)
    assert w.normal_force.shape == (0,) and w.friction_force.shape == (0, 3)


# --- whole bodies -------------------------------------------------------------------------


def test_resting_cube_sinks_mg_over_cl_a():
    # The depth at which the flat cube's spring force carries its weight is m g / (c_l A).
    m, g = 20.0, 1.0e-4
    sink = m * g / (PARAMS.c_l * EDGE**2)
    el = ground_contact_elements(CUBE.transformed(np.eye(3), [0.0, 0.0, EDGE / 2 - sink]))
    w = contact_wrench(el, ZERO, ZERO, [0.0, 0.0, EDGE / 2 - sink], PARAMS)
    assert w.force[2] == pytest.approx(m * g, rel=1e-6)
    np.testing.assert_allclose(w.force[:2], 0.0, atol=1e-18)
    np.testing.assert_allclose(w.moment, 0.0, atol=1e-15)


def test_summed_spring_force_on_a_corner_is_cl_times_overlap_volume():
    R = Rotation.from_euler("xy", [0.6, 0.5]).as_matrix()
    depth = 4e-3
    P = CUBE.transformed(R, [0.0, 0.0, -(CUBE.vertices @ R.T)[:, 2].min() - depth])
    overlap = P.clipped_by_halfspace(UP, 0.0)
    w = contact_wrench(ground_contact_elements(P), ZERO, ZERO, P.centroid, PARAMS)
    np.testing.assert_allclose(w.force, PARAMS.c_l * overlap.volume * UP, rtol=1e-9)


# --- continuity along a path of poses -----------------------------------------------------

RHO = math.sqrt(3.0) * EDGE / 2  # farthest hull point from the centre of mass
SURFACE = 6 * EDGE**2


def spring_force(elements):
    return contact_wrench(elements, ZERO, ZERO, ZERO, PARAMS).force


def step_bound(rotations, positions):
    """``c_l`` x rover surface x the largest displacement of a hull point per step.

    Rigid motion changes the overlap volume at the rate ``integral over the rover's surface
    inside the body of v . n``, so ``|dV| <= surface x max displacement``; with the normals of
    all elements equal, ``|F| = c_l V``.
    """
    turn = (
        Rotation.from_matrix(rotations[1:]) * Rotation.from_matrix(rotations[:-1]).inv()
    ).magnitude()
    return PARAMS.c_l * SURFACE * (np.linalg.norm(np.diff(positions, axis=0), axis=1) + RHO * turn)


def ground_path(n):
    """Flat face contact -> tilt onto an edge -> roll onto a corner, 2 +- 1 mm deep, sliding."""
    s = np.linspace(0.0, 1.0, n)
    rot = Rotation.from_euler("zyx", np.column_stack([0.3 * s, 0.5 * s**2, 0.4 * s]))
    R = rot.as_matrix()
    lowest = np.einsum("kij,vj->kvi", R, CUBE.vertices)[..., 2].min(axis=1)
    depth = 2e-3 * (1.0 + 0.5 * np.sin(2 * np.pi * s))
    pos = np.column_stack([0.05 * s, -0.03 * s, -lowest - depth])
    return R, pos


def rock_path(n, rock):
    """The cube sliding and turning over a rock's top vertex, always 3 +- 1 mm into it."""
    s = np.linspace(0.0, 1.0, n)
    R = Rotation.from_euler(
        "zxy", np.column_stack([0.8 * s, 0.9 * s - 0.3, 0.6 * np.sin(3 * s)])
    ).as_matrix()
    top = rock.vertices[np.argmax(rock.vertices[:, 2])]
    xy = np.column_stack([-0.06 + 0.12 * s, 0.04 - 0.07 * s])
    pos = np.zeros((n, 3))
    for k in range(n):
        # Height of the cube's lower surface over the rock's top vertex, for the centre at (xy, 0).
        normals, offsets = CUBE.normals @ R[k].T, CUBE.offsets + (
            CUBE.normals @ R[k].T
        ) @ np.append(xy[k], 0.0)
        down = normals[:, 2] < 0
        lower = np.max((offsets[down] - normals[down, :2] @ top[:2]) / normals[down, 2])
        pos[k] = np.append(xy[k], top[2] - 3e-3 * (1 + 0.3 * np.sin(5 * s[k])) - lower)
    return R, pos


def forces_along(path, elements_of):
    R, pos = path
    return np.array([spring_force(elements_of(CUBE.transformed(r, p))) for r, p in zip(R, pos)])


def test_ground_spring_force_is_continuous_through_face_edge_and_corner_contact():
    path = ground_path(2000)
    F = forces_along(path, ground_contact_elements)
    jumps = np.linalg.norm(np.diff(F, axis=0), axis=1)
    assert np.all(jumps <= step_bound(*path))
    # A jump would stay when the step is halved; a continuous force's steps halve with it.
    fine = np.linalg.norm(
        np.diff(forces_along(ground_path(4000), ground_contact_elements), axis=0), axis=1
    )
    assert fine.max() < 0.6 * jumps.max()
    assert F[:, 2].min() > 0.0 and np.abs(F[:, :2]).max() == 0.0


ROCK = ConvexPolyhedron.icosahedron(0.10).transformed(
    Rotation.from_euler("xyz", [0.3, 1.1, -0.4]).as_matrix(), np.zeros(3)
)


def test_rock_spring_force_is_continuous_as_the_rover_slides_and_turns_over_it():
    path = rock_path(2000, ROCK)
    F = forces_along(path, lambda P: polyhedron_contact_elements(P, ROCK, 1))
    assert np.all(np.linalg.norm(F, axis=1) > 0.0)
    # The magnitude c_l V obeys the same bound as on the ground; the direction n also turns.
    magnitude_steps = np.abs(np.diff(np.linalg.norm(F, axis=1)))
    assert np.all(magnitude_steps <= step_bound(*path))
    jumps = np.linalg.norm(np.diff(F, axis=0), axis=1)
    fine = np.linalg.norm(
        np.diff(
            forces_along(rock_path(4000, ROCK), lambda P: polyhedron_contact_elements(P, ROCK, 1)),
            axis=0,
        ),
        axis=1,
    )
    assert fine.max() < 0.6 * jumps.max()
