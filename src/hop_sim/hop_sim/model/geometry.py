"""Convex polyhedra and the exact decomposition of their overlap into contact elements.

This is the geometric half of the polygonal elastic-foundation contact of paper §1.2 (the
Hippmann 2004 polygonal contact model as used by Zhang et al. 2021): it turns the overlap of
the rover with a terrain body into contact elements ``k`` with an area ``A_k`` and a
penetration ``u_nk`` (eq. 8), plus the element centre and normal needed by eqs. 9-14
(``contact.py``). The elements come from exact polygon clipping of the meshes, never from a
grid of sample points.

Construction, for a rover polyhedron P and a convex terrain body B (the ground half-space
``z <= 0`` or a rock polyhedron), all in the terrain frame:

1. The overlap ``I = P ∩ B`` is a convex polyhedron, obtained by clipping one of them by the
   face planes of the other (``clipped_by_halfspace``).
2. Contact normal ``n``: the normalised sum of (area x outward normal) over the faces of ``I``
   that lie on B's surface, i.e. the part of B's surface inside P. For the ground it is
   exactly +z. Because ``I`` is closed, the same vector is minus the sum over the part of P's
   surface inside B, so ``n`` points out of B into P: the direction the force pushes the
   rover. If the sum vanishes (one body entirely inside the other) the fallback is the
   direction from B's centroid to P's centroid (+z for the ground).
3. The faces of ``I`` split into "bottom" (face normal . n < 0) and "top" (> 0); faces with
   ``|normal . n| <= VERTICAL_TOL`` are parallel to ``n``, have no projected area and bound no
   column. Seen along ``n`` the bottom faces tile the shadow of ``I`` and so do the top faces
   (``I`` is convex: every line along ``n`` through it enters through one bottom face and
   leaves through one top face).
4. Every bottom polygon is intersected with every top polygon in the plane normal to ``n``
   (Sutherland-Hodgman clipping of convex polygons). Each non-empty cell is one element:
   ``A_k`` its area, ``u_k`` the height of the top face minus the height of the bottom face
   at the cell centroid, ``c_k`` the centroid at mid-height between the two faces, normal
   ``n``. When one side has a single face its shadow is the whole shadow, and the cells are
   the other side's polygons unclipped.

Properties:

- Volume. Over a cell both faces are planes, so the column height is an affine function of
  the position and its integral is area x (height at the centroid). The cells tile the
  shadow of ``I``, hence ``sum_k A_k u_k = vol(I)`` exactly (to rounding), and the summed
  spring force of eq. 8 is ``c_l vol(I) n``.
- Continuity in the pose. ``I``, its face polygons and (away from the cases below) ``n`` move
  continuously with the pose; the cells are intersections of continuously moving convex
  polygons, so their areas, centroids and heights move continuously, and a cell appears or
  disappears only with zero area (two shadows starting to overlap, a new face of ``I``
  growing from nothing, a face turning from bottom to top through edge-on). So every element
  sum weighted by area is continuous. Where ``n`` itself can jump: when a face of P is
  coplanar with a face of B with the same outward normal (the face of ``I`` then belongs to
  both surfaces), and at the centroid fallback of step 2. Dropping edge-on faces changes the
  volume by at most ``VERTICAL_TOL`` x (face area) x (depth).

The ground (``ground_contact_elements``) has a fast path: when no up-facing face of P dips
below ``z = 0`` (up to ``GROUND_SLIVER_TOL``) the only top face of ``I`` is the cap on ``z = 0``, which covers the whole
shadow, so the elements are simply P's down-facing faces clipped at ``z <= 0``, with ``u`` the
depth at their projected centroid. Otherwise (a nearly flat rover pressed deeper than its
tilt lifts its side faces, a rover tilted onto an edge, a buried rover) the general
construction above runs with ``n = +z``.

Both bodies' constructions run as compiled kernels (``overlap.ground_elements`` for the
ground, ``overlap.pair_elements`` for a rock); the array code here serves
``clipped_by_halfspace``, which builds the cut rocks and the contact patches.

Polygons are handled as padded arrays ``(N, M, D)``: a polygon with fewer than ``M`` vertices
repeats its last vertex. The repeats are zero-length edges, which change no area, centroid or
clipping result, so batches of polygons of different sizes are processed without loops.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError

# A face of the overlap with ``|normal . n| <= VERTICAL_TOL`` counts as parallel to the contact
# normal: its shadow along ``n`` has no area, so it bounds no column.
from hop_sim.errors import HopError
from hop_sim.model.overlap import VERTICAL_TOL, ground_elements, ground_outlined, pair_elements, place

__all__ = [
    "COPLANAR_TOL",
    "VERTICAL_TOL",
    "ContactElements",
    "ConvexPolyhedron",
    "GeometryError",
    "cross",
    "ground_contact_elements",
    "polyhedron_contact_elements",
    "unit",
]

#: Two adjacent hull triangles are one polygon face when their unit normals differ by at most
#: this and their plane offsets by at most this times the body's size (max distance of a
#: vertex from the vertex mean). Qhull merges facets that are coplanar to rounding; this is a
#: few orders above rounding and far below any real dihedral angle (a 6-fold subdivided
#: geodesic sphere still has about 1 degree between faces).
COPLANAR_TOL = 1e-9


#: The ground fast path also applies when the up-facing faces that dip below ``z = 0`` are
#: within this of vertical (``n_z <= GROUND_SLIVER_TOL``): a rover resting flat lifts its side
#: faces by only its tilt, and the wedge of ground between such a face and ``z = 0`` that the
#: fast path counts as overlap holds at most ``u * n_z / (2 a)`` of the volume (depth ``u``,
#: rover size ``a``), below 1e-8 relative for ``u`` up to 1 cm on a 0.2 m rover; the fast path
#: keeps the digits of a resting penetration of a nanometre, measured from each face's lowest
#: vertex, where the general construction cuts the whole rover at every resting evaluation.
GROUND_SLIVER_TOL = 1e-6

# Slack, relative to the body's size, for checks of user-given faces against their planes.
_PLANE_TOL = 1e-9
# |R^T R - I| allowed in `transformed`: a rotation built from a quaternion the integrator
# renormalises now and then, not a general matrix.
_ROTATION_TOL = 1e-6

_GOLDEN = (1.0 + np.sqrt(5.0)) / 2.0
_UP = np.array([0.0, 0.0, 1.0])
_EYE = np.eye(3)


class GeometryError(HopError, ValueError):
    """A polyhedron, pose or plane that cannot be built or used as asked."""


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cross product over the last axis (``np.cross`` costs several times more on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """``v`` scaled to unit length over its last axis."""
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _plane_basis(n: NDArray[np.float64]) -> NDArray[np.float64]:
    """(2, 3) orthonormal ``e1, e2`` with ``e1 x e2 = n`` (``n`` unit)."""
    # Cross with the coordinate axis least aligned with n: e1 = unit(axis x n).
    x, y, z = float(n[0]), float(n[1]), float(n[2])
    ax, ay, az = abs(x), abs(y), abs(z)
    if ax <= ay and ax <= az:
        e1 = (0.0, -z, y)
    elif ay <= az:
        e1 = (z, 0.0, -x)
    else:
        e1 = (-y, x, 0.0)
    norm = (e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2) ** 0.5
    u, v, w = e1[0] / norm, e1[1] / norm, e1[2] / norm
    return np.array([[u, v, w], [y * w - z * v, z * u - x * w, x * v - y * u]])


def _rows(a: NDArray, slots: NDArray[np.intp]) -> NDArray:
    """``a[i, slots[i, j]]`` for every row ``i`` (``take_along_axis`` along axis 1, cheaper)."""
    return a[np.arange(len(a))[:, None], slots]


def _pad_last(a: NDArray, count: NDArray[np.intp], width: int) -> NDArray:
    """The first ``width`` slots of ``a``'s rows, each row padded with its last valid entry."""
    return _rows(a, np.minimum(np.arange(width), np.maximum(count - 1, 0)[:, None]))


def _succ(a: NDArray) -> NDArray:
    """Each polygon's next vertex: ``a`` shifted left by one slot along axis 1, wrapping.

    (``np.roll`` does the same at several times the cost on these tiny arrays.)
    """
    return np.concatenate([a[:, 1:], a[:, :1]], axis=1)


def _newell(poly: NDArray[np.float64]) -> NDArray[np.float64]:
    """Area vectors (N, 3) of padded planar polygons (N, M, 3): area times unit normal."""
    q = poly - poly[:, :1]
    return 0.5 * cross(q, _succ(q)).sum(axis=1)


class ConvexPolyhedron:
    """An immutable convex polyhedron in some frame (metres).

    ``vertices`` (n, 3); ``faces`` vertex-index polygons, counter-clockwise seen from outside;
    ``normals`` (F, 3) outward unit face normals and ``offsets`` (F,) with the interior
    ``normals @ x <= offsets``. Build one with ``from_vertices`` (convex hull) or the solids
    (``cube``, ``tetrahedron``, ...); the constructor takes explicit faces and checks them.
    """

    __slots__ = ("_vertices", "_face_index", "_face_count", "_normals", "_offsets")

    def __init__(
        self, vertices: ArrayLike, faces: list[ArrayLike], normals: ArrayLike, offsets: ArrayLike
    ) -> None:
        v = np.array(vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4:
            raise GeometryError(f"vertices must have shape (n >= 4, 3), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise GeometryError("vertices contain non-finite values")
        face_list = [np.asarray(f) for f in faces]
        if len(face_list) < 4:
            raise GeometryError(f"a polyhedron needs at least 4 faces, got {len(face_list)}")
        for i, f in enumerate(face_list):
            if f.ndim != 1 or len(f) < 3 or not np.issubdtype(f.dtype, np.integer):
                raise GeometryError(f"face {i} must be a list of at least 3 vertex indices")
            if f.min() < 0 or f.max() >= len(v):
                raise GeometryError(f"face {i} indexes a vertex outside 0..{len(v) - 1}")
        nrm = np.array(normals, dtype=float)
        off = np.array(offsets, dtype=float)
        if nrm.shape != (len(face_list), 3) or off.shape != (len(face_list),):
            raise GeometryError(
                f"normals must be ({len(face_list)}, 3) and offsets ({len(face_list)},)"
            )
        if not (np.all(np.isfinite(nrm)) and np.all(np.isfinite(off))):
            raise GeometryError("normals or offsets contain non-finite values")
        if np.abs(np.linalg.norm(nrm, axis=1) - 1.0).max() > _PLANE_TOL:
            raise GeometryError("face normals must be unit vectors")
        count = np.array([len(f) for f in face_list])
        index = np.zeros((len(face_list), count.max()), dtype=np.intp)
        for i, f in enumerate(face_list):
            index[i, : len(f)] = f
        index = _pad_last(index, count, index.shape[1])
        scale = np.linalg.norm(v - v.mean(axis=0), axis=1).max()
        signed = v @ nrm.T - off
        if signed.max() > _PLANE_TOL * scale:
            raise GeometryError(
                "a vertex lies outside a face plane: not convex or normals not outward"
            )
        on_plane = _rows(signed.T, index)
        if np.abs(on_plane).max() > _PLANE_TOL * scale:
            raise GeometryError("a face's vertices do not lie on its plane")
        self._init(v, index, count, nrm, off)
        if self.volume <= 0.0:
            raise GeometryError(
                "faces enclose no volume, or are not counter-clockwise seen from outside"
            )

    def _init(self, vertices, face_index, face_count, normals, offsets) -> None:
        for name, arr in (
            ("_vertices", vertices),
            ("_face_index", face_index),
            ("_face_count", face_count),
            ("_normals", normals),
            ("_offsets", offsets),
        ):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def _trusted(cls, vertices, face_index, face_count, normals, offsets) -> ConvexPolyhedron:
        """Build from arrays this module produced itself, skipping the checks (hot path)."""
        poly = object.__new__(cls)
        poly._init(vertices, face_index, face_count, normals, offsets)
        return poly

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("ConvexPolyhedron is immutable")

    def __repr__(self) -> str:
        return f"ConvexPolyhedron({len(self._vertices)} vertices, {len(self._normals)} faces)"

    @classmethod
    def from_vertices(cls, points: ArrayLike) -> ConvexPolyhedron:
        """The convex hull of ``points`` (n >= 4, 3), coplanar hull triangles merged.

        Triangles are merged into one polygon face when adjacent and coplanar within
        ``COPLANAR_TOL``. Points inside the hull or on its faces are dropped. The points count
        as coplanar (no volume) when the smallest singular value of the centred point set is
        below 1e-9 times the largest.
        """
        pts = np.array(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise GeometryError(f"points must have shape (n, 3), got {pts.shape}")
        if len(pts) < 4:
            raise GeometryError(f"need at least 4 points for a polyhedron, got {len(pts)}")
        if not np.all(np.isfinite(pts)):
            raise GeometryError("points contain non-finite values")
        centred = pts - pts.mean(axis=0)
        sv = np.linalg.svd(centred, compute_uv=False)
        if sv[0] == 0.0 or sv[2] <= 1e-9 * sv[0]:
            raise GeometryError("points are coplanar (or collinear): they enclose no volume")
        try:
            hull = ConvexHull(pts)
        except QhullError as exc:
            raise GeometryError(f"convex hull failed: {str(exc).strip().splitlines()[0]}") from None
        scale = np.linalg.norm(centred, axis=1).max()
        eq = hull.equations
        tri = np.repeat(np.arange(len(eq)), 3)
        nbr = hull.neighbors.ravel()
        same = (np.abs(eq[tri, :3] - eq[nbr, :3]).max(axis=1) <= COPLANAR_TOL) & (
            np.abs(eq[tri, 3] - eq[nbr, 3]) <= COPLANAR_TOL * scale
        )
        graph = coo_matrix((np.ones(same.sum()), (tri[same], nbr[same])), shape=(len(eq), len(eq)))
        n_faces, label = connected_components(graph, directed=False)
        keep = np.unique(hull.simplices)
        remap = np.full(len(pts), -1)
        remap[keep] = np.arange(len(keep))
        verts = pts[keep]
        faces, normals, offsets = [], [], []
        for f in range(n_faces):
            ids = remap[np.unique(hull.simplices[label == f])]
            normal = eq[label == f, :3].mean(axis=0)
            normal /= np.linalg.norm(normal)
            basis = _plane_basis(normal)
            rel = (verts[ids] - verts[ids].mean(axis=0)) @ basis.T
            ids = ids[np.argsort(np.arctan2(rel[:, 1], rel[:, 0]))]
            area = _newell(verts[ids][None])[0]
            normal = area / np.linalg.norm(area)
            faces.append(ids)
            normals.append(normal)
            offsets.append(float(np.mean(verts[ids] @ normal)))
        return cls(verts, faces, normals, offsets)

    @classmethod
    def cube(cls, edge: float) -> ConvexPolyhedron:
        """Axis-aligned cube of edge length ``edge`` (m), centred on the origin."""
        if not (np.isfinite(edge) and edge > 0):
            raise GeometryError(f"cube edge = {edge!r}: must be finite and > 0")
        h = 0.5 * edge
        return cls.from_vertices([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])

    @classmethod
    def _scaled(
        cls, unit_points: NDArray[np.float64], diameter: float, name: str
    ) -> ConvexPolyhedron:
        if not (np.isfinite(diameter) and diameter > 0):
            raise GeometryError(f"{name} diameter = {diameter!r}: must be finite and > 0")
        radius = np.linalg.norm(unit_points, axis=1).max()
        return cls.from_vertices(unit_points * (0.5 * diameter / radius))

    @classmethod
    def tetrahedron(cls, diameter: float) -> ConvexPolyhedron:
        """Regular tetrahedron centred on the origin, ``diameter`` (m) circumscribed."""
        return cls._scaled(
            np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float),
            diameter,
            "tetrahedron",
        )

    @classmethod
    def octahedron(cls, diameter: float) -> ConvexPolyhedron:
        """Regular octahedron centred on the origin, ``diameter`` (m) circumscribed."""
        return cls._scaled(np.vstack([np.eye(3), -np.eye(3)]), diameter, "octahedron")

    @classmethod
    def dodecahedron(cls, diameter: float) -> ConvexPolyhedron:
        """Regular dodecahedron centred on the origin, ``diameter`` (m) circumscribed."""
        g, ig = _GOLDEN, 1.0 / _GOLDEN
        cube = [[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
        rest = []
        for a in (-1, 1):
            for b in (-1, 1):
                rest += [[0, a * ig, b * g], [a * ig, b * g, 0], [a * g, 0, b * ig]]
        return cls._scaled(np.array(cube + rest, float), diameter, "dodecahedron")

    @classmethod
    def icosahedron(cls, diameter: float) -> ConvexPolyhedron:
        """Regular icosahedron centred on the origin, ``diameter`` (m) circumscribed."""
        return cls._scaled(_icosahedron_points(), diameter, "icosahedron")

    @classmethod
    def geodesic_sphere(cls, diameter: float, subdivisions: int = 2) -> ConvexPolyhedron:
        """Icosahedron with each triangle split into 4 ``subdivisions`` times, vertices on a sphere.

        ``diameter`` (m) is the circumscribed diameter (that of the sphere); the solid has
        ``20 * 4**subdivisions`` triangular faces. ``subdivisions=0`` is the icosahedron.
        """
        if not (isinstance(subdivisions, (int, np.integer)) and 0 <= subdivisions <= 6):
            raise GeometryError(
                f"geodesic_sphere subdivisions = {subdivisions!r}: must be an integer in 0..6"
            )
        pts = _icosahedron_points()
        pts /= np.linalg.norm(pts, axis=1, keepdims=True)
        tris = ConvexHull(pts).simplices
        for _ in range(subdivisions):
            edges = np.sort(
                np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1
            )
            uniq, inv = np.unique(edges, axis=0, return_inverse=True)
            mid = pts[uniq[:, 0]] + pts[uniq[:, 1]]
            mid /= np.linalg.norm(mid, axis=1, keepdims=True)
            m01, m12, m20 = len(pts) + inv.reshape(3, -1)
            a, b, c = tris.T
            tris = np.concatenate(
                [
                    np.stack(t, axis=1)
                    for t in ((a, m01, m20), (m01, b, m12), (m20, m12, c), (m01, m12, m20))
                ]
            )
            pts = np.vstack([pts, mid])
        return cls._scaled(pts, diameter, "geodesic_sphere")

    @property
    def vertices(self) -> NDArray[np.float64]:
        """(n, 3) vertex coordinates (read-only)."""
        return self._vertices

    @property
    def faces(self) -> tuple[NDArray[np.intp], ...]:
        """Vertex-index polygons, counter-clockwise seen from outside."""
        return tuple(row[:c] for row, c in zip(self._face_index, self._face_count))

    @property
    def normals(self) -> NDArray[np.float64]:
        """(F, 3) outward unit face normals (read-only)."""
        return self._normals

    @property
    def offsets(self) -> NDArray[np.float64]:
        """(F,) plane offsets: the interior is ``normals @ x <= offsets``."""
        return self._offsets

    @property
    def face_index(self) -> NDArray[np.intp]:
        """(F, M) each face's vertex indices, padded by repeating its last (read-only)."""
        return self._face_index

    @property
    def face_count(self) -> NDArray[np.intp]:
        """(F,) each face's vertex count (read-only)."""
        return self._face_count

    @property
    def arrays(self) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray]:
        """``(vertices, face_index, face_count, normals, offsets)``: the polyhedron as the
        compiled kernels (``overlap.py``) take it."""
        return self._vertices, self._face_index, self._face_count, self._normals, self._offsets

    def scaled(self, factor: float) -> ConvexPolyhedron:
        """The polyhedron scaled by ``factor`` > 0 about the origin: the same faces and normals,
        vertices and offsets times ``factor``."""
        return ConvexPolyhedron._trusted(self._vertices * factor, self._face_index, self._face_count,
                                         self._normals, self._offsets * factor)

    def _fan(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Signed 6x volumes and centroids of the tetrahedra (vertex mean, fan triangle)."""
        ref = self._vertices.mean(axis=0)
        p = self._vertices[self._face_index] - ref
        a, b, c = p[:, :1], p[:, 1:-1], p[:, 2:]
        vol6 = (a * cross(b, c)).sum(axis=2)
        return vol6, ref + (a + b + c) / 4.0

    @property
    def volume(self) -> float:
        """Volume (m^3)."""
        return float(self._fan()[0].sum() / 6.0)

    @property
    def centroid(self) -> NDArray[np.float64]:
        """Centroid of the solid (m), not the vertex mean."""
        vol6, cen = self._fan()
        return (vol6[..., None] * cen).sum(axis=(0, 1)) / vol6.sum()

    def transformed(self, R: ArrayLike, t: ArrayLike) -> ConvexPolyhedron:
        """The polyhedron moved by ``x' = R x + t`` (``R`` a proper rotation, ``t`` in m)."""
        R = np.asarray(R, dtype=float)
        t = np.asarray(t, dtype=float)
        if R.shape != (3, 3) or t.shape != (3,):
            raise GeometryError(f"R must be (3, 3) and t (3,), got {R.shape} and {t.shape}")
        # Written so that NaN fails every comparison and lands in the error.
        if not (np.abs(R.T @ R - _EYE).max() <= _ROTATION_TOL and np.linalg.det(R) > 0.0):
            raise GeometryError("R is not a proper rotation matrix (orthonormal, det +1, finite)")
        if not np.isfinite(t).all():
            raise GeometryError("t contains non-finite values")
        return self.moved(R, t)

    def moved(self, R: NDArray[np.float64], t: NDArray[np.float64]) -> ConvexPolyhedron:
        """``transformed`` without its checks, for a rotation matrix ``R`` (3, 3) and a finite
        ``t`` (3,) that the caller vouches for (the integrator's hot path, where ``R`` comes from
        a unit quaternion)."""
        V, N, O = place(self._vertices, self._normals, self._offsets, np.ascontiguousarray(R, dtype=float),
                        np.ascontiguousarray(t, dtype=float))
        return ConvexPolyhedron._trusted(V, self._face_index, self._face_count, N, O)

    def clipped_by_halfspace(self, n: ArrayLike, d: float) -> ConvexPolyhedron | None:
        """The part with ``n . x <= d``; ``None`` if that part has no volume.

        ``n`` need not be unit. The cut adds one face on the plane (outward normal ``n``).
        """
        n = np.asarray(n, dtype=float)
        norm = np.linalg.norm(n) if n.shape == (3,) else 0.0
        if not (np.isfinite(norm) and norm > 0.0 and np.isfinite(d)):
            raise GeometryError(
                "half-space needs a finite non-zero normal n (3,) and a finite offset d"
            )
        out = _clip(self, n / norm, float(d) / norm)
        return None if out is None else out[0]


def _icosahedron_points() -> NDArray[np.float64]:
    g = _GOLDEN
    pts = []
    for a in (-1, 1):
        for b in (-1, 1):
            pts += [[0, a, b * g], [a, b * g, 0], [b * g, 0, a]]
    return np.array(pts, float)


def _clip(poly: ConvexPolyhedron, n: NDArray[np.float64], d: float):
    """Cut ``poly`` to ``n . x <= d`` (``n`` unit).

    Returns ``None`` if nothing with volume is left, else ``(result, kept, capped)``: ``kept``
    indexes the faces of ``poly`` that survive (they come first in ``result``, in order) and
    ``capped`` says whether a cap face on the plane was appended last.
    """
    V, idx, cnt = poly._vertices, poly._face_index, poly._face_count
    s = V @ n - d
    if s.max() <= 0.0:
        return poly, np.arange(len(idx)), False
    if s.min() >= 0.0:
        return None
    n_faces, width = idx.shape
    slots = np.arange(width)
    valid = slots < cnt[:, None]
    nxt = _rows(idx, np.where(slots + 1 < cnt[:, None], slots + 1, 0))
    s0, s1 = s[idx], s[nxt]
    inside = valid & (s0 <= 0.0)
    # Strict on both sides: a vertex exactly on the plane is kept as it is, not duplicated.
    crossing = valid & (((s0 < 0.0) & (s1 > 0.0)) | ((s0 > 0.0) & (s1 < 0.0)))
    n_old = len(V)
    keys = (np.minimum(idx, nxt) * n_old + np.maximum(idx, nxt))[crossing]
    edge_keys, edge_of = np.unique(keys, return_inverse=True)
    ea, eb = np.divmod(edge_keys, n_old)
    # Each cut edge is interpolated once from its lower-index end, so the faces sharing it
    # share the new vertex bit for bit.
    t = s[ea] / (s[ea] - s[eb])
    new_pts = V[ea] + t[:, None] * (V[eb] - V[ea])
    kept_v = s <= 0.0
    n_kept = int(kept_v.sum())
    remap = np.full(n_old, -1)
    remap[kept_v] = np.arange(n_kept)
    vertices = np.vstack([V[kept_v], new_pts])

    emit = inside.astype(np.intp) + crossing
    slot = np.cumsum(emit, axis=1) - emit
    total = emit.sum(axis=1)
    row = np.broadcast_to(np.arange(n_faces)[:, None], idx.shape)
    out = np.zeros((n_faces, int(total.max()) + 1), dtype=np.intp)
    out[row[inside], slot[inside]] = remap[idx[inside]]
    out[row[crossing], (slot + inside)[crossing]] = n_kept + edge_of
    kept = np.flatnonzero(total >= 3)

    cap = np.concatenate([remap[kept_v & (s == 0.0)], n_kept + np.arange(len(edge_keys))])
    capped = len(cap) >= 3
    if capped:
        rel = (vertices[cap] - vertices[cap].mean(axis=0)) @ _plane_basis(n).T
        cap = cap[np.argsort(np.arctan2(rel[:, 1], rel[:, 0]))]
    count = np.concatenate([total[kept], [len(cap)] if capped else []]).astype(np.intp)
    width = int(count.max())
    faces = np.zeros((len(count), width), dtype=np.intp)
    w = min(width, out.shape[1])
    faces[: len(kept), :w] = out[kept, :w]
    if capped:
        faces[-1, : len(cap)] = cap
    faces = _pad_last(faces, count, width)
    normals = poly._normals[kept]
    offsets = poly._offsets[kept]
    if capped:
        normals = np.vstack([normals, n])
        offsets = np.append(offsets, d)
    return ConvexPolyhedron._trusted(vertices, faces, count, normals, offsets), kept, capped


@dataclass(frozen=True, eq=False)
class ContactElements:
    """Contact elements of eq. 8, as arrays over elements ``k`` (terrain frame, SI units).

    ``centers`` (k, 3): element centre, where its force acts (m). ``normals`` (k, 3): unit
    contact normal, out of the terrain body into the rover. ``area`` (k,): ``A_k``, the area
    projected on the plane normal to ``normals`` (m^2). ``depth`` (k,): ``u_nk`` (m).
    ``body_id`` (k,): which terrain body the element touches. ``cells`` (k, W, 3) and
    ``cell_count`` (k,), when asked for (``outlined``): element ``k``'s cell, the polygon of
    area ``A_k`` it integrates over, as its first ``cell_count[k]`` corners in order, in the
    plane through its centre normal to its normal.
    """

    centers: NDArray[np.float64]
    normals: NDArray[np.float64]
    area: NDArray[np.float64]
    depth: NDArray[np.float64]
    body_id: NDArray[np.intp]
    cells: NDArray[np.float64] | None = None
    cell_count: NDArray[np.intp] | None = None

    def __len__(self) -> int:
        return len(self.area)

    @property
    def volume(self) -> float:
        """``sum_k A_k u_k`` (m^3): the overlap volume the elements decompose."""
        return float(self.area @ self.depth)

    def cell(self, k: int) -> NDArray[np.float64]:
        """Element ``k``'s cell corners (m, 3); requires the cells (``outlined``)."""
        if self.cells is None:
            raise ValueError("these contact elements were computed without their cells")
        return self.cells[k, : self.cell_count[k]]

    @classmethod
    def empty(cls, outlined: bool = False) -> ContactElements:
        """No elements (no contact)."""
        cells = (np.zeros((0, 0, 3)), np.zeros(0, dtype=np.intp)) if outlined else (None, None)
        return cls(
            np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.intp), *cells
        )

    @classmethod
    def concatenate(cls, parts: list[ContactElements]) -> ContactElements:
        """All elements of ``parts`` in one set (e.g. the ground and every rock touched); the
        cells too when every part has them."""
        if not parts:
            return cls.empty()
        arrays = [np.concatenate([getattr(p, f) for p in parts])
                  for f in ("centers", "normals", "area", "depth", "body_id")]
        if all(p.cells is not None for p in parts):
            width = max(p.cells.shape[1] for p in parts)
            cells = np.zeros((len(arrays[2]), width, 3))
            row = 0
            for p in parts:
                cells[row: row + len(p), : p.cells.shape[1]] = p.cells
                row += len(p)
            arrays += [cells, np.concatenate([p.cell_count for p in parts])]
        return cls(*arrays)


def _elements(centers, normal, area, depth, body_id: int, cells=None, cell_count=None) -> ContactElements:
    k = len(area)
    return ContactElements(
        centers,
        np.broadcast_to(normal, (k, 3)).copy(),
        area,
        depth,
        np.full(k, body_id, dtype=np.intp),
        cells,
        cell_count,
    )


def ground_contact_elements(rover: ConvexPolyhedron, body_id: int = 0, outlined: bool = False) -> ContactElements:
    """Contact elements of ``rover`` (terrain frame) with the ground half-space ``z <= 0``.

    Normal +z for every element. Compiled (``overlap.ground_elements``), with the fast path of
    the module docstring when it applies; with ``outlined``, each element's cell too
    (``overlap.ground_outlined``).
    """
    r = rover
    arrays = (r._vertices, r._face_index, r._face_count, r._normals, r._offsets, GROUND_SLIVER_TOL)
    if outlined:
        centers, area, depth, cells, cell_count = ground_outlined(*arrays)
        return _elements(centers, _UP, area, depth, body_id, cells, cell_count.astype(np.intp))
    centers, area, depth = ground_elements(*arrays)
    return _elements(centers, _UP, area, depth, body_id)


def polyhedron_contact_elements(
    rover: ConvexPolyhedron, body: ConvexPolyhedron, body_id: int = 0
) -> ContactElements:
    """Contact elements of ``rover`` with a convex terrain ``body`` (a rock), both in the terrain
    frame; ``body_id`` labels the elements.

    Steps 1-4 of the module docstring, compiled (``overlap.pair_elements``): the body with more
    faces is clipped by the other's face planes, the normal is the overlap's area vector on the
    body's surface, and the columns are the bottom x top face cells along it.
    """
    r, b = rover, body
    centers, area, depth, n = pair_elements(
        r._vertices, r._face_index, r._face_count, r._normals, r._offsets,
        b._vertices, b._face_index, b._face_count, b._normals, b._offsets,
    )
    return _elements(centers, n, area, depth, body_id)
