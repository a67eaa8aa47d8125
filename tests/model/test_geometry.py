"""Convex polyhedra and the exact overlap decomposition (geometry.py).

The overlap volumes the contact elements must reproduce are computed independently: the
intersection of all face half-spaces by Qhull (scipy.spatial.HalfspaceIntersection) around a
Chebyshev centre found by linear programming, then ConvexHull's volume.
"""

import math

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection
from scipy.spatial.transform import Rotation

from hop_sim.model.geometry import (
    ContactElements,
    ConvexPolyhedron,
    GeometryError,
    ground_contact_elements,
    polyhedron_contact_elements,
)

EDGE = 0.2
CUBE = ConvexPolyhedron.cube(EDGE)
DEPTHS = [1e-6, 1e-5, 1e-4, 1e-3, 1e-2]
VOLUME_RTOL = 1e-6
GROUND = (np.array([[0.0, 0.0, 1.0]]), np.array([0.0]))


def reference_volume(bodies, anchor, scale):
    """Volume of the intersection of the bodies' half-spaces ``normals @ x <= offsets``.

    Solved in ``y = (x - anchor) / scale`` with ``anchor`` near the overlap and ``scale`` its
    size, so that the LP tolerances and Qhull see a region of size about 1.
    """
    A = np.vstack([b[0] for b in bodies])
    b = np.concatenate([b[1] for b in bodies])
    b_y = (b - A @ anchor) / scale
    norms = np.linalg.norm(A, axis=1)
    lp = linprog(
        [0, 0, 0, -1],
        A_ub=np.column_stack([A, norms]),
        b_ub=b_y,
        bounds=[(None, None)] * 3 + [(0, None)],
    )
    assert lp.status == 0 and lp.x[3] > 0.0, "reference: the half-spaces have no interior"
    centre = lp.x[:3]
    hs = HalfspaceIntersection(np.column_stack([A, A @ centre - b_y]), np.zeros(3))
    return ConvexHull(hs.intersections).volume * scale**3


def planes(p: ConvexPolyhedron):
    return p.normals, p.offsets


def contact_rotation(kind: str, rng) -> np.ndarray:
    """A cube attitude that puts a face, an edge or a corner lowest, with a random yaw."""
    yaw = Rotation.from_euler("z", rng.uniform(0, 2 * np.pi))
    if kind == "face":
        tilt = Rotation.identity()
    elif kind == "edge":
        tilt = Rotation.from_euler("x", rng.uniform(0.1, 0.7))
    else:
        # Body diagonal (1, 1, 1) pointing down, perturbed so no face or edge is level.
        tilt = Rotation.align_vectors([[0, 0, -1]], [[1, 1, 1]])[0] * Rotation.from_rotvec(
            rng.uniform(-0.1, 0.1, 3)
        )
    return (yaw * tilt).as_matrix()


def pressed_into_ground(R, depth):
    """The cube at attitude R with its lowest point ``depth`` below z = 0."""
    t = np.array([0.013, -0.021, -(CUBE.vertices @ R.T)[:, 2].min() - depth])
    return CUBE.transformed(R, t)


# --- the polyhedron itself ----------------------------------------------------------------


def test_cube_has_six_square_faces_volume_edge_cubed_centroid_at_origin():
    assert len(CUBE.vertices) == 8
    assert sorted(len(f) for f in CUBE.faces) == [4] * 6
    assert CUBE.volume == pytest.approx(EDGE**3, rel=1e-12)
    np.testing.assert_allclose(CUBE.centroid, 0.0, atol=1e-15)
    np.testing.assert_allclose(np.sort(np.abs(CUBE.normals).max(axis=1)), 1.0, atol=1e-15)
    np.testing.assert_allclose(CUBE.offsets, EDGE / 2, rtol=1e-12)


@pytest.mark.parametrize(
    "name, n_faces, face_size, volume_over_r3",
    [
        # Volumes from the edge a of a solid with circumradius R (standard formulas).
        ("tetrahedron", 4, 3, (4 / math.sqrt(6)) ** 3 / (6 * math.sqrt(2))),
        ("octahedron", 8, 3, math.sqrt(2) ** 3 * math.sqrt(2) / 3),
        (
            "dodecahedron",
            12,
            5,
            (4 / (math.sqrt(3) * (1 + math.sqrt(5)))) ** 3 * (15 + 7 * math.sqrt(5)) / 4,
        ),
        ("icosahedron", 20, 3, (1 / math.sin(2 * math.pi / 5)) ** 3 * 5 * (3 + math.sqrt(5)) / 12),
    ],
)
def test_regular_solid_has_its_faces_and_the_given_circumscribed_diameter(
    name, n_faces, face_size, volume_over_r3
):
    d = 0.07
    solid = getattr(ConvexPolyhedron, name)(d)
    assert len(solid.faces) == n_faces
    assert all(len(f) == face_size for f in solid.faces)
    np.testing.assert_allclose(np.linalg.norm(solid.vertices, axis=1), d / 2, rtol=1e-12)
    assert solid.volume == pytest.approx(volume_over_r3 * (d / 2) ** 3, rel=1e-12)
    np.testing.assert_allclose(solid.centroid, 0.0, atol=1e-15)


def test_geodesic_sphere_is_inscribed_in_its_diameter_and_approaches_the_ball():
    d = 0.05
    ball = math.pi * d**3 / 6
    missing = []
    for subdivisions in range(4):
        sphere = ConvexPolyhedron.geodesic_sphere(d, subdivisions)
        assert len(sphere.faces) == 20 * 4**subdivisions
        np.testing.assert_allclose(np.linalg.norm(sphere.vertices, axis=1), d / 2, rtol=1e-12)
        missing.append(1.0 - sphere.volume / ball)
    assert missing[0] == pytest.approx(
        1.0 - ConvexPolyhedron.icosahedron(d).volume / ball, rel=1e-12
    )
    # The gap to the ball scales with the squared edge length: about 4x less per subdivision.
    assert all(3.0 < a / b < 5.0 for a, b in zip(missing, missing[1:]))


@pytest.mark.parametrize(
    "solid",
    [
        CUBE,
        ConvexPolyhedron.dodecahedron(0.1),
        ConvexPolyhedron.from_vertices(np.random.default_rng(3).normal(size=(40, 3))),
    ],
    ids=["cube", "dodecahedron", "random hull"],
)
def test_faces_are_counter_clockwise_from_outside_and_planes_bound_the_solid(solid):
    scale = np.abs(solid.vertices).max()
    for face, n, d in zip(solid.faces, solid.normals, solid.offsets):
        p = solid.vertices[face]
        area_vector = 0.5 * np.cross(p - p[0], np.roll(p, -1, axis=0) - p[0]).sum(axis=0)
        np.testing.assert_allclose(area_vector / np.linalg.norm(area_vector), n, atol=1e-12)
        np.testing.assert_allclose(p @ n, d, atol=1e-12 * scale)
    assert (solid.vertices @ solid.normals.T - solid.offsets).max() <= 1e-12 * scale
    # Euler: V - E + F = 2 for the merged polygon faces.
    edges = {tuple(sorted((f[i], f[(i + 1) % len(f)]))) for f in solid.faces for i in range(len(f))}
    assert len(solid.vertices) - len(edges) + len(solid.faces) == 2


def test_hull_merges_coplanar_triangles_and_drops_points_on_faces_or_inside():
    h = EDGE / 2
    extra = [[0, 0, h], [h, 0, 0], [0, h / 2, -h], [0.01, 0.02, 0.03], [h, h, 0]]
    solid = ConvexPolyhedron.from_vertices(np.vstack([CUBE.vertices, extra]))
    assert len(solid.vertices) == 8
    assert sorted(len(f) for f in solid.faces) == [4] * 6
    assert solid.volume == pytest.approx(EDGE**3, rel=1e-12)


@pytest.mark.parametrize(
    "points, words",
    [
        (np.eye(3), "at least 4"),
        (np.zeros((5, 2)), "shape"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 3, 0]], "coplanar"),
        ([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], "coplanar"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, np.nan]], "non-finite"),
    ],
    ids=["three points", "2-D points", "coplanar", "collinear", "nan"],
)
def test_bad_vertex_sets_raise_geometry_error_naming_the_problem(points, words):
    with pytest.raises(GeometryError, match=words) as info:
        ConvexPolyhedron.from_vertices(points)
    assert isinstance(info.value, ValueError)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "call",
    [
        lambda: ConvexPolyhedron.cube(-1.0),
        lambda: ConvexPolyhedron.icosahedron(0.0),
        lambda: ConvexPolyhedron.geodesic_sphere(1.0, 9),
    ],
    ids=["negative edge", "zero diameter", "too many subdivisions"],
)
def test_bad_solid_sizes_raise_geometry_error(call):
    with pytest.raises(GeometryError):
        call()


def test_explicit_faces_are_checked_against_their_planes():
    same = ConvexPolyhedron(CUBE.vertices, list(CUBE.faces), CUBE.normals, CUBE.offsets)
    assert same.volume == pytest.approx(EDGE**3, rel=1e-12)
    with pytest.raises(GeometryError, match="outside a face plane"):
        ConvexPolyhedron(CUBE.vertices, list(CUBE.faces), -CUBE.normals, -CUBE.offsets)
    with pytest.raises(GeometryError, match="counter-clockwise"):
        ConvexPolyhedron(CUBE.vertices, [f[::-1] for f in CUBE.faces], CUBE.normals, CUBE.offsets)
    with pytest.raises(GeometryError, match="face 2"):
        ConvexPolyhedron(
            CUBE.vertices, [*CUBE.faces[:2], [0, 1], *CUBE.faces[3:]], CUBE.normals, CUBE.offsets
        )


def test_polyhedron_is_immutable():
    with pytest.raises(AttributeError):
        CUBE.vertices = np.zeros((8, 3))
    with pytest.raises(ValueError):
        CUBE.vertices[0, 0] = 1.0


def test_rigid_motion_keeps_volume_and_moves_centroid_and_planes():
    R = Rotation.from_euler("xyz", [0.4, -1.1, 2.0]).as_matrix()
    t = np.array([0.3, -0.2, 1.5])
    solid = ConvexPolyhedron.dodecahedron(0.1)
    moved = solid.transformed(R, t)
    assert moved.volume == pytest.approx(solid.volume, rel=1e-12)
    np.testing.assert_allclose(moved.centroid, R @ solid.centroid + t, atol=1e-14)
    np.testing.assert_allclose(moved.normals, solid.normals @ R.T, atol=1e-15)
    np.testing.assert_allclose(
        moved.vertices @ moved.normals.T - moved.offsets,
        solid.vertices @ solid.normals.T - solid.offsets,
        atol=1e-14,
    )


@pytest.mark.parametrize(
    "R",
    [np.diag([1.0, 1.0, -1.0]), 2.0 * np.eye(3), np.full((3, 3), np.nan)],
    ids=["reflection", "scaling", "nan"],
)
def test_transform_rejects_what_is_not_a_rotation(R):
    with pytest.raises(GeometryError, match="rotation"):
        CUBE.transformed(R, np.zeros(3))


def test_cutting_a_cube_through_its_centre_halves_it_and_caps_the_cut():
    # The plane passes clear of the +y face (x + 2y - z/2 > 0 all over it): that face goes,
    # the cap on the plane comes last.
    half = CUBE.clipped_by_halfspace([1.0, 2.0, -0.5], 0.0)
    assert half.volume == pytest.approx(EDGE**3 / 2, rel=1e-12)
    assert len(half.faces) == 6
    assert not np.any(np.all(np.isclose(half.normals, [0.0, 1.0, 0.0]), axis=1))
    np.testing.assert_allclose(
        half.normals[-1], np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    )


def test_cutting_a_cube_corner_leaves_the_corner_tetrahedron():
    leg = 0.03
    h = EDGE / 2
    corner = CUBE.clipped_by_halfspace([-1.0, -1.0, -1.0], -(3 * h - leg))
    assert corner.volume == pytest.approx(leg**3 / 6, rel=1e-12)
    assert len(corner.vertices) == 4


def test_cut_keeps_a_solid_inside_the_halfspace_and_empties_one_outside_or_touching():
    assert CUBE.clipped_by_halfspace([0, 0, 1.0], 1.0).volume == pytest.approx(EDGE**3, rel=1e-12)
    assert CUBE.clipped_by_halfspace([0, 0, 1.0], -1.0) is None
    assert CUBE.clipped_by_halfspace([0, 0, 1.0], -EDGE / 2) is None


# --- overlap with the ground --------------------------------------------------------------


@pytest.mark.parametrize("depth", DEPTHS)
@pytest.mark.parametrize("kind", ["face", "edge", "corner"])
def test_ground_elements_sum_to_the_overlap_volume(kind, depth):
    rng = np.random.default_rng(DEPTHS.index(depth))
    P = pressed_into_ground(contact_rotation(kind, rng), depth)
    el = ground_contact_elements(P)
    lowest = P.vertices[np.argmin(P.vertices[:, 2])]
    expected = reference_volume([planes(P), GROUND], lowest, depth)
    assert el.volume == pytest.approx(expected, rel=VOLUME_RTOL)


def test_ground_elements_sum_to_the_overlap_volume_for_random_poses():
    rng = np.random.default_rng(20260101)
    for _ in range(60):
        depth = 10 ** rng.uniform(-6, -2)
        P = pressed_into_ground(Rotation.random(random_state=rng).as_matrix(), depth)
        lowest = P.vertices[np.argmin(P.vertices[:, 2])]
        assert ground_contact_elements(P).volume == pytest.approx(
            reference_volume([planes(P), GROUND], lowest, depth), rel=VOLUME_RTOL
        )


@pytest.mark.parametrize("tilt, depth", [(1e-3, 1e-3), (1e-3, 1e-2), (1e-5, 1e-4)])
def test_nearly_flat_cube_pressed_past_its_tilt_counts_the_dipping_side_face(tilt, depth):
    # Depth > EDGE * tilt: an up-facing side face reaches below z = 0 and bounds the columns.
    P = pressed_into_ground(Rotation.from_rotvec([tilt, 0.0, 0.0]).as_matrix(), depth)
    expected = reference_volume([planes(P), GROUND], P.vertices[np.argmin(P.vertices[:, 2])], depth)
    assert ground_contact_elements(P).volume == pytest.approx(expected, rel=VOLUME_RTOL)
    el = ground_contact_elements(P)
    # Some columns end on the side face, below the ground: their centre is not at -u/2.
    assert np.abs(el.centers[:, 2] + el.depth / 2).max() > 0.1 * depth


def test_flat_cube_gives_one_element_of_the_face_area_at_the_depth():
    depth = 2e-3
    el = ground_contact_elements(CUBE.transformed(np.eye(3), [0.1, -0.3, EDGE / 2 - depth]))
    assert len(el) == 1
    assert el.area[0] == pytest.approx(EDGE**2, rel=1e-12)
    assert el.depth[0] == pytest.approx(depth, rel=1e-9)
    np.testing.assert_allclose(el.centers[0], [0.1, -0.3, -depth / 2], atol=1e-12)
    np.testing.assert_array_equal(el.normals, [[0.0, 0.0, 1.0]])


def test_ground_elements_push_up_and_lie_in_the_overlap():
    rng = np.random.default_rng(7)
    for _ in range(20):
        P = pressed_into_ground(Rotation.random(random_state=rng).as_matrix(), 5e-3)
        el = ground_contact_elements(P, body_id=4)
        np.testing.assert_array_equal(el.normals, np.tile([0.0, 0.0, 1.0], (len(el), 1)))
        assert np.all(el.area > 0) and np.all(el.depth > 0)
        assert np.all(el.centers[:, 2] < 0) and np.all(el.centers[:, 2] > -5e-3)
        assert np.all(P.vertices @ P.normals.T - P.offsets <= 1e-12)
        assert np.all(el.centers @ P.normals.T - P.offsets <= 1e-12)
        np.testing.assert_array_equal(el.body_id, 4)


def test_buried_cube_counts_its_whole_volume():
    el = ground_contact_elements(
        CUBE.transformed(Rotation.from_euler("xyz", [0.1, 0.2, 0.3]).as_matrix(), [0, 0, -1.0])
    )
    assert el.volume == pytest.approx(EDGE**3, rel=1e-12)


def test_cube_above_or_touching_the_ground_has_no_elements():
    assert len(ground_contact_elements(CUBE.transformed(np.eye(3), [0, 0, 0.2]))) == 0
    assert len(ground_contact_elements(CUBE.transformed(np.eye(3), [0, 0, EDGE / 2]))) == 0


# --- overlap with a rock ------------------------------------------------------------------

ROCKS = {
    "icosahedron": ConvexPolyhedron.icosahedron(0.10),
    "cube": ConvexPolyhedron.cube(0.06),
    "geodesic": ConvexPolyhedron.geodesic_sphere(0.08, 2),
}


def pressed_onto_rock(rock, R, depth, rng):
    """Rock at a random attitude at the origin; the cube at R pressed ``depth`` into the
    rock's top vertex with its lowest feature (the centre of a level face, the midpoint of a
    level edge, or the lowest corner), so the overlap is the rock's tip under that feature."""
    rock = rock.transformed(Rotation.random(random_state=rng).as_matrix(), np.zeros(3))
    top = rock.vertices[np.argmax(rock.vertices[:, 2])]
    body = CUBE.vertices @ R.T
    feature = body[body[:, 2] <= body[:, 2].min() + 1e-9].mean(axis=0)
    return CUBE.transformed(R, top - feature - [0.0, 0.0, depth]), rock, top


@pytest.mark.parametrize("depth", DEPTHS)
@pytest.mark.parametrize("kind", ["face", "edge", "corner"])
@pytest.mark.parametrize("rock_name", ["icosahedron", "cube"])
def test_rock_elements_sum_to_the_overlap_volume(rock_name, kind, depth):
    rng = np.random.default_rng(1000 + DEPTHS.index(depth))
    P, rock, top = pressed_onto_rock(ROCKS[rock_name], contact_rotation(kind, rng), depth, rng)
    el = polyhedron_contact_elements(P, rock, 7)
    expected = reference_volume([planes(P), planes(rock)], top, depth)
    assert el.volume == pytest.approx(expected, rel=VOLUME_RTOL)
    np.testing.assert_array_equal(el.body_id, 7)


@pytest.mark.parametrize("rock_name", list(ROCKS))
def test_rock_elements_sum_to_the_overlap_volume_for_random_poses(rock_name):
    rng = np.random.default_rng(99)
    for _ in range(25):
        depth = 10 ** rng.uniform(-6, -2)
        P, rock, top = pressed_onto_rock(
            ROCKS[rock_name], Rotation.random(random_state=rng).as_matrix(), depth, rng
        )
        expected = reference_volume([planes(P), planes(rock)], top, depth)
        assert polyhedron_contact_elements(P, rock, 1).volume == pytest.approx(
            expected, rel=VOLUME_RTOL
        )


def test_rover_face_on_a_level_rock_face_pushes_straight_up():
    rock = ConvexPolyhedron.cube(0.06)
    depth = 1e-3
    P = CUBE.transformed(
        Rotation.from_euler("z", 0.3).as_matrix(), [0.004, 0.002, 0.03 + EDGE / 2 - depth]
    )
    el = polyhedron_contact_elements(P, rock, 2)
    assert el.volume == pytest.approx(0.06**2 * depth, rel=1e-12)
    np.testing.assert_allclose(el.normals, np.tile([0.0, 0.0, 1.0], (len(el), 1)), atol=1e-12)


def test_rock_contact_normal_points_from_the_rock_into_the_rover():
    rng = np.random.default_rng(5)
    for _ in range(20):
        P, rock, _ = pressed_onto_rock(
            ROCKS["icosahedron"], Rotation.random(random_state=rng).as_matrix(), 3e-3, rng
        )
        el = polyhedron_contact_elements(P, rock, 1)
        assert len(el) > 0
        np.testing.assert_allclose(np.linalg.norm(el.normals, axis=1), 1.0, atol=1e-12)
        assert np.all(el.normals @ (P.centroid - rock.centroid) > 0)
        assert np.all(el.area > 0) and np.all(el.depth >= 0)


def test_rock_swallowed_by_the_rover_counts_its_whole_volume_and_pushes_rover_away():
    rock = ConvexPolyhedron.icosahedron(0.03).transformed(
        Rotation.from_euler("xy", [0.2, 0.5]).as_matrix(), [0.0, 0.0, 0.0]
    )
    P = CUBE.transformed(np.eye(3), [0.01, 0.0, 0.05])
    el = polyhedron_contact_elements(P, rock, 1)
    assert el.volume == pytest.approx(rock.volume, rel=1e-12)
    np.testing.assert_allclose(
        el.normals[0],
        (P.centroid - rock.centroid) / np.linalg.norm(P.centroid - rock.centroid),
        atol=1e-12,
    )


def test_separated_or_touching_rock_has_no_elements():
    rock = ConvexPolyhedron.cube(0.06)
    assert len(polyhedron_contact_elements(CUBE.transformed(np.eye(3), [0, 0, 0.5]), rock, 1)) == 0
    assert (
        len(
            polyhedron_contact_elements(
                CUBE.transformed(np.eye(3), [0, 0, 0.03 + EDGE / 2]), rock, 1
            )
        )
        == 0
    )
    # Bounding boxes overlap, but a rotated cube's corner misses the rock.
    tilted = CUBE.transformed(Rotation.from_euler("xy", [0.6, 0.5]).as_matrix(), [0.13, 0.13, 0.15])
    assert len(polyhedron_contact_elements(tilted, rock, 1)) == 0


def test_elements_of_several_bodies_concatenate():
    P = pressed_into_ground(np.eye(3), 1e-3)
    a = ground_contact_elements(P, body_id=-1)
    b = ContactElements.concatenate([a, ContactElements.empty(), a])
    assert len(b) == 2 * len(a)
    assert b.volume == pytest.approx(2 * a.volume)
    assert len(ContactElements.concatenate([])) == 0
