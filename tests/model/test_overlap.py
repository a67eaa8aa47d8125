"""The compiled overlap kernels' shortcut for bodies apart (overlap.py, ``_apart``).

A rock the rover lies beyond a face plane of, or whose bounding box it does not overlap, is
answered before any cut. The cuts must find the same: no overlap with volume. Checked on
random poses of the rover around the rocks of a built rock field, where both happen often.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hop_sim import config, scenario
from hop_sim.model.overlap import _apart, _flatten, _overlap, place, rocks_elements
from hop_sim.model.overlap_scratch import _work

POSES = 400


@pytest.fixture(scope="module")
def rock_field():
    built = scenario.build(config.load(overrides=["terrain.preset=rocks_3_4cm"]))
    sim = built.simulation
    y = built.start_state()
    sim.terrain.wrench(sim.hull, y, sim.contact, sim.gravity.spin_rad_s)   # builds the rocks under the rover
    return sim, y


def _poses(y, rng):
    for _ in range(POSES):
        rot = (Rotation.from_quat(y[6:10]) * Rotation.from_rotvec(rng.normal(0.0, 0.3, 3))).as_matrix()
        shift = np.array([*rng.uniform(-0.03, 0.03, 2), rng.uniform(-0.01, 0.01)])
        yield np.ascontiguousarray(rot), y[0:3] + shift


def test_bodies_apart_have_no_overlap_by_the_cuts_either(rock_field):
    sim, y = rock_field
    args = sim.terrain.wrench_arguments(sim.hull, sim.contact)
    bV, bF, bC, bN, bO = args[:5]
    pV, p_idx, p_fstart, p_fcount, pN, pO, rock_v0, rock_nv, rock_f0, rock_nf = args[17:27]
    built = np.flatnonzero(rock_nv)
    r_idx, r_start, r_count = _flatten(bF, bC)
    work = _work(int(rock_nv.max()), int(p_fcount.max() * rock_nf.max()), int(rock_nf.max()), int(p_fcount.max()))
    rng = np.random.default_rng(3)
    apart = overlapping = 0
    for rot, t in _poses(y, rng):
        V, N, O = place(bV, bN, bO, rot, t)
        for r in built:
            v, f = slice(rock_v0[r], rock_v0[r] + rock_nv[r]), slice(rock_f0[r], rock_f0[r] + rock_nf[r])
            rV = pV[v]
            if abs(rV.mean(axis=0) - t).max() > 0.2:
                continue
            _, _, nf = _overlap(V, r_idx, r_start, r_count, N, O, rV, p_idx, p_fstart[f], p_fcount[f], pN[f], pO[f],
                                work)
            if _apart(V, N, O, rV, pN[f], pO[f]):
                apart += 1
                assert nf == 0, f"rock {r}: apart, but the cuts find an overlap"
            elif nf > 0:
                overlapping += 1
    assert apart > 100 and overlapping > 20, (apart, overlapping)


def test_rocks_elements_match_the_rocks_one_by_one(rock_field):
    sim, y = rock_field
    args = sim.terrain.wrench_arguments(sim.hull, sim.contact)
    bV, bF, bC, bN, bO = args[:5]
    pack = args[17:27]
    built = np.flatnonzero(pack[7])
    rng = np.random.default_rng(4)
    for rot, t in list(_poses(y, rng))[:100]:
        V, N, O = place(bV, bN, bO, rot, t)
        together = rocks_elements(V, bF, bC, N, O, built, *pack)
        one_by_one = [rocks_elements(V, bF, bC, N, O, built[q:q + 1], *pack) for q in range(len(built))]
        for got, parts in zip(together, zip(*one_by_one)):
            np.testing.assert_array_equal(got, np.concatenate(parts))
