"""``Terrain.gap_sign``: the gap's sign for the integrator's test at every step, cheaper in
contact, against ``Terrain.gap``."""

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from hop_sim.model.rover import cube_vertices
from hop_sim.model.terrain import FlatTerrain, make_terrain

CUBE = cube_vertices(0.2)


def _posed(rotation: Rotation, x: float, y: float, z: float) -> np.ndarray:
    return CUBE @ rotation.as_matrix().T + (x, y, z)


def _near_contact(terrain, rng, count: int, depths_m) -> list[np.ndarray]:
    """Tilted cubes over the field's taller rocks, lowered until the gap crosses zero (brentq
    on the height), then moved ``depth`` along z: pressed in (< 0), apart (> 0), on the edge."""
    tall = np.argsort(terrain.tops_m)[::-1][:count]
    poses = []
    for k in tall:
        rotation = Rotation.from_rotvec(rng.normal(size=3) * 0.3)
        x, y = terrain.centers_m[k][0:2] + rng.uniform(-0.08, 0.08, 2)

        def gap(z):
            return terrain.gap(_posed(rotation, x, y, z))
        touch = brentq(gap, -0.2, 0.5, xtol=1e-15)
        poses += [_posed(rotation, x, y, touch + depth) for depth in depths_m]
    return poses


@pytest.mark.parametrize("preset", ["rocks_1_2cm", "rocks_5_6cm", "rocks_11_12cm"])
def test_gap_sign_has_the_gaps_sign_and_is_the_gap_where_that_is_not_negative(preset):
    terrain = make_terrain(preset, seed=0)
    rng = np.random.default_rng(5)
    depths = (-1e-3, -1e-6, -1e-9, -1e-13, 0.0, 1e-13, 1e-9, 1e-4, 0.2)
    signs = set()
    for vertices in _near_contact(terrain, rng, 40, depths):
        gap, sign = terrain.gap(vertices), terrain.gap_sign(vertices)
        assert np.sign(sign) == np.sign(gap)
        if gap >= 0.0:
            assert sign == gap
        signs.add(np.sign(gap))
    assert signs >= {-1.0, 1.0}


def test_gap_sign_below_the_ground_is_the_lowest_vertex_height():
    terrain = make_terrain("rocks_5_6cm", seed=0)
    vertices = _posed(Rotation.from_rotvec([0.1, 0.2, 0.0]), 0.3, -0.4, 0.1)
    assert terrain.gap_sign(vertices) == vertices[:, 2].min() < 0.0
    assert terrain.gap(vertices) <= vertices[:, 2].min()
    assert FlatTerrain().gap_sign(vertices) == FlatTerrain().gap(vertices)
