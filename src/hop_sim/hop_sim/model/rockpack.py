"""A drawn rock field packed into the flat per-rock arrays its compiled queries read.

``terrain.RockTerrain`` keeps, per rock, the cut rock's vertices, its face axes with its extent
along them and its edge directions (``pack_rocks``), in ragged arrays (``ragged``: all rocks'
rows in one array, with each rock's start and count) that the kernels of ``separation.py``
read. The rock shapes (``prototypes``, the shapes of ``rockfield.SHAPES`` at unit size) carry
what the separation test needs of them; ``HullTopology`` is the same for the rover's hull,
found once from its vertices and recognised again after it moves.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from hop_sim.model.geometry import ConvexPolyhedron, cross, unit
from hop_sim.model.rockfield import SPHERE_SUBDIVISIONS

__all__ = ["PARALLEL_TOL", "HullTopology", "PackedRocks", "Prototype", "above_ground", "compact", "pack_rocks",
           "prototypes", "ragged"]

# Edge-pair axes of the separation test: edges this close to parallel (|unit cross| below this)
# are skipped. They span no face of the Minkowski difference wider than this times the edge
# length, so skipping them moves the separation by under 1e-12 m.
PARALLEL_TOL = 1e-12


def _face_edges(faces) -> NDArray[np.intp]:
    """(E, 2) the polygon edges of ``faces`` as sorted vertex pairs, each once."""
    pairs = np.concatenate([np.column_stack([f, np.roll(f, -1)]) for f in faces])
    return np.unique(np.sort(pairs, axis=1), axis=0)


def _direction_classes(dirs: NDArray[np.float64]) -> NDArray[np.intp]:
    """Indices of one unit vector per class of (anti)parallel ones."""
    kept: list[int] = []
    for i, d in enumerate(dirs):
        if all(np.linalg.norm(cross(d, dirs[j])) > PARALLEL_TOL for j in kept):
            kept.append(i)
    return np.array(kept, dtype=np.intp)


@dataclass(frozen=True, eq=False)
class Prototype:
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
    def of(cls, poly: ConvexPolyhedron) -> Prototype:
        faces = poly.faces
        edges = _face_edges(faces)
        dirs = unit(poly.vertices[edges[:, 1]] - poly.vertices[edges[:, 0]])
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
def prototypes() -> tuple[Prototype, ...]:
    """The shapes of ``SHAPES``, in that order, at unit circumscribed diameter."""
    solids = (
        ConvexPolyhedron.geodesic_sphere(1.0, SPHERE_SUBDIVISIONS),
        ConvexPolyhedron.tetrahedron(1.0),
        ConvexPolyhedron.cube(1.0 / math.sqrt(3.0)),  # edge a has circumscribed diameter a sqrt(3)
        ConvexPolyhedron.octahedron(1.0),
        ConvexPolyhedron.dodecahedron(1.0),
        ConvexPolyhedron.icosahedron(1.0),
    )
    return tuple(Prototype.of(s) for s in solids)


def ragged(groups: list[tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.intp]]],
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


def above_ground(world: NDArray[np.float64], edges: NDArray[np.intp]):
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
    return compact(np.concatenate([world, points], axis=1), np.concatenate([z >= 0.0, crossing], axis=1))


def compact(candidates: NDArray[np.float64], valid: NDArray[np.bool_]):
    """Rows (g, W, ...) of the ``valid`` entries of ``candidates`` (g, C, ...), in order, each
    padded by repeating its first entry; and their counts (g,)."""
    count = valid.sum(axis=1)
    order = np.argsort(~valid, axis=1, kind="stable")[:, : count.max()]
    rows = np.take_along_axis(candidates, order.reshape(order.shape + (1,) * (candidates.ndim - 2)), axis=1)
    pad = np.arange(rows.shape[1]) >= count[:, None]
    return np.where(pad.reshape(pad.shape + (1,) * (rows.ndim - 2)), rows[:, :1], rows), count


@dataclass(frozen=True, eq=False)
class HullTopology:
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
    def of(cls, vertices: NDArray[np.float64]) -> HullTopology:
        """The topology of ``vertices`` (n, 3), in their own numbering only: the hull's faces,
        each from its lowest vertex row on (still counter-clockwise) and in order of their rows,
        then the edges and fans from those. The hull's own numbering and face order follow the
        pose the vertices are seen at; this does not, so that every gap of the rover is computed
        in the same order whichever pose its topology was first found at."""
        poly = ConvexPolyhedron.from_vertices(vertices)
        # from_vertices keeps the hull's vertices only, copied: find each one's row.
        row = np.array([np.flatnonzero((vertices == p).all(axis=1))[0] for p in poly.vertices])
        polygons = [row[np.asarray(f)] for f in poly.faces]
        polygons = sorted((np.roll(f, -int(np.argmin(f))) for f in polygons), key=tuple)
        faces = np.array([f[[0, len(f) // 3, 2 * len(f) // 3]] for f in polygons])
        edges = _face_edges(polygons)
        dirs = unit(vertices[edges[:, 1]] - vertices[edges[:, 0]])
        around = [[f for f, face in enumerate(polygons) if set(e) <= set(face)] for e in edges]
        around += [[f for f, face in enumerate(polygons) if v in face] for v in sorted(row)]
        width = max(len(a) for a in around)
        fans = np.array([a + [a[0]] * (width - len(a)) for a in around])
        centred = vertices - vertices.mean(axis=0)
        return cls(centred @ centred.T, faces, edges[_direction_classes(dirs)], fans)


class PackedRocks(NamedTuple):
    """The rocks of a field, cut to ``z >= 0``, as ``pack_rocks`` packs them (terrain frame,
    metres): centres of the circumscribed spheres (n, 3), bounding boxes ``lo`` / ``hi``
    (n, 3), and three ragged arrays (entries, start (n,), count (n,)): the cut vertices
    (3 columns), the face axes (rows ``x, y, z, lo, hi``: unit axis and the cut rock's extent
    along it) and the edge directions, its own and along the cap, where a face crossing
    ``z = 0`` meets it."""

    centers: NDArray[np.float64]
    lo: NDArray[np.float64]
    hi: NDArray[np.float64]
    verts: tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]
    axes: tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]
    edges: tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]


def pack_rocks(diameters: NDArray[np.float64], xy: NDArray[np.float64], kinds: NDArray[np.intp],
               rotations: NDArray[np.float64], embed_fraction: float) -> PackedRocks:
    """The rocks of sizes ``diameters`` (n,), centred over ``xy`` (n, 2), of shapes ``kinds``
    (indices into ``prototypes()``), turned by ``rotations`` (n, 3, 3, body to terrain frame),
    each sunk until ``embed_fraction`` of its height is below the ground, cut to ``z >= 0``
    and packed (``PackedRocks``)."""
    n = len(diameters)
    centers = np.empty((n, 3))
    lo = np.empty((n, 3))
    hi = np.empty((n, 3))
    vertex_rows, axis_rows, edge_rows = [], [], []
    for kind, proto in enumerate(prototypes()):
        ids = np.flatnonzero(kinds == kind)
        if len(ids) == 0:
            continue
        d = diameters[ids]
        rot_t = rotations[ids].transpose(0, 2, 1)
        rel = np.matmul(proto.poly.vertices * d[:, None, None], rot_t)
        z_lo, z_hi = rel[..., 2].min(axis=1), rel[..., 2].max(axis=1)
        centers[ids, :2] = xy[ids]
        centers[ids, 2] = -z_lo - embed_fraction * (z_hi - z_lo)
        pts, count = above_ground(rel + centers[ids, None, :], proto.edges)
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
        cap_valid = crosses[:, proto.axis_faces].any(axis=2) & (cap_len > PARALLEL_TOL)
        cap = cap / np.maximum(cap_len, PARALLEL_TOL)[..., None]
        own = np.matmul(proto.edge_dirs, rot_t)
        edge_rows.append((ids, *compact(np.concatenate([own, cap], axis=1), np.concatenate(
            [np.ones(own.shape[:2], dtype=bool), cap_valid], axis=1))))
    return PackedRocks(centers, lo, hi, ragged(vertex_rows, n), ragged(axis_rows, n), ragged(edge_rows, n))
