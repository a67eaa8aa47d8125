"""Terrain bodies the rover touches, and the two questions the integrator asks of them.

A terrain answers, for the rover hull placed in the terrain frame:

- ``elements(hull)``: the contact elements (``geometry.ContactElements``) of the polygonal
  contact model with every terrain body it overlaps;
- ``gap(vertices)``: a signed separation, continuous in the pose, negative exactly when the
  rover overlaps a terrain body. Its zero crossings are the integrator's contact start and
  end events.
- ``top_height_near(x, y, radius)``: an upper bound of the terrain height within ``radius``
  of (x, y), used to confirm a take-off early (see ``simulate.py``).

The ground is the half-space ``z <= 0`` of the terrain frame (body id -1); ``FlatTerrain`` is
the ground alone, the validation case of the paper's eq. 21.

Rock fields (paper §2.1, eqs. 15-19; SPEC §4)
---------------------------------------------
``RockTerrain`` is the ground and ``x`` convex rocks, each its own elastic body (body id: its
index). It is drawn from ``numpy.random.default_rng(seed)``, in this order, so that a seed
gives the same terrain bit for bit:

- sizes ``d`` by the truncated power law, eq. 18: ``d = d_min / (1 - eps gamma)^(1/alpha)``,
  ``eps = 1 - (d_min / d_max)^alpha``, ``gamma ~ U[0, 1)`` (``rock_sizes``). A rock's size is
  its circumscribed diameter, the diameter of the sphere through its vertices;
- the count, eq. 19: ``x = 4 / d_m^2`` on the paper's 2 m x 2 m plane, ``d_m`` the middle of
  the bin, i.e. one rock per ``d_m^2`` of plane: ``round(size^2 / d_m^2)`` for other sizes
  (17,778 rocks of 1-2 cm, 302 of 11-12 cm);
- centres uniform on the ``size x size`` square centred on the origin;
- shapes uniform over sphere (an icosahedron subdivided once), tetrahedron, cube,
  octahedron, dodecahedron, icosahedron;
- orientations uniform (``Rotation.random``);
- embedding: each rock, once turned, is sunk until ``embed_fraction`` (default 1/4) of its
  height, its vertical extent, is below the ground: bottom at ``-f h``, top at ``(1 - f) h``.

Each rock is kept cut to its part above the ground (``z >= 0``), so that no overlap of the
rover is counted against a rock and the ground both. Positions are independent, so rocks may
overlap one another; a rover pressed into such a shared volume is pushed by both rocks.

Contact queries look only at rocks near the rover: a uniform grid of cells one largest rock
wide, rocks listed cell by cell, gives the rocks whose bounding boxes are near the rover's in
time independent of the rock count (``_near``). Per-rock arrays are precomputed at build:
the cut rock's vertices, its face axes with its extent along them, its edge directions. The
queries of ``elements`` and ``gap`` run as compiled kernels on these arrays (``overlap.py``);
the cut rocks a contact needs are built on first touch and packed for them.

The separation ``h_k`` of the rover and rock ``k`` (``gap``; ``elements`` also uses it to skip
the rocks the rover does not overlap) is a separating-axis value. With ``s_face`` the largest
separation over the axes that cost one projection of the rock's vertices (the rover's face
normals, the coordinate axes, the summed face normals at the rover's edges and corners, the
rock's face normals) and ``c`` the depth of the deepest vertex of either body inside the other
(``c > 0`` proves an overlap),

    h_k = max(s_face, min(s_edge, delta, -c)),    delta = d_min / 100,

where ``s_edge`` is the separation over the cross products of the two bodies' edge directions.
Every axis gives a lower bound of the signed distance (the distance apart, or minus the
penetration depth), and the face and edge-pair axes together give it exactly. So ``h_k`` is
continuous (a min and max of continuous functions), never above the signed distance, and
negative exactly when the two overlap. ``s_edge``, the costly part, is computed only when
``s_face < min(delta, -c)``: a rock near but not apart along a face axis, or touching edge
to edge.

``settled_state`` places the rover at rest at a given (x, y, yaw); ``terrain_mesh`` and
``export_terrain_mesh`` give the surface as a mesh (.stl, .obj, .glb) for RViz or Foxglove.
"""

from __future__ import annotations

import functools
import math
import pathlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, root
from scipy.spatial import ConvexHull, QhullError
from scipy.spatial.transform import Rotation

from hop_sim.model.attitude import quat_from_rotvec, rotation_matrix
from hop_sim.sim.ballistic import effective_acceleration
from hop_sim.sim.dynamics import STATE_SIZE, at_rest
from hop_sim.model.contact import ContactParams, terrain_wrench
from hop_sim.model.geometry import GROUND_SLIVER_TOL, ContactElements, ConvexPolyhedron, ground_contact_elements
from hop_sim.model.overlap import candidates, gram_matches, near_rocks, overlap_vertices, rocks_elements, terrain_gap, top_over

if TYPE_CHECKING:
    import trimesh

GROUND_ID = -1

_NO_SPIN = np.zeros(3)
# The rock-field arguments of `contact.terrain_wrench` for the ground alone.
_NO_FIELD = (False, 0.0, 1.0, 1, 0.0, np.zeros(0, dtype=np.int64), np.zeros(2, dtype=np.int64), np.zeros((0, 3)),
             np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
_NO_PACK = (np.zeros((0, 3)), *(np.zeros(0, dtype=np.int64) for _ in range(3)), np.zeros((0, 3)), np.zeros(0),
            *(np.zeros(0, dtype=np.int64) for _ in range(4)))


def _wrench(hull: ConvexPolyhedron, state: NDArray[np.float64], spin: NDArray[np.float64], field: tuple,
            pack: tuple, params: ContactParams):
    h = hull
    return terrain_wrench(state, spin, h._vertices, h._face_index, h._face_count, h._normals, h._offsets,
                          GROUND_SLIVER_TOL, *field, *pack, params.c_l, params.damping_n_s_m3,
                          params.damping_depth_m, params.friction_mu, params.v_eps_m_s)


@dataclass(frozen=True)
class FlatTerrain:
    """The ground plane z = 0 with nothing on it."""

    name: str = "flat"
    rock_count: int = 0

    def elements(self, hull: ConvexPolyhedron) -> ContactElements:
        return ground_contact_elements(hull, GROUND_ID)

    def wrench(self, hull: ConvexPolyhedron, state: NDArray[np.float64], params: ContactParams,
               spin: NDArray[np.float64] = _NO_SPIN) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The contact force and moment about the centre of mass on the rover in ``state``
        (13,) in a frame spinning at ``spin`` (rad/s), ``hull`` in body components:
        ``contact_wrench`` of ``elements`` of the placed hull, in one compiled call
        (``contact.terrain_wrench``)."""
        force, moment, _ = _wrench(hull, state, spin, _NO_FIELD, _NO_PACK, params)
        return force, moment

    def contact_points(self, hull: ConvexPolyhedron) -> NDArray[np.float64]:
        """The vertices (k, 3) of the part of ``hull`` below the ground: for a shallow overlap,
        the corners of the contact patch."""
        below = hull.clipped_by_halfspace(_UP, 0.0)
        return np.zeros((0, 3)) if below is None else below.vertices

    def gap(self, vertices: NDArray[np.float64]) -> float:
        """Height of the rover's lowest vertex above the ground (m); the lowest point of a
        convex polyhedron over a plane is one of its vertices."""
        return float(vertices[:, 2].min())

    def surface_height(self, x_m: float, y_m: float) -> float:
        return 0.0

    def top_height_near(self, x_m: float, y_m: float, radius_m: float) -> float:
        """Highest terrain point within ``radius_m`` of (x, y), horizontally (m)."""
        return 0.0


# --- rock fields (paper §2.1, eqs. 15-19) ------------------------------------------------

#: The paper's rock shapes; ``RockTerrain.kinds`` indexes this tuple.
SHAPES = ("sphere", "tetrahedron", "cube", "octahedron", "dodecahedron", "icosahedron")

#: The tessellated sphere is the icosahedron subdivided once (80 triangles, 42 vertices): a
#: second subdivision quadruples the faces, and with them the cost of every contact with it,
#: for a shape that differs from this one by under 2 % of its radius.
SPHERE_SUBDIVISIONS = 1

#: Fraction of a rock's height (its vertical extent after rotation) below the ground plane.
DEFAULT_EMBED_FRACTION = 0.25

#: Size bins (d_min_m, d_max_m) of the paper's six terrains; ``flat`` has no rocks.
PRESETS: dict[str, tuple[float, float] | None] = {
    "flat": None,
    "rocks_1_2cm": (0.01, 0.02),
    "rocks_3_4cm": (0.03, 0.04),
    "rocks_5_6cm": (0.05, 0.06),
    "rocks_7_8cm": (0.07, 0.08),
    "rocks_9_10cm": (0.09, 0.10),
    "rocks_11_12cm": (0.11, 0.12),
}

# A field of more rocks than this would need gigabytes: refuse it instead.
_MAX_ROCKS = 5_000_000
# Edge-pair axes of the separation test: edges this close to parallel (|unit cross| below this)
# are skipped. They span no face of the Minkowski difference wider than this times the edge
# length, so skipping them moves the separation by under 1e-12 m.
_PARALLEL_TOL = 1e-12
# Face-axis separations at or above this fraction of d_min are taken as they are; below it the
# edge-pair axes decide (``delta`` of the module docstring). Where only edge pairs separate a
# rock, the gap reads at most this much: small enough that few near misses need edge pairs,
# large enough that a rover gliding past a rock's edge is not seen as touching it (a search
# along a flight that trusts the gap as a distance would otherwise crawl).
_EDGE_MARGIN = 1e-2
# Lowering the rover by its gap stops this close to the drop height, or after this many steps
# (the gap understates the distance where only edge pairs separate, and steps there are short).
_LOWERING_TOL_M = 1e-9
_LOWERING_STEPS = 200
# Units of the static search for a resting pose (one unit: a typical settling correction) and
# how many of them it may move.
_HEIGHT_STEP_M = 1e-4
_TILT_STEP_RAD = 1e-3
_STATIC_REACH = 100.0
_STATIC_RESIDUAL = 1e-8
# Quasi-static settling (`_tip_to_rest`): clearance kept at the pivot while the rover turns
# about it, depth pressed in to read the contact points, the angle step of the search for the
# next contact (the rover's far corner moves about 1 mm per step) and its resolution, the
# largest turn about one pivot, and how many pivots before the dynamic settle takes over.
_PIVOT_LIFT_M = 1e-10
_PROBE_DEPTH_M = 1e-8
_PIVOT_STEP_RAD = 5e-3
_PIVOT_TOL_M = 1e-10
_PIVOT_MAX_RAD = 0.5 * math.pi
_PIVOTS = 24
_UP = np.array([0.0, 0.0, 1.0])
_EYE = np.eye(3)


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


@dataclass(frozen=True)
class RockFieldSpec:
    """What a rock field is made of; config keys ``terrain.<field>``, lengths in metres.

    - ``d_min_m < d_max_m``: the size bin of the truncated power law (eq. 18). A rock's size
      ``d`` is its circumscribed diameter: the diameter of the sphere through its vertices.
    - ``alpha``: the power-law exponent (eqs. 15-18), > 0; larger means fewer large rocks.
    - ``size_m``: side of the square plane, centred on the origin (the paper's 2 m).
    - ``embed_fraction``: in [0, 1), the fraction of each rock's height (vertical extent after
      its rotation) below the ground plane.
    - ``shapes``: names from ``SHAPES`` to draw from, uniformly.
    - ``name``: the terrain's name (the preset's).
    """

    d_min_m: float
    d_max_m: float
    alpha: float = 1.0
    size_m: float = 2.0
    embed_fraction: float = DEFAULT_EMBED_FRACTION
    shapes: tuple[str, ...] = SHAPES
    name: str = "rocks"

    def __post_init__(self) -> None:
        for key in ("d_min_m", "d_max_m", "alpha", "size_m"):
            value = getattr(self, key)
            if not (_is_number(value) and math.isfinite(value) and value > 0):
                raise ValueError(f"terrain.{key} = {value!r}: must be a finite number > 0")
            object.__setattr__(self, key, float(value))
        if not self.d_min_m < self.d_max_m:
            raise ValueError(f"terrain.d_min_m = {self.d_min_m!r}: must be less than "
                             f"terrain.d_max_m = {self.d_max_m!r}")
        f = self.embed_fraction
        if not (_is_number(f) and 0.0 <= f < 1.0):
            raise ValueError(f"terrain.embed_fraction = {f!r}: must be a number in [0, 1)")
        object.__setattr__(self, "embed_fraction", float(f))
        shapes = (self.shapes,) if isinstance(self.shapes, str) else tuple(self.shapes)
        unknown = [s for s in shapes if s not in SHAPES]
        if not shapes or unknown:
            what = f"unknown shape {unknown[0]!r}" if unknown else "no shape given"
            raise ValueError(f"terrain.shapes = {','.join(map(str, shapes))!r}: {what} "
                             f"(available: {', '.join(SHAPES)})")
        object.__setattr__(self, "shapes", shapes)
        if not 1 <= self.count <= _MAX_ROCKS:
            raise ValueError(f"terrain.size_m = {self.size_m!r}: gives {self.count} rocks of "
                             f"{self.d_min_m:g}-{self.d_max_m:g} m (eq. 19); must give 1 to {_MAX_ROCKS}")

    @property
    def d_mid_m(self) -> float:
        """The bin's middle ``d_m`` (eq. 19)."""
        return 0.5 * (self.d_min_m + self.d_max_m)

    @property
    def count(self) -> int:
        """Number of rocks, eq. 19: one per ``d_m^2`` of plane, ``x = 4 / d_m^2`` on 2 m x 2 m."""
        return round(self.size_m**2 / self.d_mid_m**2)


def rock_sizes(rng: np.random.Generator, count: int, d_min_m: float, d_max_m: float,
               alpha: float = 1.0) -> NDArray[np.float64]:
    """``count`` rock sizes (m) from the truncated power law, eq. 18.

    ``d = d_min / (1 - eps gamma)^(1/alpha)``, ``eps = 1 - (d_min / d_max)^alpha``,
    ``gamma ~ U[0, 1)``: the inverse of the CDF ``(1 - (d_min / d)^alpha) / eps`` on
    ``[d_min, d_max]``, eq. 15 renormalised to the bin (eq. 17 is the case ``d_max -> inf``).
    """
    eps = 1.0 - (d_min_m / d_max_m) ** alpha
    d = d_min_m / (1.0 - eps * rng.random(count)) ** (1.0 / alpha)
    # gamma -> 1 reaches d_max only up to rounding, which may land one ulp beyond it.
    return np.minimum(d, d_max_m)


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cross product over the last axis (``np.cross`` costs several times more on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _face_edges(faces) -> NDArray[np.intp]:
    """(E, 2) the polygon edges of ``faces`` as sorted vertex pairs, each once."""
    pairs = np.concatenate([np.column_stack([f, np.roll(f, -1)]) for f in faces])
    return np.unique(np.sort(pairs, axis=1), axis=0)


def _direction_classes(dirs: NDArray[np.float64]) -> NDArray[np.intp]:
    """Indices of one unit vector per class of (anti)parallel ones."""
    kept: list[int] = []
    for i, d in enumerate(dirs):
        if all(np.linalg.norm(_cross(d, dirs[j])) > _PARALLEL_TOL for j in kept):
            kept.append(i)
    return np.array(kept, dtype=np.intp)


@dataclass(frozen=True, eq=False)
class _Prototype:
    """A rock shape of unit circumscribed diameter centred on the origin, with the parts of it
    the separation test (``RockTerrain.gap``) uses.

    ``axes`` holds one face normal per pair of opposite faces, ``axis_faces`` (A, 2) those
    faces (the first twice where there is no opposite one).
    ``face_vertices`` (F, M): each face's vertices, padded by repeating the last.
    """

    poly: ConvexPolyhedron
    faces: tuple[NDArray[np.intp], ...]
    edges: NDArray[np.intp]
    edge_dirs: NDArray[np.float64]
    axes: NDArray[np.float64]
    axis_faces: NDArray[np.intp]
    face_vertices: NDArray[np.intp]
    triangles: NDArray[np.intp]

    @classmethod
    def of(cls, poly: ConvexPolyhedron) -> _Prototype:
        faces = poly.faces
        edges = _face_edges(faces)
        dirs = _unit(poly.vertices[edges[:, 1]] - poly.vertices[edges[:, 0]])
        axes, axis_faces = [], []
        for f, n in enumerate(poly.normals):
            opposite = [i for i, a in enumerate(axes) if a @ n < -1.0 + 1e-9]
            if opposite:
                axis_faces[opposite[0]][1] = f
            else:
                axes.append(n)
                axis_faces.append([f, f])
        width = max(len(f) for f in faces)
        face_vertices = np.array([np.concatenate([f, np.full(width - len(f), f[-1])]) for f in faces])
        triangles = np.array([[f[0], f[i], f[i + 1]] for f in faces for i in range(1, len(f) - 1)])
        return cls(poly, faces, edges, dirs[_direction_classes(dirs)], np.array(axes), np.array(axis_faces),
                   face_vertices, triangles)


@functools.cache
def _prototypes() -> tuple[_Prototype, ...]:
    """The shapes of ``SHAPES``, in that order, at unit circumscribed diameter."""
    solids = (
        ConvexPolyhedron.geodesic_sphere(1.0, SPHERE_SUBDIVISIONS),
        ConvexPolyhedron.tetrahedron(1.0),
        ConvexPolyhedron.cube(1.0 / math.sqrt(3.0)),  # edge a has circumscribed diameter a sqrt(3)
        ConvexPolyhedron.octahedron(1.0),
        ConvexPolyhedron.dodecahedron(1.0),
        ConvexPolyhedron.icosahedron(1.0),
    )
    return tuple(_Prototype.of(s) for s in solids)


def _ragged(groups: list[tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.intp]]],
            n: int) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """Pack per-rock rows of different lengths into one array.

    ``groups``: ``(rock ids, rows (n_g, width_g, ...), valid counts (n_g,))``, each row's valid
    entries first. Returns the packed entries (in rock-id order) and each rock's start and
    count in them.
    """
    count = np.zeros(n, dtype=np.int64)
    for ids, _, cnt in groups:
        count[ids] = cnt
    start = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64)
    tail = groups[0][1].shape[2:]
    packed = np.empty((int(count.sum()), *tail))
    for ids, rows, cnt in groups:
        slot = np.arange(rows.shape[1])
        valid = slot < cnt[:, None]
        packed[(start[ids][:, None] + slot)[valid]] = rows[valid]
    return packed, start, count


def _above_ground(world: NDArray[np.float64], edges: NDArray[np.intp]):
    """The vertices of convex polyhedra cut to ``z >= 0``, for many of one shape at once.

    ``world`` (g, V, 3) holds the polyhedra's vertices, ``edges`` (E, 2) their shared edge list.
    The cut keeps the vertices with ``z >= 0`` and adds a point where an edge crosses ``z = 0``
    (interpolated from its lower-index end, as ``ConvexPolyhedron.clipped_by_halfspace`` does).
    Returns (g, W, 3) rows, the cut vertices first and then the row's first one repeated, and
    their counts (g,).
    """
    z = world[..., 2]
    a, b = edges[:, 0], edges[:, 1]
    za, zb = z[:, a], z[:, b]
    crossing = ((za > 0.0) & (zb < 0.0)) | ((za < 0.0) & (zb > 0.0))
    t = np.divide(za, za - zb, out=np.zeros_like(za), where=crossing)
    points = world[:, a] + t[..., None] * (world[:, b] - world[:, a])
    return _compact(np.concatenate([world, points], axis=1), np.concatenate([z >= 0.0, crossing], axis=1))


def _compact(candidates: NDArray[np.float64], valid: NDArray[np.bool_]):
    """Rows (g, W, ...) of the ``valid`` entries of ``candidates`` (g, C, ...), in order, each
    padded by repeating its first entry; and their counts (g,)."""
    count = valid.sum(axis=1)
    order = np.argsort(~valid, axis=1, kind="stable")[:, : count.max()]
    rows = np.take_along_axis(candidates, order.reshape(order.shape + (1,) * (candidates.ndim - 2)), axis=1)
    pad = np.arange(rows.shape[1]) >= count[:, None]
    return np.where(pad.reshape(pad.shape + (1,) * (rows.ndim - 2)), rows[:, :1], rows), count


@dataclass(frozen=True, eq=False)
class _HullTopology:
    """Which vertices of a rover's vertex list span its faces and edges.

    ``gap`` receives only the rover's vertices; their faces and edges are found once per rover
    (``ConvexPolyhedron.from_vertices``) and recognised again by ``gram``, the vertices' Gram
    matrix about their mean, which a rigid motion leaves unchanged. ``faces`` (F, 3): three
    vertices of each face, counter-clockwise from outside; ``edges`` (D, 2): one edge per
    class of parallel edges; ``fans`` (E + V, M): the faces around each edge and around each
    vertex (padded by repeating the first), whose summed normals point out of the hull's
    edges and corners.
    """

    gram: NDArray[np.float64]
    faces: NDArray[np.intp]
    edges: NDArray[np.intp]
    fans: NDArray[np.intp]

    @classmethod
    def of(cls, vertices: NDArray[np.float64]) -> _HullTopology:
        poly = ConvexPolyhedron.from_vertices(vertices)
        # from_vertices keeps the hull's vertices only, copied: find each one's row.
        row = np.array([np.flatnonzero((vertices == p).all(axis=1))[0] for p in poly.vertices])
        faces = np.array([row[f[[0, len(f) // 3, 2 * len(f) // 3]]] for f in poly.faces])
        edges = _face_edges(poly.faces)
        dirs = _unit(poly.vertices[edges[:, 1]] - poly.vertices[edges[:, 0]])
        around = [[f for f, face in enumerate(poly.faces) if set(e) <= set(face)] for e in edges]
        around += [[f for f, face in enumerate(poly.faces) if v in face] for v in range(len(poly.vertices))]
        width = max(len(a) for a in around)
        fans = np.array([a + [a[0]] * (width - len(a)) for a in around])
        centred = vertices - vertices.mean(axis=0)
        return cls(centred @ centred.T, faces, row[edges[_direction_classes(dirs)]], fans)


class RockTerrain:
    """The ground plane z = 0 and a field of convex rocks on it (paper §2.1, eqs. 15-19).

    Built from a ``RockFieldSpec`` and a seed as the module docstring describes; the same
    seed gives the same terrain bit for bit. Each rock is its own elastic body (body id = its
    index), truncated to its part above the ground. Read-only per-rock arrays: ``kinds``
    (index into ``SHAPES``), ``diameters_m`` (circumscribed), ``rotations`` (body to terrain
    frame), ``centers_m`` (of the circumscribed sphere) and ``tops_m``.
    """

    _TOPOLOGY_CACHE = 8
    _GAP_BATCH = 8

    def __init__(self, spec: RockFieldSpec, seed: int = 0) -> None:
        if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
            raise ValueError(f"terrain.seed = {seed!r}: must be an integer >= 0")
        self.spec = spec
        self.seed = int(seed)
        self.name = spec.name
        self.rock_count = n = spec.count
        half = 0.5 * spec.size_m
        # The draws, in this order, are the terrain: changing it changes every seeded terrain.
        rng = np.random.default_rng(self.seed)
        diameters = rock_sizes(rng, n, spec.d_min_m, spec.d_max_m, spec.alpha)
        xy = rng.uniform(-half, half, size=(n, 2))
        codes = np.array([SHAPES.index(s) for s in spec.shapes])
        kinds = codes[rng.integers(0, len(codes), size=n)]
        rotations = Rotation.random(n, rng=rng).as_matrix()

        centers = np.empty((n, 3))
        lo = np.empty((n, 3))
        hi = np.empty((n, 3))
        vertex_rows, axis_rows, edge_rows = [], [], []
        for kind, proto in enumerate(_prototypes()):
            ids = np.flatnonzero(kinds == kind)
            if len(ids) == 0:
                continue
            d = diameters[ids]
            rot_t = rotations[ids].transpose(0, 2, 1)
            rel = np.matmul(proto.poly.vertices * d[:, None, None], rot_t)
            z_lo, z_hi = rel[..., 2].min(axis=1), rel[..., 2].max(axis=1)
            centers[ids, :2] = xy[ids]
            centers[ids, 2] = -z_lo - spec.embed_fraction * (z_hi - z_lo)
            pts, count = _above_ground(rel + centers[ids, None, :], proto.edges)
            lo[ids], hi[ids] = pts.min(axis=1), pts.max(axis=1)
            vertex_rows.append((ids, pts, count))
            # Each rock's face axes with, precomputed because rocks do not move, the extent of
            # its cut vertex set along them.
            axes = np.matmul(proto.axes, rot_t)
            along = np.matmul(pts, axes.transpose(0, 2, 1))
            rows = np.concatenate([axes, along.min(axis=1)[..., None], along.max(axis=1)[..., None]], axis=2)
            axis_rows.append((ids, rows, np.full(len(ids), len(proto.axes))))
            # The cut rock's edge directions: its own, and along the cap, where a face crossing
            # z = 0 meets it, face normal x z.
            face_z = (rel[..., 2] + centers[ids, 2, None])[:, proto.face_vertices]
            crosses = (face_z.min(axis=2) < 0.0) & (face_z.max(axis=2) > 0.0)
            cap = np.stack([axes[..., 1], -axes[..., 0], np.zeros_like(axes[..., 0])], axis=2)
            cap_len = np.linalg.norm(cap, axis=2)
            cap_valid = crosses[:, proto.axis_faces].any(axis=2) & (cap_len > _PARALLEL_TOL)
            cap = cap / np.maximum(cap_len, _PARALLEL_TOL)[..., None]
            own = np.matmul(proto.edge_dirs, rot_t)
            edge_rows.append((ids, *_compact(np.concatenate([own, cap], axis=1), np.concatenate(
                [np.ones(own.shape[:2], dtype=bool), cap_valid], axis=1))))
        self._verts, self._vert_start, self._vert_count = _ragged(vertex_rows, n)
        self._axes, self._axis_start, self._axis_count = _ragged(axis_rows, n)
        self._edges, self._edge_start, self._edge_count = _ragged(edge_rows, n)
        self._lo, self._hi = lo, hi
        for name, arr in (("kinds", kinds), ("diameters_m", diameters), ("rotations", rotations),
                          ("centers_m", centers), ("tops_m", hi[:, 2].copy())):
            arr.setflags(write=False)
            setattr(self, name, arr)

        # Uniform grid on the rocks' centres, cells one largest rock wide, rocks listed cell by
        # cell so that a row of cells is one contiguous run of the list.
        self._cell = spec.d_max_m
        self._cells = nx = max(1, math.ceil(spec.size_m / self._cell))
        ij = np.clip(((centers[:, :2] + half) // self._cell).astype(np.intp), 0, nx - 1)
        cell_of = ij[:, 1] * nx + ij[:, 0]
        self._order = np.argsort(cell_of, kind="stable")
        self._cell_start = np.concatenate([[0], np.cumsum(np.bincount(cell_of, minlength=nx * nx))])
        self._reach = float(np.maximum(centers[:, :2] - lo[:, :2], hi[:, :2] - centers[:, :2]).max())
        # Highest rock top over each cell (a box no wider than a cell touches at most 2 x 2).
        self._cell_top = np.zeros((nx, nx))
        for corner_x in (lo, hi):
            for corner_y in (lo, hi):
                i = np.clip(((corner_x[:, 0] + half) // self._cell).astype(np.intp), 0, nx - 1)
                j = np.clip(((corner_y[:, 1] + half) // self._cell).astype(np.intp), 0, nx - 1)
                np.maximum.at(self._cell_top, (j, i), hi[:, 2])
        self._gap_cap_m = 0.5 * spec.d_min_m
        self._edge_margin_m = _EDGE_MARGIN * spec.d_min_m
        # The rock-field arguments of `contact.terrain_wrench` and `overlap.candidates`.
        self._field = (True, half, self._cell, self._cells, self._reach, self._order, self._cell_start, lo, hi,
                       self.centers_m, self.diameters_m)
        self._rocks: dict[int, ConvexPolyhedron] = {}
        self._pack_v0, self._pack_nv, self._pack_f0, self._pack_nf = (np.zeros(n, dtype=np.int64) for _ in range(4))
        self._pack_store = list(_NO_PACK[:6])
        self._pack_fill = (0, 0, 0)
        self._pack = (*self._pack_store, self._pack_v0, self._pack_nv, self._pack_f0, self._pack_nf)
        self._topologies: list[_HullTopology] = []

    def __repr__(self) -> str:
        return f"RockTerrain({self.name!r}, seed={self.seed}, {self.rock_count} rocks)"

    # --- the integrator's questions -------------------------------------------------------
    def elements(self, hull: ConvexPolyhedron) -> ContactElements:
        """Contact elements (eq. 8) of ``hull`` (terrain frame) with the ground and every rock
        it overlaps: the rocks whose bounding boxes overlap the hull's and whose separation
        (``gap``) is negative, each decomposed as ``geometry.polyhedron_contact_elements`` does
        (compiled, all rocks in one call: ``overlap.rocks_elements``)."""
        ground = ground_contact_elements(hull, GROUND_ID)
        ids = self._candidates(hull)
        if len(ids) == 0:
            return ground
        h = hull
        rocks = ContactElements(*rocks_elements(h._vertices, h._face_index, h._face_count, h._normals, h._offsets,
                                                ids, *self._packed(ids)))
        return ContactElements.concatenate([p for p in (ground, rocks) if len(p)])

    def wrench(self, hull: ConvexPolyhedron, state: NDArray[np.float64], params: ContactParams,
               spin: NDArray[np.float64] = _NO_SPIN) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The contact force and moment about the centre of mass on the rover in ``state``
        (13,) in a frame spinning at ``spin`` (rad/s), ``hull`` in body components:
        ``contact_wrench`` of ``elements`` of the placed hull, the integrator's question, in one
        compiled call (``contact.terrain_wrench``)."""
        force, moment, missing = _wrench(hull, state, spin, self._field, self._pack, params)
        if len(missing):
            force, moment, _ = _wrench(hull, state, spin, self._field, self._packed(missing), params)
        return force, moment

    def contact_points(self, hull: ConvexPolyhedron) -> NDArray[np.float64]:
        """The vertices (k, 3) of the overlaps of ``hull`` with the ground and the rocks: for a
        shallow overlap, the corners of the contact patches."""
        below = hull.clipped_by_halfspace(_UP, 0.0)
        parts = [np.zeros((0, 3)) if below is None else below.vertices]
        for k in self._candidates(hull):
            rock = self.rock(int(k))
            parts.append(overlap_vertices(hull._vertices, hull._face_index, hull._face_count, hull._normals,
                                          hull._offsets, rock._vertices, rock._face_index, rock._face_count,
                                          rock._normals, rock._offsets))
        return np.concatenate(parts)

    def _candidates(self, hull: ConvexPolyhedron) -> NDArray[np.int64]:
        """The rocks ``hull`` may overlap, every rock it overlaps among them
        (compiled: ``overlap.candidates``)."""
        return candidates(hull._vertices, hull._normals, hull._offsets, *self._field[1:])

    def gap(self, vertices: NDArray[np.float64]) -> float:
        """Signed separation (m) of the rover's convex hull from the terrain, capped at
        ``d_min / 2``: ``min(cap, lowest vertex z, min over rocks of h_k)``.

        ``h_k`` is the separating-axis value of the rover and rock ``k``, made cheap (see the
        module docstring): continuous in the pose and negative exactly when the two overlap.
        Beyond the cap the integrator needs only the sign, and the cap keeps rocks farther
        than that out of the computation.
        """
        V = np.ascontiguousarray(vertices, dtype=float)
        topo = self._topology(V)
        return float(terrain_gap(V, topo.faces, topo.fans, topo.edges, self._gap_cap_m, 0.5 * self.spec.size_m,
                                 self._cell, self._cells, self._reach, self._order, self._cell_start, self._cell_top,
                                 self._lo, self._hi, self.centers_m, self.diameters_m, self._verts, self._vert_start,
                                 self._vert_count, self._axes, self._axis_start, self._axis_count, self._edges,
                                 self._edge_start, self._edge_count, self._edge_margin_m, _PARALLEL_TOL,
                                 self._GAP_BATCH))

    def surface_height(self, x_m: float, y_m: float) -> float:
        """Height of the terrain's top surface over (x, y) (m): the highest rock there, else 0."""
        point = np.array([x_m, y_m, 0.0])
        top = 0.0
        # A small margin keeps rocks whose box the vertical line only grazes.
        for k in self._near(point, point + [0.0, 0.0, math.inf], 1e-12):
            proto = _prototypes()[self.kinds[k]]
            normals = proto.poly.normals @ self.rotations[k].T
            room = self.diameters_m[k] * proto.poly.offsets + normals @ self.centers_m[k] - normals[:, :2] @ point[:2]
            up, down = normals[:, 2] > 1e-12, normals[:, 2] < -1e-12
            upper = (room[up] / normals[up, 2]).min()
            lower = (room[down] / normals[down, 2]).max()
            # Slack for rounding: over a vertex or an edge the line only grazes the rock.
            if lower <= upper + 1e-12 and np.all(room[~(up | down)] >= -1e-12):
                top = max(top, float(upper))
        return top

    def top_height_near(self, x_m: float, y_m: float, radius_m: float) -> float:
        """An upper bound (m) of the terrain height within ``radius_m`` of (x, y), horizontally:
        the highest rock top over the grid cells that the square around that disc touches."""
        return self._top_over(x_m - radius_m, x_m + radius_m, y_m - radius_m, y_m + radius_m)

    def _top_over(self, x0: float, x1: float, y0: float, y1: float) -> float:
        """The highest rock top (m, at least 0) over the grid cells the box [x0, x1] x [y0, y1]
        touches: an upper bound of the terrain height over it."""
        return float(top_over(x0, x1, y0, y1, 0.5 * self.spec.size_m, self._cell, self._cells, self._cell_top))

    def rock(self, k: int) -> ConvexPolyhedron:
        """Rock ``k`` cut to its part above the ground (terrain frame).

        Built on first use and kept: building all of them would cost seconds on the finest
        terrain, and a hop touches a few dozen.
        """
        poly = self._rocks.get(k)
        if poly is None:
            proto = _prototypes()[self.kinds[k]]
            d = self.diameters_m[k]
            scaled = ConvexPolyhedron(proto.poly.vertices * d, proto.faces, proto.poly.normals, proto.poly.offsets * d)
            poly = scaled.transformed(self.rotations[k], self.centers_m[k]).clipped_by_halfspace(-_UP, 0.0)
            self._rocks[k] = poly
        return poly

    def _packed(self, ids) -> tuple[NDArray, ...]:
        """The cut rocks as ``overlap.rocks_elements`` reads them, ``ids`` among them: vertices,
        face vertex indices, face starts and counts, normals, offsets, and per rock its first
        vertex, vertex count, first face and face count. Rocks are added as they are first
        touched, at the end of arrays that double in size when full (the rows past the last
        rock are unused)."""
        for k in ids:
            if self._pack_nv[k] == 0:
                self._pack_rock(int(k))
        return self._pack

    def _pack_rock(self, k: int) -> None:
        poly = self.rock(k)
        V, N, O = poly._vertices, poly._normals, poly._offsets
        count = poly._face_count.astype(np.int64)
        index = np.concatenate([row[:c] for row, c in zip(poly._face_index, count)]).astype(np.int64)
        fill = self._pack_fill
        need = (fill[0] + len(V), fill[1] + len(index), fill[2] + len(N))
        store = self._pack_store
        if any(n > len(a) for n, a in zip(need, (store[0], store[1], store[2]))):
            grown = []
            for a, used, n in zip(store, (fill[0], fill[1], fill[2], fill[2], fill[2], fill[2]),
                                  (need[0], need[1], need[2], need[2], need[2], need[2])):
                bigger = np.zeros((max(2 * len(a), n, 64),) + a.shape[1:], dtype=a.dtype)
                bigger[:used] = a[:used]
                grown.append(bigger)
            store = self._pack_store = grown
        pV, p_idx, p_fstart, p_fcount, pN, pO = store
        pV[fill[0]:need[0]] = V
        p_idx[fill[1]:need[1]] = index
        p_fstart[fill[2]:need[2]] = fill[1] + np.concatenate([[0], np.cumsum(count)[:-1]])
        p_fcount[fill[2]:need[2]] = count
        pN[fill[2]:need[2]] = N
        pO[fill[2]:need[2]] = O
        self._pack_v0[k], self._pack_f0[k], self._pack_nf[k] = fill[0], fill[2], len(N)
        self._pack_nv[k] = len(V)
        self._pack_fill = need
        self._pack = (*store, self._pack_v0, self._pack_nv, self._pack_f0, self._pack_nf)

    # --- internals ------------------------------------------------------------------------
    def _near(self, lo: NDArray[np.float64], hi: NDArray[np.float64], margin: float) -> NDArray[np.int64]:
        """Rocks whose bounding box comes closer than ``margin`` (m, may be negative) to the
        box [lo, hi] along each axis. Looks only at the grid cells around the box."""
        return near_rocks(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float), float(margin),
                          0.5 * self.spec.size_m, self._cell, self._cells, self._reach, self._order,
                          self._cell_start, self._lo, self._hi)

    def _topology(self, V: NDArray[np.float64]) -> _HullTopology:
        """The hull topology of the rover vertices ``V`` (found once per rover, then recognised)."""
        for topo in self._topologies:
            if topo.gram.shape[0] == len(V) and gram_matches(V, topo.gram, 1e-9):
                return topo
        topo = _HullTopology.of(V)
        self._topologies = [topo, *self._topologies[: self._TOPOLOGY_CACHE - 1]]
        return topo


def make_terrain(preset: str, seed: int = 0, *, size_m: float = 2.0, alpha: float = 1.0,
                 embed_fraction: float = DEFAULT_EMBED_FRACTION, d_min_m: float = 0.0,
                 d_max_m: float = 0.0, shapes: tuple[str, ...] = SHAPES) -> FlatTerrain | RockTerrain:
    """The terrain named ``preset`` (a key of ``PRESETS``), rocks drawn with ``seed``.

    The other arguments are the config keys ``terrain.<name>`` and apply to rock presets;
    ``d_min_m`` / ``d_max_m`` of 0 take the preset's bin. Bad values raise ``ValueError``
    naming the key.
    """
    if preset not in PRESETS:
        raise ValueError(f"terrain.preset = {preset!r}: unknown preset (available: {', '.join(PRESETS)})")
    bin_m = PRESETS[preset]
    if bin_m is None:
        return FlatTerrain()
    spec = RockFieldSpec(d_min_m=d_min_m or bin_m[0], d_max_m=d_max_m or bin_m[1], alpha=alpha,
                         size_m=size_m, embed_fraction=embed_fraction, shapes=shapes, name=preset)
    return RockTerrain(spec, seed)


# --- meshes ---------------------------------------------------------------------------------

MESH_FORMATS = ("stl", "obj", "glb")


def _triangles_above_ground(tri: NDArray[np.float64]) -> NDArray[np.float64]:
    """Triangles (T, 3, 3) cut to ``z >= 0``, orientation kept: a triangle with one vertex
    below becomes two, with two below one, with all three below none."""
    above = tri[..., 2] >= 0.0
    n_above = above.sum(axis=1)
    mixed = (n_above == 1) | (n_above == 2)
    t, up, n = tri[mixed], above[mixed], n_above[mixed]
    # Roll each triangle so that its odd one out (the vertex alone on its side of z = 0) comes first.
    lone = np.where(n == 1, np.argmax(up, axis=1), np.argmin(up, axis=1))
    t = np.take_along_axis(t, ((lone[:, None] + np.arange(3)) % 3)[..., None], axis=1)
    a, b, c = t[:, 0], t[:, 1], t[:, 2]
    ab = a + (a[:, 2] / (a[:, 2] - b[:, 2]))[:, None] * (b - a)
    ac = a + (a[:, 2] / (a[:, 2] - c[:, 2]))[:, None] * (c - a)
    one, two = n == 1, n == 2
    return np.concatenate([tri[n_above == 3],
                           np.stack([a, ab, ac], axis=1)[one],
                           np.stack([ab, b, c], axis=1)[two],
                           np.stack([ab, c, ac], axis=1)[two]])


def terrain_mesh(terrain: FlatTerrain | RockTerrain, ground_size_m: float | None = None) -> trimesh.Trimesh:
    """The terrain's surface as one ``trimesh.Trimesh`` (terrain frame, metres): the ground
    square (side ``ground_size_m``, default the rock field's side or 2 m) and every rock's
    part above it. Rocks where they overlap are not merged; the parts are separate shells."""
    import trimesh  # only meshes need it, and it is slow to import

    spec = getattr(terrain, "spec", None)
    half = 0.5 * (ground_size_m or (spec.size_m if spec is not None else 2.0))
    parts = [np.array([[[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0]],
                       [[-half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]]])]
    for kind, proto in enumerate(_prototypes() if spec is not None else ()):
        ids = np.flatnonzero(terrain.kinds == kind)
        world = (np.matmul(proto.poly.vertices * terrain.diameters_m[ids, None, None],
                           terrain.rotations[ids].transpose(0, 2, 1)) + terrain.centers_m[ids, None, :])
        parts.append(_triangles_above_ground(world[:, proto.triangles].reshape(-1, 3, 3)))
    soup = np.concatenate(parts)
    mesh = trimesh.Trimesh(vertices=soup.reshape(-1, 3), faces=np.arange(3 * len(soup)).reshape(-1, 3), process=False)
    mesh.merge_vertices()
    return mesh


def export_terrain_mesh(terrain: FlatTerrain | RockTerrain, path: str | pathlib.Path) -> trimesh.Trimesh:
    """Write ``terrain_mesh(terrain)`` to ``path``; the suffix picks the format (``MESH_FORMATS``).
    Returns the mesh."""
    path = pathlib.Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in MESH_FORMATS:
        raise ValueError(f"{path}: unsupported mesh format {path.suffix!r} (use .stl, .obj or .glb)")
    mesh = terrain_mesh(terrain)
    mesh.export(str(path), file_type=fmt)
    return mesh


# --- placing the rover ---------------------------------------------------------------------

def settled_state(scenario_or_simulation, x_m: float, y_m: float, yaw_rad: float = 0.0, *,
                  drop_m: float = 0.0, max_time_s: float = 3000.0, dynamic: bool = False) -> NDArray[np.float64]:
    """The rover at rest on the terrain at (x, y), turned by ``yaw`` about +z: state (13,).

    ``scenario_or_simulation``: a ``scenario.Scenario`` or a ``simulate.HopSimulation``.

    1. The rover, level, is lowered until its hull is ``drop_m`` above the first terrain body
       under it (stepping down by the gap, which never exceeds the true distance).
    2. It tips onto the bodies that will hold it. By default quasi-statically
       (``_tip_to_rest``): it turns about its support, a point or an edge, the way gravity
       pulls it until it touches something new, and again, until its centre of mass is over
       the polygon of its supports. That is the path of a slow tip with friction holding the
       supports, with no bounce: the paper places its rover at rest, and how it came to rest is
       not part of its study. With ``dynamic=True``, or if the quasi-static path finds no rest
       (a support that friction cannot hold, no next contact, too many pivots), the rover is
       released at rest, where that path ended or else where it was lowered, and integrated
       with the model as it is (``HopSimulation.settle``) until at rest in contact by the
       hop's rest test (``hop.settle_speed_m_s`` for ``hop.settle_time_s``).
    3. The pose is finished statically: height and tilt are adjusted until the springs
       (eq. 8) carry the weight with no tilting moment. (Integrating that last part would
       take minutes: eq. 9 scales the damping with the depth, here a fraction of a
       millimetre, and barely damps the small bounce left on the rocks.)

    The state returned is at rest in the frame (``dynamics.at_rest``: zero velocity, the shell
    turning with a spinning frame). Friction holds the rover there (its
    tangential load is below ``mu`` times the normal load); the regularised friction of
    eq. 11 does not hold it quite still but lets it creep at ``v_eps F_t / (2 mu F_n)``.

    Raises ``ValueError`` naming ``start.x_m`` / ``start.y_m`` / ``start.yaw_rad`` for a
    position off the terrain (the hull must fit on the plane) or a non-finite value, and
    ``simulate.SimulationError`` if the dynamic settle is not at rest after ``max_time_s``.
    """
    sim = getattr(scenario_or_simulation, "simulation", scenario_or_simulation)
    state = placed_state(sim, x_m, y_m, yaw_rad, drop_m, pressed=False)
    if not dynamic and drop_m == 0.0:
        tipped = _tip_to_rest(sim, state)
        if tipped is not None:
            static = _static_pose(sim, tipped)
            # _static_pose returns states at rest in the frame (its poses go through at_rest).
            if static is not tipped and _held_by_friction(sim, static):
                return static
            # Released where the quasi-static path ended, on the supports it found.
            state = at_rest(tipped, sim.gravity)
    return _static_pose(sim, at_rest(sim.settle(state, max_time_s), sim.gravity))


def placed_state(scenario_or_simulation, x_m: float, y_m: float, yaw_rad: float = 0.0,
                 clearance_m: float = 0.0, *, pressed: bool = True) -> NDArray[np.float64]:
    """The rover level at (x, y), turned by ``yaw`` about +z, at rest, lowered until its hull
    is ``clearance_m`` above the first terrain body under it (``start.placement = placed``;
    step 1 of ``settled_state``): state (13,). With no clearance and ``pressed``, it is then
    pressed in, level, until the springs carry its weight (on flat ground: the resting
    state); nothing balances the moment of that load about the centre of mass, so on rocks
    it starts to tip as the brake starts. (Merely touching, with nothing pressed in, the
    rover would bounce on the elastic layer at nanometres with next to no damping, eq. 9,
    and the integrator would chatter between contact start and end.)

    Raises ``ValueError`` naming ``start.x_m`` / ``start.y_m`` / ``start.yaw_rad`` /
    ``start.clearance_m`` for a position off the terrain (the hull must fit on the plane) or a
    non-finite value."""
    sim = getattr(scenario_or_simulation, "simulation", scenario_or_simulation)
    terrain = sim.terrain
    radius = sim.hull_radius_m
    if not (_is_number(clearance_m) and math.isfinite(clearance_m) and clearance_m >= 0.0):
        raise ValueError(f"start.clearance_m = {clearance_m!r}: must be a finite number >= 0")
    for key, value in (("start.x_m", x_m), ("start.y_m", y_m), ("start.yaw_rad", yaw_rad)):
        if not (_is_number(value) and math.isfinite(value)):
            raise ValueError(f"{key} = {value!r}: must be a finite number")
    spec = getattr(terrain, "spec", None)
    if spec is not None:
        limit = 0.5 * spec.size_m - radius
        for key, value in (("start.x_m", x_m), ("start.y_m", y_m)):
            if abs(value) > limit:
                raise ValueError(f"{key} = {value!r}: off the terrain; the rover (hull radius "
                                 f"{radius:.3f} m) fits on the {spec.size_m:g} m plane for |{key}| <= {limit:.3f}")
    q = quat_from_rotvec([0.0, 0.0, yaw_rad])
    low = float((sim.model.hull_vertices @ rotation_matrix(q).T)[:, 2].min())
    state = np.zeros(STATE_SIZE)
    state[0:3] = (x_m, y_m, terrain.top_height_near(x_m, y_m, radius) - low + clearance_m)
    state[6:10] = q
    for _ in range(_LOWERING_STEPS):
        gap = sim.gap(state)
        if gap - clearance_m <= _LOWERING_TOL_M:
            break
        state[2] -= gap - clearance_m
    if pressed and clearance_m == 0.0:
        loaded = _pressed(sim, state)
        state = state if loaded is None else loaded
    return at_rest(state, sim.gravity)


def _held_by_friction(sim, state: NDArray[np.float64]) -> bool:
    """Whether friction can hold the springs' load at ``state``, taken at rest in the frame:
    its horizontal part below ``mu`` times its vertical part (at rest the springs alone act;
    friction must cancel the horizontal part)."""
    force = sim.contact_state(at_rest(state, sim.gravity))[1]
    return bool(np.hypot(force[0], force[1]) < sim.contact.friction_mu * force[2])


def _tip_to_rest(sim, state: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """The rover of ``state`` (just touching the terrain, at rest) tipped quasi-statically
    onto supports that hold it, or ``None`` if that path ends nowhere (see ``settled_state``).

    Each step reads the supports: the corners of the contact patches of the rover's hull,
    grown about its centre of mass until each face has moved out by at least
    ``_PROBE_DEPTH_M`` (so that contacts on the rover's sides count, and pivots left
    ``_PIVOT_LIFT_M`` clear do too). If the centre of mass, seen from above (gravity along -z),
    is inside their convex hull by more than ``_PIVOT_TOL_M``, the rover rests. Otherwise it
    pivots about the point of that hull nearest the centre of mass (about the support there,
    or about the hull edge there), the way that lowers the centre of mass, with the pivot
    lifted ``_PIVOT_LIFT_M`` so that it reads as clear. It turns by the smallest angle at which
    the gap closes: stepping by ``_PIVOT_STEP_RAD``, then bisecting down to ``_PIVOT_TOL_M`` of
    motion.
    """
    hull_vertices = sim.model.hull_vertices
    grow = 1.0 + _PROBE_DEPTH_M / float(sim.hull.offsets.min())
    h = sim.hull
    probe = ConvexPolyhedron._trusted(h.vertices * grow, h._face_index, h._face_count, h.normals, h.offsets * grow)
    for _ in range(_PIVOTS):
        supports = sim.terrain.contact_points(probe.transformed(rotation_matrix(state[6:10]), state[0:3]))
        if len(supports) == 0:
            return None
        pivot = _pivot(state[0:3], supports)
        if pivot is None:
            return state
        point, axis = pivot
        point = point + _PIVOT_LIFT_M * _UP
        lifted = state.copy()
        lifted[2] += _PIVOT_LIFT_M
        base = Rotation.from_quat(lifted[6:10])
        arm = lifted[0:3] - point
        reach = float(np.linalg.norm(np.cross(hull_vertices @ base.as_matrix().T + arm, axis), axis=1).max())

        def turned(phi: float) -> NDArray[np.float64]:
            turn = Rotation.from_rotvec(phi * axis)
            out = lifted.copy()
            out[0:3] = point + turn.apply(arm)
            out[6:10] = (turn * base).as_quat()
            return out

        lo, hi = 0.0, None
        while lo < _PIVOT_MAX_RAD:
            phi = min(lo + _PIVOT_STEP_RAD, _PIVOT_MAX_RAD)
            if sim.gap(turned(phi)) < 0.0:
                hi = phi
                break
            lo = phi
        if hi is None:
            return None
        while (hi - lo) * reach > _PIVOT_TOL_M:
            mid = 0.5 * (lo + hi)
            if sim.gap(turned(mid)) < 0.0:
                hi = mid
            else:
                lo = mid
        state = turned(lo)
    return None


def _pivot(com: NDArray[np.float64], supports: NDArray[np.float64]):
    """``None`` if ``com`` is over the convex hull of ``supports`` (k, 3) seen from above;
    else ``(point, unit axis)``: the line through the hull's nearest point to ``com`` about
    which gravity (along -z) turns the rover, along the hull edge there or, at a hull corner,
    horizontal and square to the corner-to-``com`` direction."""
    xy = supports[:, :2]
    c = com[:2]
    ring = _ring(xy)
    if len(ring) >= 3:
        a, b = xy[ring], xy[np.roll(ring, -1)]
        edge = b - a
        rel = c - a
        inside = (edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0]) / np.linalg.norm(edge, axis=1)
        if inside.min() > _PIVOT_TOL_M:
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
        axis = _unit(q - p)
        point = p
    else:
        point = p if t == 0.0 else q
        away = np.array([c[0] - point[0], c[1] - point[1], 0.0])
        axis = np.cross(_UP, away)
        size = np.linalg.norm(axis)
        axis = axis / size if size > 0.0 else np.array([1.0, 0.0, 0.0])
    # Turn the way that lowers the centre of mass: d(com_z)/dphi = (axis x (com - point))_z < 0.
    if np.cross(axis, com - point)[2] > 0.0:
        axis = -axis
    return point, axis


def _ring(xy: NDArray[np.float64]) -> NDArray[np.intp]:
    """Indices of the convex hull of points ``xy`` (k, 2), counter-clockwise; for points that
    span no area, the two extremes along their spread (or one index for a single point)."""
    spread = xy - xy.mean(axis=0)
    if len(xy) >= 3:
        sv = np.linalg.svd(spread, compute_uv=False)
        if sv[1] > 1e-9 * max(sv[0], 1e-300) and sv[1] > _PIVOT_TOL_M:
            try:
                return ConvexHull(xy).vertices
            except QhullError:
                pass
    if len(xy) == 1 or np.abs(spread).max() <= _PIVOT_TOL_M:
        return np.array([0])
    direction = np.linalg.svd(spread, full_matrices=False)[2][0]
    along = spread @ direction
    return np.array([int(np.argmin(along)), int(np.argmax(along))])


def _static_pose(sim, rest: NDArray[np.float64]) -> NDArray[np.float64]:
    """``rest`` moved in height and tilted about the centre of mass (x, y and yaw are held by
    friction) to where the spring forces of the elements (eq. 8; with no motion, damping and
    friction vanish) balance the weight and exert no tilting moment. ``rest`` itself if that
    pose is not found nearby or no longer touches the terrain."""
    weight = sim.model.mass_kg * float(effective_acceleration(sim.gravity, rest[0:3])[2])
    scale = abs(weight)
    rot = Rotation.from_quat(rest[6:10])

    def pose(p):
        out = rest.copy()
        out[2] += p[0] * _HEIGHT_STEP_M
        out[6:10] = (Rotation.from_rotvec([p[1] * _TILT_STEP_RAD, p[2] * _TILT_STEP_RAD, 0.0]) * rot).as_quat()
        return at_rest(out, sim.gravity)

    def residual(p):
        _, force, moment, _, _ = sim.contact_state(pose(p))
        return [(force[2] + weight) / scale, moment[0] / (scale * sim.hull_radius_m),
                moment[1] / (scale * sim.hull_radius_m)]

    # First the height alone, where the springs carry the weight, a start from which the full
    # search converges: pressed just into a rock's tip, a rover feels almost nothing, and a
    # Newton step from there overshoots.
    pressed = _pressed(sim, rest)
    if pressed is None:
        return rest
    dz = (pressed[2] - rest[2]) / _HEIGHT_STEP_M
    solution = root(residual, np.array([dz, 0.0, 0.0]), method="hybr")
    if not (solution.success and np.abs(solution.x).max() < _STATIC_REACH
            and np.abs(residual(solution.x)).max() < _STATIC_RESIDUAL):
        return rest
    static = pose(solution.x)
    return static if sim.gap(static) < 0.0 else rest


def _pressed(sim, state: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """``state`` at rest (``dynamics.at_rest``) moved along z, attitude held, to where the
    vertical load of the springs (eq. 8) carries the weight (it grows with the depth); ``None``
    if no such height is found within 2^60 nm of it."""
    weight = sim.model.mass_kg * float(effective_acceleration(sim.gravity, state[0:3])[2])

    still = at_rest(state, sim.gravity)

    def lift(dz):
        moved = still.copy()
        moved[2] += dz
        return (sim.contact_state(moved)[1][2] + weight) / abs(weight)

    step, start = 1e-9, lift(0.0)
    side = -1.0 if start < 0.0 else 1.0
    for _ in range(60):
        if (lift(side * step) > 0.0) != (start > 0.0):
            break
        step *= 2.0
    else:
        return None
    out = still.copy()
    out[2] += brentq(lift, 0.0, side * step, xtol=1e-12) if start != 0.0 else 0.0
    return out
