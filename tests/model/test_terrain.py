"""Rock fields of the paper's §2.1 (eqs. 15-19): sizes, counts, seeds, contact, gap, placing."""

import json
import math

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection
from scipy.spatial.transform import Rotation
from scipy.stats import kstest

from hop_sim import cli, config, scenario
from hop_sim.errors import ConfigError
from hop_sim.model.attitude import rotation_matrix
from hop_sim.model.contact import ContactParams, contact_wrench
from hop_sim.model.geometry import ConvexPolyhedron, ground_contact_elements, polyhedron_contact_elements
from hop_sim.model.mesh import export_terrain_mesh, terrain_mesh
from hop_sim.model.rockfield import PRESETS, SHAPES, SPHERE_SUBDIVISIONS, RockFieldSpec, rock_sizes
from hop_sim.model.terrain import GROUND_ID, FlatTerrain, make_terrain

CUBE = ConvexPolyhedron.cube(0.2)
ROCK_PRESETS = [name for name, bin_m in PRESETS.items() if bin_m is not None]


@pytest.fixture(scope="module")
def fine():
    return make_terrain("rocks_1_2cm", seed=0)


@pytest.fixture(scope="module")
def coarse():
    return make_terrain("rocks_3_4cm", seed=1)


def truncated_power_cdf(d_min, d_max, alpha):
    """Eq. 15 renormalised to [d_min, d_max]."""
    return lambda d: (1.0 - (d_min / d) ** alpha) / (1.0 - (d_min / d_max) ** alpha)


def rock_polyhedron(terrain, k):
    """Rock k whole (not cut), rebuilt from the public per-rock arrays."""
    d = terrain.diameters_m[k]
    make = {
        "sphere": lambda: ConvexPolyhedron.geodesic_sphere(d, SPHERE_SUBDIVISIONS),
        "tetrahedron": lambda: ConvexPolyhedron.tetrahedron(d),
        "cube": lambda: ConvexPolyhedron.cube(d / math.sqrt(3.0)),
        "octahedron": lambda: ConvexPolyhedron.octahedron(d),
        "dodecahedron": lambda: ConvexPolyhedron.dodecahedron(d),
        "icosahedron": lambda: ConvexPolyhedron.icosahedron(d),
    }[SHAPES[terrain.kinds[k]]]
    return make().vertices @ terrain.rotations[k].T + terrain.centers_m[k]


ABOVE_GROUND = [0.0, 0.0, -1.0, 0.0]  # -z <= 0
BELOW_GROUND = [0.0, 0.0, 1.0, 0.0]


def intersection_volume(*vertex_sets, side=ABOVE_GROUND):
    """Volume of the intersection of the convex hulls of ``vertex_sets`` and one side of the
    ground plane, by scipy's half-space intersection: independent of geometry.py and terrain.py."""
    halfspaces = np.vstack([ConvexHull(v).equations for v in vertex_sets] + [[side]])
    # Chebyshev centre: the point deepest inside all half-spaces, and how deep.
    norms = np.linalg.norm(halfspaces[:, :3], axis=1)
    res = linprog([0, 0, 0, -1], A_ub=np.column_stack([halfspaces[:, :3], norms]), b_ub=-halfspaces[:, 3],
                  bounds=[(None, None)] * 3 + [(0, None)])
    if res.status != 0 or res.x[3] < 1e-9:
        return 0.0
    return ConvexHull(HalfspaceIntersection(halfspaces, res.x[:3]).intersections).volume


def placed_cube(x, y, bottom_z, R=np.eye(3)):
    low = (CUBE.vertices @ R.T)[:, 2].min()
    return CUBE.transformed(R, np.array([x, y, bottom_z - low]))


def overlap_volume_brute_force(terrain, hull):
    """rover ∩ ground plus rover ∩ every cut rock, over all rocks near the hull (no index)."""
    reach = np.linalg.norm(hull.vertices[:, :2] - hull.vertices[:, :2].mean(axis=0), axis=1).max() + terrain.spec.d_max_m
    near = np.flatnonzero(np.linalg.norm(terrain.centers_m[:, :2] - hull.vertices[:, :2].mean(axis=0), axis=1) < reach)
    return ground_contact_elements(hull, GROUND_ID).volume + sum(
        polyhedron_contact_elements(hull, terrain.rock(int(k)), int(k)).volume for k in near)


# --- sizes and counts (eqs. 15-19) ------------------------------------------------------------

@pytest.mark.parametrize("alpha", [1.0, 2.5])
def test_rock_sizes_pass_ks_test_against_the_truncated_power_law(alpha):
    d = rock_sizes(np.random.default_rng(2024), 100_000, 0.01, 0.02, alpha)
    assert kstest(d, truncated_power_cdf(0.01, 0.02, alpha)).pvalue > 0.01


def test_rock_sizes_lie_in_the_bin():
    d = rock_sizes(np.random.default_rng(5), 100_000, 0.03, 0.04, 1.0)
    assert d.min() >= 0.03 and d.max() <= 0.04
    # With alpha = 1 the median is the harmonic middle 2 d_min d_max / (d_min + d_max).
    assert np.median(d) == pytest.approx(2 * 0.03 * 0.04 / 0.07, rel=2e-3)


@pytest.mark.parametrize("preset, count", [
    ("rocks_1_2cm", 17778), ("rocks_3_4cm", 3265), ("rocks_5_6cm", 1322),
    ("rocks_7_8cm", 711), ("rocks_9_10cm", 443), ("rocks_11_12cm", 302)])
def test_rock_count_is_4_over_middle_size_squared(preset, count):
    d_min, d_max = PRESETS[preset]
    assert count == round(4.0 / ((d_min + d_max) / 2) ** 2)
    terrain = make_terrain(preset, seed=3)
    assert terrain.rock_count == len(terrain.diameters_m) == count
    assert terrain.diameters_m.min() >= d_min and terrain.diameters_m.max() <= d_max
    assert np.abs(terrain.centers_m[:, :2]).max() <= 1.0


def test_rock_count_scales_with_the_plane_area():
    assert RockFieldSpec(0.01, 0.02, size_m=4.0).count == round(16.0 / 0.015**2)
    assert RockFieldSpec(0.01, 0.02, size_m=2.0 * math.sqrt(10.0)).count == pytest.approx(177778, abs=1)


def test_shapes_are_drawn_uniformly_and_rocks_sit_a_quarter_of_their_height_deep(fine):
    counts = np.bincount(fine.kinds, minlength=len(SHAPES))
    expected = fine.rock_count / len(SHAPES)
    # Multinomial counts: 4 standard deviations.
    assert np.all(np.abs(counts - expected) < 4 * math.sqrt(expected))
    for k in range(0, fine.rock_count, 997):
        z = rock_polyhedron(fine, k)[:, 2]
        assert z.min() == pytest.approx(-0.25 * (z.max() - z.min()), abs=1e-15)
        assert fine.tops_m[k] == pytest.approx(z.max(), abs=1e-15)


def test_same_seed_gives_bitwise_the_same_terrain_and_another_seed_another():
    a, b, c = (make_terrain("rocks_5_6cm", seed=s) for s in (7, 7, 8))
    for name in ("kinds", "diameters_m", "rotations", "centers_m", "tops_m"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes()
    assert terrain_mesh(a).vertices.tobytes() == terrain_mesh(b).vertices.tobytes()
    assert not np.array_equal(a.diameters_m, c.diameters_m)
    assert not np.array_equal(a.centers_m, c.centers_m)


# --- contact ----------------------------------------------------------------------------------

def test_spring_force_on_more_than_50_rocks_is_cl_times_the_overlap_volume(fine):
    hull = placed_cube(0.3, -0.4, 0.004, Rotation.from_rotvec([0.04, -0.03, 0.5]).as_matrix())
    elements = fine.elements(hull)
    on_rocks = elements.body_id >= 0
    touched = set(elements.body_id[on_rocks].tolist())
    assert len(touched) > 50 and not np.any(elements.body_id == GROUND_ID)
    c_l = ContactParams().c_l
    spring = c_l * float(elements.area[on_rocks] @ elements.depth[on_rocks])
    near = np.flatnonzero(np.linalg.norm(fine.centers_m[:, :2] - [0.3, -0.4], axis=1) < 0.16)
    volumes = {int(k): intersection_volume(hull.vertices, rock_polyhedron(fine, k)) for k in near}
    assert {k for k, v in volumes.items() if v > 0} == touched
    assert spring == pytest.approx(c_l * sum(volumes.values()), rel=1e-6)


def test_rover_in_ground_and_rocks_counts_each_volume_once(coarse):
    hull = placed_cube(-0.2, 0.5, -0.002, Rotation.from_rotvec([0.1, 0.05, 0.0]).as_matrix())
    elements = coarse.elements(hull)
    ground = elements.body_id == GROUND_ID
    assert elements.area[ground] @ elements.depth[ground] == pytest.approx(
        intersection_volume(hull.vertices, side=BELOW_GROUND), rel=1e-9)
    near = np.flatnonzero(np.linalg.norm(coarse.centers_m[:, :2] - [-0.2, 0.5], axis=1) < 0.2)
    rocks = sum(intersection_volume(hull.vertices, rock_polyhedron(coarse, k)) for k in near)
    assert elements.area[~ground] @ elements.depth[~ground] == pytest.approx(rocks, rel=1e-6)
    assert rocks > 0


def random_poses(terrain, rng, count, depth_m):
    """Random orientations over random spots, lowered to first contact (bisection on whether
    any contact element exists), then moved by ``depth_m`` along z (down for > 0)."""
    for _ in range(count):
        R = Rotation.random(rng=rng).as_matrix()
        x, y = rng.uniform(-0.7, 0.7, 2)
        hi = terrain.top_height_near(x, y, 0.18) + 0.001
        lo = -0.01
        while hi - lo > 1e-10:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if len(terrain.elements(placed_cube(x, y, mid, R))) else (lo, mid)
        yield placed_cube(x, y, hi - depth_m, R)


def test_wrench_is_the_contact_wrench_of_the_elements_whatever_order_rocks_were_built_in():
    # Two copies of the 1-2 cm terrain, asked about the same 30 moving states in opposite
    # orders, so that each packs the rocks it touches in another order and grows its store
    # at other times: the integrator's one-call wrench must not depend on that, and must be
    # eqs. 8-14 over the elements the same terrain reports.
    rng = np.random.default_rng(8)
    params = ContactParams(friction_mu=0.6)
    terrain = make_terrain("rocks_1_2cm", seed=0)
    states = []
    for hull in random_poses(terrain, rng, 30, 2e-4):
        state = np.zeros(13)
        state[0:3] = hull.vertices.mean(axis=0)
        rot = Rotation.align_vectors(hull.vertices - state[0:3], CUBE.vertices)[0]
        state[6:10] = rot.as_quat()
        state[3:6] = rng.normal(0.0, 1e-3, 3)
        state[10:13] = rng.normal(0.0, 1e-2, 3)
        states.append(state)
    forward = [make_terrain("rocks_1_2cm", seed=0).wrench(CUBE, s, params) for s in states]
    other = make_terrain("rocks_1_2cm", seed=0)
    backward = [other.wrench(CUBE, s, params) for s in reversed(states)][::-1]
    for (f, m), (fb, mb) in zip(forward, backward):
        assert np.array_equal(f, fb) and np.array_equal(m, mb)
    assert other._pack_fill[0] > 64  # grown past its first capacity
    for s, (f, m) in zip(states, backward):
        rot = rotation_matrix(s[6:10])
        reference = contact_wrench(other.elements(CUBE.transformed(rot, s[0:3])), s[3:6], rot @ s[10:13], s[0:3],
                                   params)
        # The same placement and elements, summed in the same order; the two compiled copies of
        # eqs. 8-14 fuse multiply-adds differently (measured up to 1e-12 of the summed normal
        # load), where one rock more or less would change the sum by percents.
        scale = float(reference.normal_force.sum())
        assert scale > 0.0
        assert np.abs(f - reference.force).max() <= 1e-10 * scale
        assert np.abs(m - reference.moment).max() <= 1e-10 * scale * 0.2


@pytest.mark.parametrize("depth_m", [1e-6, -1e-6, 3e-4])
def test_gap_is_negative_exactly_when_the_rover_overlaps_the_terrain(coarse, depth_m):
    rng = np.random.default_rng(11)
    overlaps = []
    for hull in random_poses(coarse, rng, 40, depth_m):
        overlaps.append(overlap_volume_brute_force(coarse, hull) > 0.0)
        assert (coarse.gap(hull.vertices) < 0.0) == overlaps[-1]
        assert (len(coarse.elements(hull)) > 0) == overlaps[-1]
    assert all(overlaps) if depth_m > 0 else not any(overlaps)


def test_the_gap_does_not_depend_on_the_pose_the_terrain_first_saw_the_rover_at():
    """The rover's hull topology is found at the first pose the terrain sees and reused: it is
    the same whatever that pose (faces, edges and fans in the rover's own vertex numbering), so
    two terrains that met the rover at different poses give every gap to the bit (a rest
    prediction once differed by 2e-5 m between the node and a worker process for this)."""
    from hop_sim.model.rockpack import HullTopology

    rng = np.random.default_rng(5)
    first, second, *poses = [placed_cube(*rng.uniform(-0.5, 0.5, 2), 0.02, Rotation.random(rng=rng).as_matrix())
                             for _ in range(12)]
    a, b = HullTopology.of(first.vertices), HullTopology.of(second.vertices)
    for name in ("faces", "edges", "fans"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    one, other = make_terrain("rocks_11_12cm", seed=0), make_terrain("rocks_11_12cm", seed=0)
    one.gap(first.vertices)
    other.gap(second.vertices)
    gaps = [(one.gap(p.vertices), other.gap(p.vertices)) for p in poses]
    assert all(g == h for g, h in gaps) and len({g for g, _ in gaps}) == len(poses)


def test_gap_is_lipschitz_along_a_path_through_contact(coarse):
    # The separating-axis value moves by at most the translation plus (lever arm) x rotation.
    rng = np.random.default_rng(3)
    hull = next(random_poses(coarse, rng, 1, 0.0))
    steps = 2000
    down, turn = 2e-6, 2e-6  # per step: m along -z, rad about a fixed axis
    axis = Rotation.from_rotvec([0.3, -0.2, 0.9])
    centre = hull.vertices.mean(axis=0)
    gaps = []
    for i in range(steps):
        R = Rotation.from_rotvec(axis.as_rotvec() / np.linalg.norm(axis.as_rotvec()) * turn * i).as_matrix()
        shift = np.array([0.0, 0.0, 1e-3 - down * i])
        gaps.append(coarse.gap((hull.vertices - centre) @ R.T + centre + shift))
    gaps = np.array(gaps)
    assert gaps[0] > 0 > gaps[-1]
    assert np.abs(np.diff(gaps)).max() <= down + 0.5 * turn + 1e-15


def test_gap_is_the_lowest_vertex_height_far_from_rocks_and_capped_above_them(coarse):
    hull = placed_cube(0.0, 0.0, 0.5)
    assert coarse.gap(hull.vertices) == pytest.approx(0.5 * 0.03)  # the cap, d_min / 2
    assert FlatTerrain().gap(hull.vertices) == pytest.approx(0.5)


def test_surface_height_is_the_top_of_the_highest_rock_there(coarse):
    rng = np.random.default_rng(4)
    for k in rng.choice(coarse.rock_count, 20, replace=False):
        pts = coarse.rock(int(k)).vertices
        top = pts[np.argmax(pts[:, 2])]
        assert coarse.surface_height(top[0], top[1]) >= top[2] - 1e-12
    needle = np.array([[0.0, 0.0, 0.0], [1e-10, 0.0, 0.0], [0.0, 1e-10, 0.0], [0.0, 0.0, 1e-3]])
    for x, y in rng.uniform(-0.9, 0.9, (200, 2)):
        h = coarse.surface_height(x, y)
        # A thin vertical needle standing just above that height touches nothing; pushed just
        # below it, it enters a rock (or the ground).
        assert coarse.gap(needle + [x, y, h + 1e-7]) > 0.0
        assert coarse.gap(needle + [x, y, h - 1e-7]) < 0.0
        assert 0.0 <= h <= coarse.top_height_near(x, y, 0.0)


def test_top_height_near_bounds_every_rock_within_the_radius(coarse):
    rng = np.random.default_rng(6)
    for x, y, r in np.column_stack([rng.uniform(-1, 1, (50, 2)), rng.uniform(0.0, 0.3, 50)]):
        within = np.hypot(*(coarse.centers_m[:, :2] - [x, y]).T) < r
        assert coarse.top_height_near(x, y, r) >= coarse.tops_m[within].max(initial=0.0)


# --- placing the rover ------------------------------------------------------------------------







def test_gap_of_a_rover_deep_below_the_ground_is_negative():
    # A flight search samples poses far past touchdown; the gap must still answer there.
    terrain = make_terrain("rocks_11_12cm", seed=0)
    vertices = ConvexPolyhedron.cube(0.2).vertices + [0.3, -0.2, -0.25]
    assert terrain.gap(vertices) == pytest.approx(-0.35)




def test_contact_points_of_a_tilted_cube_on_the_ground_are_its_footprint():
    cube = ConvexPolyhedron.cube(0.2)
    # Resting on an edge along y, pressed 1 mm in: the footprint is a 0.2 m long strip.
    tilted = cube.transformed(Rotation.from_rotvec([0.0, 0.3, 0.0]).as_matrix(), [0.0, 0.0, 0.0])
    low = tilted.vertices[:, 2].min()
    pressed = cube.transformed(Rotation.from_rotvec([0.0, 0.3, 0.0]).as_matrix(), [0.0, 0.0, -low - 1e-3])
    pts = FlatTerrain().contact_points(pressed)
    assert np.all(pts[:, 2] <= 1e-15)
    assert np.ptp(pts[:, 1]) == pytest.approx(0.2)
    assert len(pts) == 6  # two cube vertices below ground and four edge crossings






# --- meshes -----------------------------------------------------------------------------------

def test_mesh_is_the_ground_square_and_the_rocks_above_it(tmp_path):
    terrain = make_terrain("rocks_11_12cm", seed=2)
    mesh = terrain_mesh(terrain)
    assert mesh.vertices[:, 2].min() >= -1e-15
    assert mesh.vertices[:, 2].max() == pytest.approx(terrain.tops_m.max(), abs=1e-12)
    # Every rock's surface above z = 0, and the square ground plane's two triangles.
    ground = np.abs(mesh.triangles[..., 2]).max(axis=1) == 0.0
    assert mesh.area_faces[ground].sum() >= 4.0 - 1e-9
    for suffix in ("stl", "obj", "glb"):
        path = tmp_path / f"terrain.{suffix}"
        export_terrain_mesh(terrain, path)
        import trimesh

        loaded = trimesh.load(path, force="mesh")
        assert len(loaded.faces) == len(mesh.faces)
    with pytest.raises(ValueError, match="unsupported mesh format"):
        export_terrain_mesh(terrain, tmp_path / "terrain.ply")


# --- bad input --------------------------------------------------------------------------------

@pytest.mark.parametrize("overrides, key", [
    (["terrain.preset=rocks_2cm"], "terrain.preset"),
    (["terrain.preset=rocks_1_2cm", "terrain.d_min_m=0.03"], "terrain.d_min_m"),
    (["terrain.preset=rocks_1_2cm", "terrain.d_max_m=-0.01"], "terrain.d_max_m"),
    (["terrain.preset=rocks_1_2cm", "terrain.size_m=0"], "terrain.size_m"),
    (["terrain.preset=rocks_1_2cm", "terrain.alpha=-1"], "terrain.alpha"),
    (["terrain.preset=rocks_1_2cm", "terrain.embed_fraction=1"], "terrain.embed_fraction"),
    (["terrain.preset=rocks_1_2cm", "terrain.shapes=cube,pebble"], "terrain.shapes"),
    (["terrain.preset=rocks_1_2cm", "terrain.seed=-3"], "terrain.seed"),
    (["start.placement=dropped"], "start.placement"),
    (["start.placement=placed", "start.clearance_m=-0.001"], "start.clearance_m"),
    (["start.clearance_m=0.002"], "start.clearance_m"),
])
def test_bad_terrain_config_is_a_one_line_error_naming_the_key(overrides, key):
    with pytest.raises(ConfigError) as err:
        scenario.build(config.load(overrides=overrides))
    assert str(err.value).startswith(key) and "\n" not in str(err.value)


def test_unknown_preset_error_lists_the_presets():
    with pytest.raises(ValueError) as err:
        make_terrain("boulders", 0)
    assert all(name in str(err.value) for name in PRESETS)


def test_hop_terrain_prints_counts_and_exports_and_exits_2_on_bad_input(capsys, tmp_path):
    out = tmp_path / "t.glb"
    assert cli.main(["terrain", "--preset", "rocks_9_10cm", "--seed", "4", "--export", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["rock_count"] == 443 and sum(summary["shapes"].values()) == 443
    assert 0.09 <= summary["d_min_m"] <= summary["d_median_m"] <= summary["d_max_m"] <= 0.10
    assert out.stat().st_size > 0 and summary["export"]["triangles"] > 443 * 4
    assert cli.main(["terrain", "--preset", "rocks_9_10cm", "--set", "terrain.d_max_m=0.05"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "terrain.d_min_m" in err
    assert cli.main(["terrain", "--preset", "flat", "--export", str(tmp_path / "t.ply")]) == 2


def _cell_area_and_offset(cell, center, normal):
    """Shoelace area of a cell polygon in the plane normal to ``normal``, and its corners'
    largest distance from the plane through ``center``."""
    e1 = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    rel = cell - center
    x, y = rel @ e1, rel @ e2
    area = 0.5 * abs(np.sum(x * np.roll(y, -1) - y * np.roll(x, -1)))
    return area, float(np.abs(rel @ normal).max())


@pytest.mark.parametrize("rotvec", [[0.0, 0.0, 0.0], [0.04, -0.03, 0.5], [0.5, 0.3, 0.1]])
def test_element_cells_are_polygons_of_the_element_area_through_its_centre(fine, rotvec):
    R = Rotation.from_rotvec(rotvec).as_matrix()
    for terrain, z in ((FlatTerrain(), -0.001), (fine, 0.004)):
        hull = placed_cube(0.3, -0.4, z, R)
        plain, outlined = terrain.elements(hull), terrain.elements(hull, outlined=True)
        assert len(plain) > 0 and plain.cells is None
        for name in ("centers", "normals", "area", "depth", "body_id"):
            assert np.array_equal(getattr(plain, name), getattr(outlined, name))
        for k in range(len(outlined)):
            cell = outlined.cell(k)
            assert len(cell) >= 3
            area, offset = _cell_area_and_offset(cell, outlined.centers[k], outlined.normals[k])
            assert area == pytest.approx(outlined.area[k], rel=1e-9)
            assert offset < 1e-12


def test_a_rock_built_on_first_touch_is_its_checked_prototype_scaled_moved_and_cut():
    # RockTerrain.rock skips the checks of the constructor and of `transformed`: the arrays must
    # be those of the checked route, bit for bit, for every shape.
    from hop_sim.model.rockpack import prototypes

    terrain = make_terrain("rocks_3_4cm", seed=2)
    kinds = {int(kind): int(k) for k, kind in enumerate(terrain.kinds)}
    assert len(kinds) == len(SHAPES)
    for k in kinds.values():
        proto, d = prototypes()[terrain.kinds[k]], terrain.diameters_m[k]
        checked = ConvexPolyhedron(proto.poly.vertices * d, proto.faces, proto.poly.normals, proto.poly.offsets * d)
        expected = checked.transformed(terrain.rotations[k], terrain.centers_m[k]).clipped_by_halfspace(
            np.array([0.0, 0.0, -1.0]), 0.0)
        rock = terrain.rock(k)
        for name in ("vertices", "face_index", "face_count", "normals", "offsets"):
            assert np.array_equal(getattr(rock, name), getattr(expected, name)), (k, name)
