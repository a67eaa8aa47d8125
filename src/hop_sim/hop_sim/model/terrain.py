"""Terrain bodies the rover touches, behind one protocol: ``Terrain``.

A terrain answers, for the rover hull placed in the terrain frame:

- ``elements(hull, outlined)``: the contact elements (``geometry.ContactElements``) of the
  polygonal contact model with every terrain body it overlaps, with their cells for drawing
  when ``outlined``; ``wrench``: their force and moment
  (eqs. 8-14) on the rover, in one compiled call;
- ``gap(vertices)``: a signed separation, continuous in the pose, negative exactly when the
  rover overlaps a terrain body. Its zero crossings are the integrator's contact start and
  end events.
- ``top_height_near(x, y, radius)``: an upper bound of the terrain height within ``radius``
  of (x, y), used to confirm a take-off early (see ``sim/hop.py``);
- ``contact_points(hull)``: the corners of the contact patches, for placing the rover at rest
  (``sim/placement.py``); ``is_flat``: whether it is the ground plane alone.

The ground is the half-space ``z <= 0`` of the terrain frame (body id -1); ``FlatTerrain`` is
the ground alone, the validation case of the paper's eq. 21.

Rock fields (paper §2.1, eqs. 15-19; SPEC §4)
---------------------------------------------
``RockTerrain`` is the ground and ``x`` convex rocks, each its own elastic body (body id: its
index), drawn from a seed by the recipe of ``rockfield.py`` (eqs. 15-19). Each rock is kept cut
to its part above the ground (``z >= 0``), so that no overlap of the rover is counted against a
rock and the ground both. Positions are independent, so rocks may overlap one another; a rover
pressed into such a shared volume is pushed by both rocks.

Contact queries look only at rocks near the rover: a uniform grid of cells one largest rock
wide, rocks listed cell by cell, gives the rocks whose bounding boxes are near the rover's in
time independent of the rock count (``_near``). Per-rock arrays are precomputed at build:
the cut rock's vertices, its face axes with its extent along them, its edge directions. The
queries of ``elements`` and ``gap`` run as compiled kernels on these arrays (``overlap.py``,
``separation.py``; ``rockpack.py`` packs them); the cut rocks a contact needs are built on
first touch and packed for them.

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

The surface as a mesh is ``mesh.py``'s; placing the rover at rest on a terrain is
``sim/placement.py``'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from hop_sim.config import DEFAULTS
from hop_sim.errors import ConfigError
from hop_sim.model.contact import ContactParams, terrain_wrench
from hop_sim.model.geometry import GROUND_SLIVER_TOL, ContactElements, ConvexPolyhedron, ground_contact_elements
from hop_sim.model.overlap import overlap_vertices, rocks_elements, rocks_outlined
from hop_sim.model.rockfield import (DEFAULT_EMBED_FRACTION, PRESETS, SHAPES, RockFieldSpec, checked_shapes,
                                    rock_sizes)
from hop_sim.model.rockpack import PARALLEL_TOL, HullTopology, pack_rocks, prototypes
from hop_sim.model.separation import candidates, gram_matches, near_rocks, terrain_gap, terrain_gap_sign, top_over

__all__ = ["GROUND_ID", "FlatTerrain", "RockTerrain", "Terrain", "make_terrain"]

GROUND_ID = -1

_NO_SPIN = np.zeros(3)
# The rock-field arguments of `contact.terrain_wrench` for the ground alone.
_NO_FIELD = (False, 0.0, 1.0, 1, 0.0, np.zeros(0, dtype=np.int64), np.zeros(2, dtype=np.int64), np.zeros((0, 3)),
             np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
_NO_PACK = (np.zeros((0, 3)), *(np.zeros(0, dtype=np.int64) for _ in range(3)), np.zeros((0, 3)), np.zeros(0),
            *(np.zeros(0, dtype=np.int64) for _ in range(4)))
# Face-axis separations at or above this fraction of d_min are taken as they are; below it the
# edge-pair axes decide (``delta`` of the module docstring). Where only edge pairs separate a
# rock, the gap reads at most this much: small enough that few near misses need edge pairs,
# large enough that a rover gliding past a rock's edge is not seen as touching it (a search
# along a flight that trusts the gap as a distance would otherwise crawl).
_EDGE_MARGIN = 1e-2
_UP = np.array([0.0, 0.0, 1.0])


class Terrain(Protocol):
    """What the simulation (``sim/hop.py``, ``sim/flight_events.py``) and the placement of the
    rover (``sim/placement.py``) ask of a terrain. Terrain frame, metres; ``hull`` is the rover's
    ``geometry.ConvexPolyhedron``, placed in the terrain frame unless said otherwise."""

    name: str
    rock_count: int

    @property
    def is_flat(self) -> bool:
        """Whether the terrain is the ground plane alone: its gap is then the lowest vertex
        height, a minimum of smooth functions of the pose (``flight_events.first_contact``
        bounds its curvature)."""
        ...

    @property
    def size_m(self) -> float | None:
        """Side of the square plane the terrain covers, centred on the origin; ``None``:
        the ground is unbounded."""
        ...

    def elements(self, hull: ConvexPolyhedron, outlined: bool = False) -> ContactElements:
        """The contact elements (eq. 8) of ``hull`` with every terrain body it overlaps; with
        ``outlined``, each one's cell polygon too (``ContactElements.cells``)."""
        ...

    def wrench(self, hull: ConvexPolyhedron, state: NDArray[np.float64], params: ContactParams,
               spin: NDArray[np.float64] = _NO_SPIN) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The contact force and moment about the centre of mass (eqs. 8-14) on the rover in
        ``state`` (13,) in a frame spinning at ``spin`` (rad/s), ``hull`` in body components."""
        ...

    def wrench_arguments(self, hull: ConvexPolyhedron, params: ContactParams) -> tuple:
        """The arguments of ``contact.terrain_wrench`` after the state and the spin that
        ``wrench`` passes it for ``hull`` (body components), for a caller that calls the kernel
        from its own compiled code. Valid until the kernel reports rocks not built yet:
        ``wrench`` builds them, and the arguments are asked for again."""
        ...

    def contact_points(self, hull: ConvexPolyhedron) -> NDArray[np.float64]:
        """The vertices (k, 3) of the overlaps of ``hull`` with the terrain bodies."""
        ...

    def gap(self, vertices: NDArray[np.float64]) -> float:
        """Signed separation (m) of the convex hull of ``vertices`` (n, 3) from the terrain:
        continuous in the pose, negative exactly when they overlap."""
        ...

    def gap_sign(self, vertices: NDArray[np.float64]) -> float:
        """A value with the sign of ``gap(vertices)`` (negative, zero or positive exactly when
        it is), for the integrator's test at every step: cheaper where the sign is plain."""
        ...

    def gap_sign_arguments(self, vertices: NDArray[np.float64]) -> tuple:
        """The arguments after the vertices with which compiled code evaluates ``gap_sign``
        for the rover whose hull ``vertices`` (n, 3) are, at any pose (``dopri``): none for
        flat ground, ``separation.terrain_gap_sign``'s for a rock field."""
        ...

    def surface_height(self, x_m: float, y_m: float) -> float:
        """Height of the terrain's top surface over (x, y) (m)."""
        ...

    def top_height_near(self, x_m: float, y_m: float, radius_m: float) -> float:
        """An upper bound (m) of the terrain height within ``radius_m`` of (x, y), horizontally."""
        ...

    def top_height_arguments(self) -> tuple:
        """The arguments with which compiled code bounds the terrain height over a box as
        ``top_height_near`` does (``flight_events.first_contact``): none for flat ground,
        ``separation.top_over``'s after the box for a rock field."""
        ...


def _wrench_arguments(hull: ConvexPolyhedron, field: tuple, pack: tuple, params: ContactParams) -> tuple:
    return (*hull.arrays, GROUND_SLIVER_TOL, *field, *pack, params.c_l, params.damping_n_s_m3, params.damping_depth_m,
            params.friction_mu, params.v_eps_m_s)


def _wrench(hull: ConvexPolyhedron, state: NDArray[np.float64], spin: NDArray[np.float64], field: tuple,
            pack: tuple, params: ContactParams):
    return terrain_wrench(state, spin, *_wrench_arguments(hull, field, pack, params))


@dataclass(frozen=True)
class FlatTerrain:
    """The ground plane z = 0 with nothing on it."""

    name: str = "flat"
    rock_count: int = 0

    @property
    def is_flat(self) -> bool:
        return True

    @property
    def size_m(self) -> float | None:
        return None

    def elements(self, hull: ConvexPolyhedron, outlined: bool = False) -> ContactElements:
        return ground_contact_elements(hull, GROUND_ID, outlined)

    def wrench(self, hull: ConvexPolyhedron, state: NDArray[np.float64], params: ContactParams,
               spin: NDArray[np.float64] = _NO_SPIN) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The contact force and moment about the centre of mass on the rover in ``state``
        (13,) in a frame spinning at ``spin`` (rad/s), ``hull`` in body components:
        ``contact_wrench`` of ``elements`` of the placed hull, in one compiled call
        (``contact.terrain_wrench``)."""
        force, moment, _ = _wrench(hull, state, spin, _NO_FIELD, _NO_PACK, params)
        return force, moment

    def wrench_arguments(self, hull: ConvexPolyhedron, params: ContactParams) -> tuple:
        """The arguments of ``contact.terrain_wrench`` after the state and the spin (``Terrain``)."""
        return _wrench_arguments(hull, _NO_FIELD, _NO_PACK, params)

    def contact_points(self, hull: ConvexPolyhedron) -> NDArray[np.float64]:
        """The vertices (k, 3) of the part of ``hull`` below the ground: for a shallow overlap,
        the corners of the contact patch."""
        below = hull.clipped_by_halfspace(_UP, 0.0)
        return np.zeros((0, 3)) if below is None else below.vertices

    def gap(self, vertices: NDArray[np.float64]) -> float:
        """Height of the rover's lowest vertex above the ground (m); the lowest point of a
        convex polyhedron over a plane is one of its vertices."""
        return float(vertices[:, 2].min())

    def gap_sign(self, vertices: NDArray[np.float64]) -> float:
        """``gap`` (``Terrain``: it is as cheap as a value of its sign)."""
        return self.gap(vertices)

    def gap_sign_arguments(self, vertices: NDArray[np.float64]) -> tuple:
        """None: the sign is the lowest vertex's height (``Terrain``)."""
        return ()

    def surface_height(self, x_m: float, y_m: float) -> float:
        return 0.0

    def top_height_near(self, x_m: float, y_m: float, radius_m: float) -> float:
        """Highest terrain point within ``radius_m`` of (x, y), horizontally (m)."""
        return 0.0

    def top_height_arguments(self) -> tuple:
        """None: the ground's top is at 0 everywhere (``Terrain``)."""
        return ()


class RockTerrain:
    """The ground plane z = 0 and a field of convex rocks on it (paper §2.1, eqs. 15-19).

    Built from a ``RockFieldSpec`` and a seed by the recipe of ``rockfield.py``; the same
    seed gives the same terrain bit for bit. Each rock is its own elastic body (body id = its
    index), truncated to its part above the ground. Read-only per-rock arrays: ``kinds``
    (index into ``SHAPES``), ``diameters_m`` (circumscribed), ``rotations`` (body to terrain
    frame), ``centers_m`` (of the circumscribed sphere) and ``tops_m``.
    """

    _TOPOLOGY_CACHE = 8
    _GAP_BATCH = 8

    def __init__(self, spec: RockFieldSpec, seed: int = 0) -> None:
        _check_seed(seed)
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

        rocks = pack_rocks(diameters, xy, kinds, rotations, spec.embed_fraction)
        centers, lo, hi = rocks.centers, rocks.lo, rocks.hi
        self._verts, self._vert_start, self._vert_count = rocks.verts
        self._axes, self._axis_start, self._axis_count = rocks.axes
        self._edges, self._edge_start, self._edge_count = rocks.edges
        self._lo, self._hi = lo, hi
        for name, arr in (("kinds", kinds), ("diameters_m", diameters), ("rotations", rotations),
                          ("centers_m", centers), ("tops_m", hi[:, 2].copy())):
            arr.setflags(write=False)
            setattr(self, name, arr)

        self._grid(centers, lo, hi)
        self._gap_cap_m = 0.5 * spec.d_min_m
        self._edge_margin_m = _EDGE_MARGIN * spec.d_min_m
        # The rock-field arguments of `contact.terrain_wrench` and `separation.candidates`.
        self._field = (True, half, self._cell, self._cells, self._reach, self._order, self._cell_start, lo, hi,
                       self.centers_m, self.diameters_m)
        self._rocks: dict[int, ConvexPolyhedron] = {}
        self._pack_v0, self._pack_nv, self._pack_f0, self._pack_nf = (np.zeros(n, dtype=np.int64) for _ in range(4))
        self._pack_store = list(_NO_PACK[:6])
        self._pack_fill = (0, 0, 0)
        self._pack = (*self._pack_store, self._pack_v0, self._pack_nv, self._pack_f0, self._pack_nf)
        self._topologies: list[tuple[HullTopology, tuple]] = []

    def _grid(self, centers: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64]) -> None:
        """The grid of the contact queries, from the rocks' ``centers`` (n, 3) and bounding
        boxes ``lo`` / ``hi`` (n, 3)."""
        spec = self.spec
        half = 0.5 * spec.size_m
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

    def __repr__(self) -> str:
        return f"RockTerrain({self.name!r}, seed={self.seed}, {self.rock_count} rocks)"

    @property
    def is_flat(self) -> bool:
        return False

    @property
    def size_m(self) -> float:
        """Side of the square plane (m), ``spec.size_m``."""
        return self.spec.size_m

    # --- the integrator's questions -------------------------------------------------------
    def elements(self, hull: ConvexPolyhedron, outlined: bool = False) -> ContactElements:
        """Contact elements (eq. 8) of ``hull`` (terrain frame) with the ground and every rock
        it overlaps: the rocks whose bounding boxes overlap the hull's and whose separation
        (``gap``) is negative, each decomposed as ``geometry.polyhedron_contact_elements`` does
        (compiled, all rocks in one call: ``overlap.rocks_elements``)."""
        ground = ground_contact_elements(hull, GROUND_ID, outlined)
        ids = self._candidates(hull)
        if len(ids) == 0:
            return ground
        if outlined:
            *arrays, count = rocks_outlined(*hull.arrays, ids, *self._packed(ids))
            rocks = ContactElements(*arrays, count.astype(np.intp))
        else:
            rocks = ContactElements(*rocks_elements(*hull.arrays, ids, *self._packed(ids)))
        parts = [p for p in (ground, rocks) if len(p)]
        return ContactElements.concatenate(parts) if parts else ContactElements.empty(outlined)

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

    def wrench_arguments(self, hull: ConvexPolyhedron, params: ContactParams) -> tuple:
        """The arguments of ``contact.terrain_wrench`` after the state and the spin (``Terrain``):
        the rocks built so far; ``wrench`` builds the ones the kernel reports missing."""
        return _wrench_arguments(hull, self._field, self._pack, params)

    def contact_points(self, hull: ConvexPolyhedron) -> NDArray[np.float64]:
        """The vertices (k, 3) of the overlaps of ``hull`` with the ground and the rocks: for a
        shallow overlap, the corners of the contact patches."""
        below = hull.clipped_by_halfspace(_UP, 0.0)
        parts = [np.zeros((0, 3)) if below is None else below.vertices]
        for k in self._candidates(hull):
            rock = self.rock(int(k))
            parts.append(overlap_vertices(*hull.arrays, *rock.arrays))
        return np.concatenate(parts)

    def _candidates(self, hull: ConvexPolyhedron) -> NDArray[np.int64]:
        """The rocks ``hull`` may overlap, every rock it overlaps among them
        (compiled: ``separation.candidates``)."""
        return candidates(hull.vertices, hull.normals, hull.offsets, *self._field[1:])

    def gap(self, vertices: NDArray[np.float64]) -> float:
        """Signed separation (m) of the rover's convex hull from the terrain, capped at
        ``d_min / 2``: ``min(cap, lowest vertex z, min over rocks of h_k)``.

        ``h_k`` is the separating-axis value of the rover and rock ``k``, made cheap (see the
        module docstring): continuous in the pose and negative exactly when the two overlap.
        Beyond the cap the integrator needs only the sign, and the cap keeps rocks farther
        than that out of the computation.
        """
        V = np.ascontiguousarray(vertices, dtype=float)
        return float(terrain_gap(V, *self._gap_arguments(V)))

    def gap_sign(self, vertices: NDArray[np.float64]) -> float:
        """A value with the sign of ``gap(vertices)``: negative, zero or positive exactly when
        the gap is, and cheaper in contact (the ground or the first rock seen to overlap the
        rover decides it: ``separation.terrain_gap_sign``)."""
        V = np.ascontiguousarray(vertices, dtype=float)
        return float(terrain_gap_sign(V, *self._gap_arguments(V)))

    def gap_sign_arguments(self, vertices: NDArray[np.float64]) -> tuple:
        """``separation.terrain_gap_sign``'s arguments after the vertices (``Terrain``): those of
        ``gap`` and ``gap_sign``."""
        return self._gap_arguments(np.ascontiguousarray(vertices, dtype=float))

    def _gap_arguments(self, V: NDArray[np.float64]) -> tuple:
        """The arguments of ``separation.terrain_gap`` after the vertices ``V``: those of the
        hull topology of ``V`` (found once per rover, then recognised), and the rock field's."""
        for topo, arguments in self._topologies:
            if topo.gram.shape[0] == len(V) and gram_matches(V, topo.gram, 1e-9):
                return arguments
        topo = HullTopology.of(V)
        arguments = (topo.faces, topo.fans, topo.edges, self._gap_cap_m, 0.5 * self.spec.size_m, self._cell,
                     self._cells, self._reach, self._order, self._cell_start, self._cell_top, self._lo, self._hi,
                     self.centers_m, self.diameters_m, self._verts, self._vert_start, self._vert_count, self._axes,
                     self._axis_start, self._axis_count, self._edges, self._edge_start, self._edge_count,
                     self._edge_margin_m, PARALLEL_TOL, self._GAP_BATCH)
        self._topologies = [(topo, arguments), *self._topologies[: self._TOPOLOGY_CACHE - 1]]
        return arguments

    def surface_height(self, x_m: float, y_m: float) -> float:
        """Height of the terrain's top surface over (x, y) (m): the highest rock there, else 0."""
        point = np.array([x_m, y_m, 0.0])
        top = 0.0
        # A small margin keeps rocks whose box the vertical line only grazes.
        for k in self._near(point, point + [0.0, 0.0, math.inf], 1e-12):
            proto = prototypes()[self.kinds[k]]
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

    def top_height_arguments(self) -> tuple:
        """``separation.top_over``'s arguments after the box (``Terrain``): the grid and its
        cells' highest rock tops."""
        return 0.5 * self.spec.size_m, self._cell, self._cells, self._cell_top

    def _top_over(self, x0: float, x1: float, y0: float, y1: float) -> float:
        """The highest rock top (m, at least 0) over the grid cells the box [x0, x1] x [y0, y1]
        touches: an upper bound of the terrain height over it."""
        return float(top_over(x0, x1, y0, y1, *self.top_height_arguments()))

    def rock(self, k: int) -> ConvexPolyhedron:
        """Rock ``k`` cut to its part above the ground (terrain frame).

        Built on first use and kept: building all of them would cost seconds on the finest
        terrain, and a hop touches a few dozen.
        """
        poly = self._rocks.get(k)
        if poly is None:
            # The prototype scaled and moved without the constructor's and ``transformed``'s
            # checks: it was checked when built, and the rotations are drawn proper (a third of
            # the cost of a rock; the arrays are the same).
            placed = prototypes()[self.kinds[k]].poly.scaled(self.diameters_m[k]).moved(self.rotations[k],
                                                                                        self.centers_m[k])
            poly = placed.clipped_by_halfspace(-_UP, 0.0)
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
        V, N, O = poly.vertices, poly.normals, poly.offsets
        count = poly.face_count.astype(np.int64)
        index = np.concatenate([row[:c] for row, c in zip(poly.face_index, count)]).astype(np.int64)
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
            # New per-rock arrays too: a pack handed out before (``wrench_arguments``) keeps
            # telling the rocks it does not hold as not built, rather than pointing past its arrays.
            self._pack_v0, self._pack_nv, self._pack_f0, self._pack_nf = (
                a.copy() for a in (self._pack_v0, self._pack_nv, self._pack_f0, self._pack_nf))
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


def _check_seed(seed) -> None:
    if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
        raise ConfigError("terrain.seed", seed, "must be an integer >= 0")


def make_terrain(preset: str, seed: int = DEFAULTS["terrain.seed"], *, size_m: float = DEFAULTS["terrain.size_m"],
                 alpha: float = DEFAULTS["terrain.alpha"],
                 embed_fraction: float = DEFAULT_EMBED_FRACTION, d_min_m: float = DEFAULTS["terrain.d_min_m"],
                 d_max_m: float = DEFAULTS["terrain.d_max_m"], shapes: tuple[str, ...] = SHAPES) -> FlatTerrain | RockTerrain:
    """The terrain named ``preset`` (a key of ``PRESETS``), rocks drawn with ``seed``.

    The other arguments are the config keys ``terrain.<name>`` and apply to rock presets;
    ``d_min_m`` / ``d_max_m`` of 0 take the preset's bin. Bad values raise ``ConfigError``
    naming the key.
    """
    if preset not in PRESETS:
        raise ConfigError("terrain.preset", preset, f"unknown preset (available: {', '.join(PRESETS)})")
    bin_m = PRESETS[preset]
    if bin_m is None:
        # No rocks to draw, but the rock keys are checked all the same: a value that would be
        # refused on rocks is no less wrong on flat ground.
        _check_seed(seed)
        checked_shapes(shapes)
        return FlatTerrain()
    spec = RockFieldSpec(d_min_m=d_min_m or bin_m[0], d_max_m=d_max_m or bin_m[1], alpha=alpha,
                         size_m=size_m, embed_fraction=embed_fraction, shapes=shapes, name=preset)
    return RockTerrain(spec, seed)
