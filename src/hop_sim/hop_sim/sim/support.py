"""What holds a resting rover up: the bodies its hull touches and the kind of each contact.

``describe_support(sim, state)`` reads a rover state (13,: position, scalar-last quaternion,
velocity, body rate; ``model/attitude.py``) of a ``HopSimulation`` and returns a ``Support``:

- ``bodies``: the terrain bodies the placed hull overlaps with volume, the ones whose contact
  elements (eq. 8) push on it: the ground (id ``GROUND_ID`` = -1) first, then rocks by id;
  ``rocks`` counts the rocks, ``ground`` says whether the ground is one of them;
- ``kinds``: per body, ``"vertex"``, ``"edge"`` or ``"face"``, from its contact patch (rule
  below); ``extents_m`` the patch's two extents (long, short) and ``depths_m`` its depth;
- ``kind``: the whole support as the count of its contacts by kind, faces then edges then
  vertices, e.g. ``"1F"`` (a face on flat ground), ``"1E+1V"``, ``"3V"``; ``"none"`` without
  contact. A categorical label to tabulate (``"3V"`` is a tripod of point contacts);
- ``tilt_deg``: the angle between the vertical (against gravity at the centre of mass,
  ``hop.up_direction``) and the body axis (+-x, +-y, +-z of ``base_link``) nearest to it;
- ``depth_m``: the deepest penetration, the largest of ``depths_m``.

Rule. A body's patch is the overlap polyhedron of the hull with it (``overlap_vertices``; the
hull's part below z = 0 for the ground), ``n`` its contact normal (the elements' normal: +z for
the ground, the overlap's area vector on a rock's surface). Its depth ``d`` is the overlap's
extent along ``n``. Its corners projected on the plane normal to ``n``, its short extent is
the width of the narrowest strip that holds them and its long extent their extent along that
strip (principal axes of an SVD would do for elongated patches, but turn arbitrarily on a
square one). An extent is long when it exceeds

    L = max(LONG_OVER_DEPTH * d, LONG_OVER_SIZE * D),   LONG_OVER_DEPTH = 100, LONG_OVER_SIZE = 0.005,

``D`` the hull's diameter (twice ``hull_radius_m``: 0.35 m for the 0.2 m cube, a 1.7 mm
floor). No long extent: vertex; one: edge; two: face. The patch of a corner pressed to depth
``d`` is ``d / tan(phi)`` long along an edge meeting it at ``phi`` to the contact plane, so a
patch 100 ``d`` long is a whole edge sunk, or one lying within 0.6 deg of the plane: an edge
contact to within a perturbation of that size. In the paper study's 600 random rests
(``monte_carlo``, 1911 patches, depths 0.03-0.4 mm for 90 %), the patches where at most one
vertex of either body is sunk are 7 ``d`` long at the median and under 60-85 ``d`` for 95 %
(a tail of edges close to the plane); those where a whole edge is sunk (both ends inside the
other body: a rock's edge in a rover face, the cube's edge on the ground) are 119 ``d`` long or
more (median 3000 ``d``, 5 mm to 200 mm). 100 is the round ratio that labels every sunk edge an
edge; the floor keeps a graze of micrometres, 100 ``d`` long and still a point on a rover of
decimetres, a vertex.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hop_sim.model.attitude import rotation_matrix
from hop_sim.model.geometry import ConvexPolyhedron
from hop_sim.model.overlap import overlap_vertices
from hop_sim.model.terrain import GROUND_ID
from hop_sim.sim.hop import HopSimulation, up_direction

__all__ = ["KINDS", "LONG_OVER_DEPTH", "LONG_OVER_SIZE", "Support", "describe_support", "label", "patch_extents", "patch_kind",
           "tilt_deg"]

#: Contact kinds, fewest constraints first.
KINDS = ("vertex", "edge", "face")
#: A patch extent is long above this many times the patch's depth ...
LONG_OVER_DEPTH = 100.0
#: ... and above this fraction of the hull's diameter (module docstring).
LONG_OVER_SIZE = 0.005
_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Support:
    """What holds the rover up (module docstring). Per-body tuples are aligned with ``bodies``."""

    rocks: int
    ground: bool
    bodies: tuple[int, ...]
    kinds: tuple[str, ...]
    extents_m: tuple[tuple[float, float], ...]
    depths_m: tuple[float, ...]
    kind: str
    tilt_deg: float
    depth_m: float

    def kind_of(self, body: int) -> str:
        """The kind of the contact with terrain body ``body`` (``GROUND_ID`` for the ground)."""
        return self.kinds[self.bodies.index(body)]


def patch_extents(points: NDArray[np.float64], normal: NDArray[np.float64]) -> tuple[float, float, float]:
    """(long extent, short extent, depth) (m) of the patch with corners ``points`` (k, 3) and
    contact normal ``normal``: of the points projected on the plane normal to it, the width of
    the narrowest strip that holds them (short) and their extent along that strip (long); and
    their extent along the normal (depth)."""
    if len(points) < 2:
        return 0.0, 0.0, 0.0
    n = normal / np.linalg.norm(normal)
    e1 = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
    e1 /= np.linalg.norm(e1)
    flat = (points - points.mean(axis=0)) @ np.column_stack([e1, np.cross(n, e1)])
    # The narrowest strip of a convex polygon is perpendicular to one of its edges: try the
    # directions of all pairs of corners (a superset of the edges; a patch has a few dozen).
    pairs = flat[:, None, :] - flat[None, :, :]
    lengths = np.linalg.norm(pairs, axis=2)
    keep = lengths > 1e-12 * max(float(lengths.max()), 1e-300)
    if not keep.any():
        return 0.0, 0.0, float(np.ptp(points @ n))
    along = pairs[keep] / lengths[keep][:, None]
    across = np.ptp(flat @ np.column_stack([-along[:, 1], along[:, 0]]).T, axis=0)
    best = int(np.argmin(across))
    return float(np.ptp(flat @ along[best])), float(across[best]), float(np.ptp(points @ n))


def patch_kind(long_m: float, short_m: float, depth_m: float, size_m: float) -> str:
    """``"vertex"``, ``"edge"`` or ``"face"``: how many of a patch's two extents are long,
    above ``max(LONG_OVER_DEPTH * depth_m, LONG_OVER_SIZE * size_m)`` (module docstring);
    ``size_m`` is the hull's diameter."""
    limit = max(LONG_OVER_DEPTH * depth_m, LONG_OVER_SIZE * size_m)
    return KINDS[int(long_m > limit) + int(short_m > limit)]


def label(kinds: tuple[str, ...]) -> str:
    """The count of ``kinds`` by kind, faces first: ``("vertex", "edge", "vertex")`` -> ``"1E+2V"``."""
    parts = [f"{kinds.count(k)}{k[0].upper()}" for k in reversed(KINDS) if k in kinds]
    return "+".join(parts) if parts else "none"


def _patch(hull: ConvexPolyhedron, terrain, body: int) -> NDArray[np.float64]:
    """The corners (k, 3) of the overlap of the placed ``hull`` with terrain ``body``."""
    if body == GROUND_ID:
        below = hull.clipped_by_halfspace(_UP, 0.0)
        return np.zeros((0, 3)) if below is None else below.vertices
    return overlap_vertices(*hull.arrays, *terrain.rock(body).arrays)


def tilt_deg(sim: HopSimulation, state: NDArray[np.float64]) -> float:
    """The angle (deg) between the vertical at the rover and the body axis nearest to it."""
    up = up_direction(sim.gravity, np.asarray(state[0:3], dtype=float))
    rot = rotation_matrix(state[6:10])
    cosines = rot.T @ up
    best = int(np.argmax(np.abs(cosines)))
    axis = rot[:, best] * (1.0 if cosines[best] >= 0.0 else -1.0)
    # atan2 keeps the digits of a small angle, which arccos of a cosine near 1 loses.
    return math.degrees(math.atan2(float(np.linalg.norm(np.cross(axis, up))), float(axis @ up)))


def describe_support(sim: HopSimulation, state: NDArray[np.float64]) -> Support:
    """The support of the rover in ``state`` (13,) on ``sim``'s terrain (module docstring)."""
    state = np.asarray(state, dtype=float)
    hull = sim.placed_hull(state)
    elements = sim.terrain.elements(hull)
    size_m = 2.0 * sim.hull_radius_m
    bodies, kinds, extents, depths = [], [], [], []
    for body in sorted({int(b) for b in elements.body_id[elements.area * elements.depth > 0.0]}):
        points = _patch(hull, sim.terrain, body)
        if len(points) == 0:
            continue
        normal = elements.normals[int(np.flatnonzero(elements.body_id == body)[0])]
        long_m, short_m, depth_m = patch_extents(points, normal)
        bodies.append(body)
        kinds.append(patch_kind(long_m, short_m, depth_m, size_m))
        extents.append((long_m, short_m))
        depths.append(depth_m)
    return Support(rocks=sum(b != GROUND_ID for b in bodies), ground=GROUND_ID in bodies, bodies=tuple(bodies),
                   kinds=tuple(kinds), extents_m=tuple(extents), depths_m=tuple(depths), kind=label(tuple(kinds)),
                   tilt_deg=tilt_deg(sim, state), depth_m=max(depths, default=0.0))
