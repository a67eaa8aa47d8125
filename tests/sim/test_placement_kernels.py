"""The compiled parts of placing the rover (sim/placement_kernels.py) give the numbers of the
Python they replace bit for bit: the pivot line against placement's former numpy code, the
static finish and the pressed height against their Python route (taken where a terrain has no
``wrench_arguments``), the Coulomb balance's columns against the former numpy construction,
and the rocks a search finds missing are built on the way with the same result."""

import math

import numpy as np
import pytest

from hop_sim import config, scenario
from hop_sim.model.geometry import unit
from hop_sim.sim import placement
from hop_sim.sim.placement_kernels import balance_columns


def _pivot_numpy(com, supports):
    """placement._pivot as it was written in numpy, after the hull ring."""
    xy = supports[:, :2]
    c = com[:2]
    ring = placement._ring(xy)
    if len(ring) >= 3:
        a, b = xy[ring], xy[np.roll(ring, -1)]
        edge = b - a
        rel = c - a
        inside = (edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0]) / np.linalg.norm(edge, axis=1)
        if inside.min() > placement._PIVOT_TOL_M:
            return None
    elif len(ring) == 1:
        ring = np.repeat(ring, 2)
    ends = supports[ring], supports[np.roll(ring, -1)]
    best = (math.inf, None)
    for p, q in zip(*ends):
        d = q[:2] - p[:2]
        length2 = float(d @ d)
        t = 0.0 if length2 == 0.0 else min(max(float((c - p[:2]) @ d) / length2, 0.0), 1.0)
        near = p[:2] + t * d
        dist = float(np.hypot(*(c - near)))
        if dist < best[0]:
            best = (dist, (p, q, t))
    p, q, t = best[1]
    if 0.0 < t < 1.0:
        axis = unit(q - p)
        point = p
    else:
        point = p if t == 0.0 else q
        away = np.array([c[0] - point[0], c[1] - point[1], 0.0])
        axis = np.cross(placement._UP, away)
        size = np.linalg.norm(axis)
        axis = axis / size if size > 0.0 else np.array([1.0, 0.0, 0.0])
    if np.cross(axis, com - point)[2] > 0.0:
        axis = -axis
    return point, axis


def _support_sets():
    rng = np.random.default_rng(4)
    for _ in range(300):
        k = int(rng.integers(1, 14))
        supports = rng.uniform(-0.1, 0.1, (k, 3))
        supports[:, 2] = rng.uniform(0.0, 0.01, k)
        yield rng.uniform(-0.15, 0.15, 3), supports
    line = np.array([[0.0, 0.0, 0.0], [0.05, 0.02, 0.001], [0.1, 0.04, 0.0]])
    yield np.array([0.02, 0.06, 0.1]), line                     # collinear: an edge pivot
    yield np.array([0.2, 0.08, 0.1]), line                      # beyond its end: a point pivot
    yield np.array([0.0, 0.0, 0.1]), line[:1]                   # one support, right under it
    yield np.array([0.03, -0.01, 0.1]), np.repeat(line[:1], 3, axis=0)  # the same point thrice


@pytest.mark.parametrize("com, supports", list(_support_sets()))
def test_pivot_line_is_the_numpy_pivot_bit_for_bit(com, supports):
    expected = _pivot_numpy(com, supports)
    got = placement._pivot(com, supports)
    if expected is None:
        assert got is None
    else:
        assert got is not None
        assert got[0].tobytes() == np.asarray(expected[0], dtype=float).tobytes()
        assert got[1].tobytes() == np.asarray(expected[1], dtype=float).tobytes()


def _rocks(preset="rocks_9_10cm", *overrides):
    return scenario.build(config.load(overrides=[f"terrain.preset={preset}", *overrides])).simulation


def _starts(n=5, seed=3):
    return np.random.default_rng(seed).uniform([-0.7, -0.7, 0.0], [0.7, 0.7, 2 * math.pi], (n, 3))


@pytest.mark.parametrize("overrides", [("rocks_9_10cm",), ("rocks_3_4cm",),
                                       ("rocks_9_10cm", "gravity.model=point_mass", "gravity.body=ryugu",
                                        "gravity.latitude_deg=30")])
def test_static_finish_and_pressed_height_are_the_python_route_bit_for_bit(overrides, monkeypatch):
    sim = _rocks(*overrides)
    tipped = []
    for x, y, yaw in _starts():
        state = placement._tip_to_rest(sim, placement.placed_state(sim, x, y, yaw, pressed=False))
        if state is not None:
            tipped.append(state)
    assert tipped
    def finished(s):
        pressed = placement._pressed(sim, s)
        return pressed, placement._static_pose(sim, s, pressed)

    compiled = [finished(s) for s in tipped]
    # No wrench arguments: every evaluation from Python, scipy's brentq and the numpy pose.
    monkeypatch.setattr(placement, "_wrench_arguments", lambda sim: None)
    python = [finished(s) for s in tipped]
    for (pressed, static), (pressed_py, static_py) in zip(compiled, python):
        assert (pressed is None) == (pressed_py is None)
        if pressed is not None:
            assert pressed.tobytes() == pressed_py.tobytes()
        assert static.tobytes() == static_py.tobytes()


def test_rocks_found_missing_are_built_with_the_same_pressed_height_and_rest():
    # A fresh terrain builds its rocks as the searches first touch them (the kernels report
    # them missing, the Python route builds them): the same states as on a terrain with them.
    starts = _starts(4, seed=9)
    warm = _rocks("rocks_3_4cm")
    rested = [placement.settled_state(warm, x, y, yaw) for x, y, yaw in starts]
    pressed = [placement._pressed(warm, placement.placed_state(warm, x, y, yaw, pressed=False))
               for x, y, yaw in starts]
    built = 0
    for k, (x, y, yaw) in enumerate(starts):
        fresh = _rocks("rocks_3_4cm")
        touching = placement.placed_state(fresh, x, y, yaw, pressed=False)
        before = len(fresh.terrain._rocks)
        got = placement._pressed(fresh, touching)
        assert (got is None) == (pressed[k] is None)
        if got is not None:
            assert got.tobytes() == pressed[k].tobytes()
        built += len(fresh.terrain._rocks) > before
        assert placement.settled_state(_rocks("rocks_3_4cm"), x, y, yaw).tobytes() == rested[k].tobytes()
    assert built  # some of the pressed heights met rocks not built yet


def test_balance_columns_are_the_numpy_construction_bit_for_bit():
    sim = _rocks("rocks_9_10cm")
    checked = 0
    for x, y, yaw in _starts(6, seed=12):
        state = placement.settled_state(sim, x, y, yaw)
        elements = sim.terrain.elements(sim.placed_hull(state), outlined=True)
        corners = np.concatenate([elements.cell(k) for k in range(len(elements))])
        normals = np.repeat(elements.normals, elements.cell_count, axis=0)
        side = np.cross(normals, np.where(np.abs(normals[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]))
        side /= np.linalg.norm(side, axis=1)[:, None]
        other = np.cross(normals, side)
        phi = 2.0 * math.pi * np.arange(placement._CONE_EDGES) / placement._CONE_EDGES
        mu = sim.contact.friction_mu
        edges = normals[:, None, :] + mu * (np.cos(phi)[None, :, None] * side[:, None, :]
                                            + np.sin(phi)[None, :, None] * other[:, None, :])
        arms = np.broadcast_to((corners - state[0:3])[:, None, :], edges.shape)
        expected = np.concatenate([edges, np.cross(arms, edges) / sim.hull_radius_m], axis=2).reshape(-1, 6).T
        got = balance_columns(elements.cells, elements.cell_count.astype(np.int64), elements.normals,
                              state[0:3].copy(), placement._CONE_COS, placement._CONE_SIN, float(mu),
                              float(sim.hull_radius_m)).T
        assert got.shape == expected.shape and got.flags.f_contiguous == expected.flags.f_contiguous
        assert got.tobytes(order="A") == expected.tobytes(order="A")
        checked += 1
    assert checked == 6


def test_felt_acceleration_is_effective_acceleration_bit_for_bit():
    from hop_sim.sim.ballistic import effective_acceleration
    gravity = _rocks("rocks_3_4cm", "gravity.model=point_mass", "gravity.body=bennu",
                     "gravity.latitude_deg=10").gravity
    assert gravity.spin_rad_s.any()
    for r in np.random.default_rng(1).uniform(-1.0, 1.0, (50, 3)):
        assert placement._felt(gravity, r).tobytes() == effective_acceleration(gravity, r).tobytes()
