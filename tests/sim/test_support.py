"""What holds a resting rover up (sim/support.py): a face on flat ground, the cube on one edge
and on one corner of the ground plane, a slightly tilted face either side of the edge/face
boundary, and real rests of the paper study on rocks."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hop_sim import config, scenario
from hop_sim.model.attitude import rotation_matrix
from hop_sim.sim.support import LONG_OVER_DEPTH, describe_support, label

SINK_M = 1e-4  # how far the lowest feature of a posed cube is sunk into the ground


@pytest.fixture(scope="module")
def flat():
    return scenario.build(config.load())


def posed(sim, rotation: Rotation, sink_m: float = SINK_M) -> np.ndarray:
    """The rover turned by ``rotation`` and lowered until its lowest vertex is ``sink_m`` deep."""
    state = np.zeros(13)
    state[6:10] = rotation.as_quat()
    state[2] = -(sim.model.hull_vertices @ rotation.as_matrix().T)[:, 2].min() - sink_m
    return state


def test_resting_on_flat_ground_is_one_face_on_the_ground_untilted(flat):
    sim = flat.simulation
    state = flat.start_state()
    support = describe_support(sim, state)
    assert (support.rocks, support.ground, support.bodies, support.kinds) == (0, True, (-1,), ("face",))
    assert support.kind == "1F" and support.kind_of(-1) == "face"
    assert support.tilt_deg == pytest.approx(0.0, abs=1e-9)
    # The bottom face sinks mg / (c_l A) (the weight carried by the springs), to 1e-9 relative.
    sink = 0.1 - state[2]
    assert support.depth_m == pytest.approx(sink, rel=1e-9)
    assert support.extents_m[0] == pytest.approx((0.2, 0.2), rel=1e-9)


def test_the_cube_on_one_edge_of_the_ground_is_an_edge_tilted_45_deg(flat):
    sim = flat.simulation
    support = describe_support(sim, posed(sim, Rotation.from_euler("x", 45, degrees=True)))
    assert (support.rocks, support.ground, support.kinds, support.kind) == (0, True, ("edge",), "1E")
    assert support.tilt_deg == pytest.approx(45.0, abs=1e-9)
    assert support.depth_m == pytest.approx(SINK_M, rel=1e-9)
    # The patch: the whole 0.2 m edge long, 2 x the depth wide (the faces meet the ground at 45 deg).
    assert support.extents_m[0] == pytest.approx((0.2, 2 * SINK_M), rel=1e-9)


def test_the_cube_on_one_corner_of_the_ground_is_a_vertex(flat):
    sim = flat.simulation
    # The body diagonal (1, 1, 1) turned to point straight down.
    corner = Rotation.align_vectors([[0.0, 0.0, -1.0]], [np.ones(3) / math.sqrt(3.0)])[0]
    support = describe_support(sim, posed(sim, corner))
    assert (support.rocks, support.ground, support.kinds, support.kind) == (0, True, ("vertex",), "1V")
    # Every body axis then makes arccos(1/sqrt(3)) = 54.74 deg with the vertical.
    assert support.tilt_deg == pytest.approx(math.degrees(math.acos(1.0 / math.sqrt(3.0))), abs=1e-9)
    assert support.depth_m == pytest.approx(SINK_M, rel=1e-9)
    # The patch: the corner's cross-section at the ground, an equilateral triangle of side
    # sqrt(6) d (the three edges meet the ground at arcsin(1/sqrt(3)) = 35.3 deg).
    long_m, short_m = support.extents_m[0]
    assert long_m == pytest.approx(math.sqrt(6.0) * SINK_M, rel=1e-9)
    assert short_m == pytest.approx(math.sqrt(6.0) * SINK_M * math.sqrt(3.0) / 2.0, rel=1e-9)


@pytest.mark.parametrize("tilt_deg, kind", [(0.01, "face"), (0.3, "face"), (1.0, "edge"), (10.0, "edge")])
def test_a_face_tilted_about_its_edge_is_a_face_while_its_sunk_strip_is_wider_than_100_depths(flat, tilt_deg,
                                                                                              kind):
    # The lowest edge sunk d = SINK_M deep, the face tilted by t: the strip below the ground is
    # d / tan(t) wide on the face and d tan(t) on the side wall, d / (sin t cos t) in all (all of
    # the 0.2 m face below t = 0.029 deg, to 1e-7 of the side walls), and long above
    # LONG_OVER_DEPTH d = 10 mm, i.e. below t = 0.57 deg.
    sim = flat.simulation
    support = describe_support(sim, posed(sim, Rotation.from_euler("x", tilt_deg, degrees=True)))
    assert support.kinds == (kind,) and support.tilt_deg == pytest.approx(tilt_deg, abs=1e-9)
    t = math.radians(tilt_deg)
    width = min(0.2 * math.cos(t), SINK_M / (math.sin(t) * math.cos(t)))
    assert support.extents_m[0][1] == pytest.approx(width, rel=1e-6)
    assert (width > LONG_OVER_DEPTH * support.depth_m) == (kind == "face")


def test_label_counts_contacts_by_kind_faces_first():
    assert label(("vertex", "edge", "vertex")) == "1E+2V"
    assert label(("vertex", "face")) == "1F+1V"
    assert label(()) == "none"


@pytest.fixture(scope="module")
def paper_rocks():
    # The paper study's terrain with the largest rocks (config/studies/paper.yaml, monte_carlo).
    return scenario.build(config.load(overrides=["terrain.preset=rocks_11_12cm", "contact.friction_mu=0.75"]))


def _independent(sim, state):
    """The touched bodies from the contact elements, and the tilt from the rotation matrix."""
    elements = sim.contact_state(state)[0]
    up_cosine = np.abs(rotation_matrix(state[6:10])[2, :]).max()
    return sorted(set(elements.body_id.tolist())), math.degrees(math.acos(min(1.0, up_cosine)))


def test_a_real_rest_on_three_rocks_is_three_point_contacts(paper_rocks):
    # Start 578 of the paper study: held by three rock corners pressed into the rover's faces.
    sim = paper_rocks.simulation
    state = paper_rocks.rest_at(-0.32482265921112147, -0.550221787107761, 0.0)
    support = describe_support(sim, state)
    bodies, tilt = _independent(sim, state)
    assert list(support.bodies) == bodies and support.rocks == 3 and not support.ground
    assert support.kinds == ("vertex",) * 3 and support.kind == "3V"
    assert support.tilt_deg == pytest.approx(tilt, abs=1e-6)
    # Corner patches: at most a few mm across, under 100 depths; rest depths are tenths of mm.
    for (long_m, _), depth_m in zip(support.extents_m, support.depths_m):
        assert 0.0 < depth_m < 1e-3 and long_m < min(5e-3, LONG_OVER_DEPTH * depth_m)
    assert support.depth_m == max(support.depths_m)


def test_a_real_rest_tipped_onto_the_ground_is_an_edge_on_the_ground_and_a_rock_corner(paper_rocks):
    # Start 583 of the paper study: the rover leans on one rock with an edge on the ground.
    sim = paper_rocks.simulation
    state = paper_rocks.rest_at(-0.07126319690604477, -0.6628946333512351, 0.0)
    support = describe_support(sim, state)
    bodies, tilt = _independent(sim, state)
    assert list(support.bodies) == bodies and support.rocks == 1 and support.ground
    assert support.kind_of(-1) == "edge" and support.kind == "1E+1V"
    # The whole 0.2 m edge lies on the ground, at a depth 1e4 times smaller.
    assert support.extents_m[0][0] == pytest.approx(0.2, rel=1e-6)
    assert support.extents_m[0][0] > 1e3 * support.depths_m[0]
    assert support.tilt_deg == pytest.approx(tilt, abs=1e-6) and 10.0 < support.tilt_deg < 45.0
