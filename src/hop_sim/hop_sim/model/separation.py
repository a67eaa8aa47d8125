"""Compiled queries of a rock field (Numba): which rocks are near the rover, and its gap.

The kernels behind ``terrain.RockTerrain``'s grid and its gap (the separating-axis values
``h_k`` of the terrain module's docstring), on the rock field's flat per-rock arrays:

- ``near_rocks``: the rocks whose bounding boxes come near a box, from the uniform grid;
- ``top_over``: the highest rock top over the grid cells a box touches;
- ``candidates``: the rocks the rover may overlap (grid cells, bounds), every rock it overlaps
  among them;
- ``separations``: the separating-axis values ``h_k`` for a list of rocks;
- ``terrain_gap``: the terrain's gap (``RockTerrain.gap``), closest rocks first;
- ``terrain_gap_sign``: a value with the gap's sign, cheaper in contact (``RockTerrain.gap_sign``);
- ``rover_planes``: the rover hull's face planes and edge and corner directions from its
  vertices;
- ``gram_matches``: whether vertices are a rigid motion of a known hull's;
- ``gap_of`` and ``gap_sign_of``: the gap and its sign for any terrain from compiled code, by
  the terrain's ``gap_sign_arguments`` (none: flat ground).

Compiled on first use and cached next to this file (``cache=True``; ``tools/setup.sh`` does it
once), so later processes load machine code.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numba.extending import overload

__all__ = ["candidates", "gap_of", "gap_sign_of", "gram_matches", "near_rocks", "rover_planes", "separations",
           "terrain_gap", "terrain_gap_sign", "top_over"]

_jit = nb.njit(cache=True, nogil=True)


@_jit
def gram_matches(V, gram, rtol):
    """Whether the Gram matrix of the centred vertices ``V`` (n, 3) equals ``gram`` (n, n) to
    ``rtol`` times its largest diagonal entry: the same hull, rigidly moved, row for row."""
    n = V.shape[0]
    mean = np.zeros(3)
    for i in range(n):
        mean += V[i]
    mean /= n
    c = V - mean
    tol = 0.0
    for i in range(n):
        tol = max(tol, c[i, 0] * c[i, 0] + c[i, 1] * c[i, 1] + c[i, 2] * c[i, 2])
    tol *= rtol
    for i in range(n):
        for j in range(n):
            if abs(c[i, 0] * c[j, 0] + c[i, 1] * c[j, 1] + c[i, 2] * c[j, 2] - gram[i, j]) > tol:
                return False
    return True


@_jit
def _unit_cross(u, w, parallel_tol):
    """``unit(u x w)``, or +z where the two are parallel (they span no axis)."""
    x = u[1] * w[2] - u[2] * w[1]
    y = u[2] * w[0] - u[0] * w[2]
    z = u[0] * w[1] - u[1] * w[0]
    norm = np.sqrt(x * x + y * y + z * z)
    if norm > parallel_tol:
        return x / norm, y / norm, z / norm
    return 0.0, 0.0, 1.0


# Long, kept whole for speed: split, its per-rock loops would pass the shared extents from call to call.
@_jit
def separations(ids, V, normals, corners, edges, verts, vert_start, vert_count, axes, axis_start,
                axis_count, rock_edges, edge_start, edge_count, bound, tighten, margin, parallel_tol):
    """The separating-axis values ``h_k`` of ``terrain.RockTerrain`` for rocks ``ids``.

    ``V`` (n, 3): the rover's vertices; ``normals`` (F, 3) its face normals (faces through
    ``V``), ``corners`` (C, 3) the summed normals at its edges and corners, ``edges`` (D, 2)
    vertex pairs, one per class of parallel edges. Per rock ``r`` (ragged, by start and count):
    its cut vertices ``verts``, its face axes ``axes`` (rows ``x, y, z, lo, hi``: unit axis and
    the rock's extent along it), its edge directions ``rock_edges``. ``margin`` is ``delta``.

    Exact where ``h_k < bound``; elsewhere a value >= ``bound``. With ``tighten`` the bound
    drops to the smallest value decided without edge pairs (the gap wants the minimum only).
    """
    k = ids.shape[0]
    nv = V.shape[0]
    nf = normals.shape[0]
    n_shared = nf + 3 + corners.shape[0]
    shared = np.zeros((n_shared, 3))
    shared[:nf] = normals
    for c in range(3):
        shared[nf + c, c] = 1.0
    shared[nf + 3:] = corners
    rover_lo = np.full(n_shared, np.inf)
    rover_hi = np.full(n_shared, -np.inf)
    for i in range(nv):
        for a in range(n_shared):
            val = V[i, 0] * shared[a, 0] + V[i, 1] * shared[a, 1] + V[i, 2] * shared[a, 2]
            rover_lo[a] = min(rover_lo[a], val)
            rover_hi[a] = max(rover_hi[a], val)
    sep = np.empty(k)
    depth = np.empty(k)
    rock_lo = np.empty(n_shared)
    rock_hi = np.empty(n_shared)
    on = np.empty(nv)
    slack = np.empty(nv)
    for q in range(k):
        r = ids[q]
        rock_lo[:] = np.inf
        rock_hi[:] = -np.inf
        # Deepest rock vertex inside the rover, from the same extents as the separations, so
        # that a vertex poking through a face gives exactly minus that face's separation.
        rock_in_rover = -np.inf
        for p in range(vert_start[r], vert_start[r] + vert_count[r]):
            inner = np.inf
            for a in range(n_shared):
                val = verts[p, 0] * shared[a, 0] + verts[p, 1] * shared[a, 1] + verts[p, 2] * shared[a, 2]
                rock_lo[a] = min(rock_lo[a], val)
                rock_hi[a] = max(rock_hi[a], val)
                if a < nf:
                    inner = min(inner, rover_hi[a] - val)
            rock_in_rover = max(rock_in_rover, inner)
        s = -np.inf
        for a in range(n_shared):
            s = max(s, max(rock_lo[a] - rover_hi[a], rover_lo[a] - rock_hi[a]))
        slack[:] = np.inf
        for row in range(axis_start[r], axis_start[r] + axis_count[r]):
            lo, hi = axes[row, 3], axes[row, 4]
            on_lo, on_hi = np.inf, -np.inf
            for i in range(nv):
                on[i] = V[i, 0] * axes[row, 0] + V[i, 1] * axes[row, 1] + V[i, 2] * axes[row, 2]
                on_lo = min(on_lo, on[i])
                on_hi = max(on_hi, on[i])
                slack[i] = min(slack[i], min(hi - on[i], on[i] - lo))
            s = max(s, max(lo - on_hi, on_lo - hi))
        rover_in_rock = -np.inf
        for i in range(nv):
            rover_in_rock = max(rover_in_rock, min(slack[i], V[i, 2] - rock_lo[nf + 2]))
        sep[q] = s
        depth[q] = max(rock_in_rover, rover_in_rock)

    h = sep.copy()
    undecided = np.empty(k, np.bool_)
    decided_min = np.inf
    for q in range(k):
        undecided[q] = sep[q] < min(margin, -depth[q])
        if not undecided[q]:
            decided_min = min(decided_min, sep[q])
    if tighten:
        bound = min(bound, decided_min)
    n_dirs = edges.shape[0]
    dirs = np.empty((n_dirs, 3))
    for e in range(n_dirs):
        d = V[edges[e, 1]] - V[edges[e, 0]]
        dirs[e] = d / np.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    for q in range(k):
        if not (undecided[q] and sep[q] < bound):
            continue
        r = ids[q]
        edge_sep = -np.inf
        for e in range(n_dirs):
            for w in range(edge_start[r], edge_start[r] + edge_count[r]):
                ax, ay, az = _unit_cross(dirs[e], rock_edges[w], parallel_tol)
                p_lo, p_hi = np.inf, -np.inf
                for p in range(vert_start[r], vert_start[r] + vert_count[r]):
                    val = verts[p, 0] * ax + verts[p, 1] * ay + verts[p, 2] * az
                    p_lo = min(p_lo, val)
                    p_hi = max(p_hi, val)
                v_lo, v_hi = np.inf, -np.inf
                for i in range(nv):
                    val = V[i, 0] * ax + V[i, 1] * ay + V[i, 2] * az
                    v_lo = min(v_lo, val)
                    v_hi = max(v_hi, val)
                edge_sep = max(edge_sep, max(p_lo - v_hi, v_lo - p_hi))
        h[q] = max(sep[q], min(min(edge_sep, margin), -depth[q]))
    return h


@_jit
def rover_planes(V, faces, fans):
    """Face normals (F, 3) and offsets (F,) of the rover hull with vertices ``V`` from one
    counter-clockwise vertex triple per face (``faces``), and the edge and corner directions
    (summed normals of the faces around each edge and vertex, ``fans`` rows, padded by
    repeating the first)."""
    nf = faces.shape[0]
    normals = np.empty((nf, 3))
    offsets = np.empty(nf)
    for f in range(nf):
        a, b, c = V[faces[f, 0]], V[faces[f, 1]], V[faces[f, 2]]
        u = b - a
        w = c - a
        x = u[1] * w[2] - u[2] * w[1]
        y = u[2] * w[0] - u[0] * w[2]
        z = u[0] * w[1] - u[1] * w[0]
        norm = np.sqrt(x * x + y * y + z * z)
        normals[f, 0], normals[f, 1], normals[f, 2] = x / norm, y / norm, z / norm
        offsets[f] = normals[f, 0] * a[0] + normals[f, 1] * a[1] + normals[f, 2] * a[2]
    corners = np.zeros((fans.shape[0], 3))
    for e in range(fans.shape[0]):
        for j in range(fans.shape[1]):
            corners[e] += normals[fans[e, j]]
        corners[e] /= np.sqrt(corners[e, 0] ** 2 + corners[e, 1] ** 2 + corners[e, 2] ** 2)
    return normals, offsets, corners


@_jit
def _lower_bound(r, lo, hi, normals, offsets, centers, diameters, rock_lo, rock_hi):
    """A lower bound of ``h_k`` for rock ``r`` and the rover with bounding box [lo, hi] and
    faces ``normals . x <= offsets``: the separation of the bounding boxes, and along each rover
    face normal the separation of the rock's circumscribed sphere (which holds the cut rock)."""
    box = -np.inf
    for a in range(3):
        box = max(box, max(rock_lo[r, a] - hi[a], lo[a] - rock_hi[r, a]))
    sphere = -np.inf
    for f in range(normals.shape[0]):
        sphere = max(sphere, centers[r, 0] * normals[f, 0] + centers[r, 1] * normals[f, 1]
                     + centers[r, 2] * normals[f, 2] - offsets[f])
    return max(box, sphere - 0.5 * diameters[r])


@_jit
def _bounds(V):
    """The axis-aligned bounding box (lowest, highest corner) (3,) (3,) of the points ``V``."""
    lo = np.empty(3)
    hi = np.empty(3)
    for a in range(3):
        lo[a] = V[:, a].min()
        hi[a] = V[:, a].max()
    return lo, hi


@_jit
def candidates(V, N, O, half, cell, nx, reach, order, cell_start, rock_lo, rock_hi, centers, diameters):
    """The rocks (ids) the rover hull (vertices ``V``, faces ``N . x <= O``) may overlap: their
    bounding boxes overlap the hull's (``near_rocks``) and the lower bound of ``h_k`` is negative
    (``_lower_bound``). Every rock it overlaps is among them; the contact elements of the others
    are empty."""
    lo, hi = _bounds(V)
    near = near_rocks(lo, hi, 0.0, half, cell, nx, reach, order, cell_start, rock_lo, rock_hi)
    found = np.empty(near.shape[0], np.int64)
    n_found = 0
    for r in near:
        if _lower_bound(r, lo, hi, N, O, centers, diameters, rock_lo, rock_hi) < 0.0:
            found[n_found] = r
            n_found += 1
    return found[:n_found]


@_jit
def top_over(x0, x1, y0, y1, half, cell, nx, cell_top):
    """The highest rock top (m, at least 0) over the grid cells (``cell`` wide, ``nx`` a side,
    the square of half-side ``half`` centred on the origin) that the box [x0, x1] x [y0, y1]
    touches: an upper bound of the terrain height over it."""
    last = nx - 1
    i0 = min(max(int(np.floor((x0 + half) / cell)), 0), last)
    i1 = min(max(int(np.floor((x1 + half) / cell)), 0), last)
    j0 = min(max(int(np.floor((y0 + half) / cell)), 0), last)
    j1 = min(max(int(np.floor((y1 + half) / cell)), 0), last)
    top = 0.0
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            top = max(top, cell_top[j, i])
    return top


@_jit
def near_rocks(lo, hi, margin, half, cell, nx, reach, order, cell_start, rock_lo, rock_hi):
    """Rocks whose bounding boxes come closer than ``margin`` (m, may be negative) to the box
    [lo, hi] along each axis, looking only at the grid cells around the box (rocks listed
    cell by cell in ``order``, cell ``c``'s at ``cell_start[c]:cell_start[c + 1]``; ``reach``:
    the farthest a rock's box reaches from its cell's rocks' centres)."""
    r_all = reach + margin
    i0 = max(int(np.floor((lo[0] - r_all + half) / cell)), 0)
    i1 = min(int(np.floor((hi[0] + r_all + half) / cell)), nx - 1)
    j0 = max(int(np.floor((lo[1] - r_all + half) / cell)), 0)
    j1 = min(int(np.floor((hi[1] + r_all + half) / cell)), nx - 1)
    if i0 > i1 or j0 > j1:
        return np.empty(0, np.int64)
    cap = 0
    for j in range(j0, j1 + 1):
        cap += cell_start[j * nx + i1 + 1] - cell_start[j * nx + i0]
    found = np.empty(cap, np.int64)
    n = 0
    for j in range(j0, j1 + 1):
        for slot in range(cell_start[j * nx + i0], cell_start[j * nx + i1 + 1]):
            r = order[slot]
            close = True
            for a in range(3):
                if not (rock_lo[r, a] - hi[a] < margin and lo[a] - rock_hi[r, a] < margin):
                    close = False
                    break
            if close:
                found[n] = r
                n += 1
    return found[:n]


@_jit
def terrain_gap(V, faces, fans, edges, cap, half, cell, nx, reach, order, cell_start, cell_top, rock_lo,
                rock_hi, centers, diameters, verts, vert_start, vert_count, axes, axis_start, axis_count,
                rock_edges, edge_start, edge_count, margin, parallel_tol, batch):
    """``RockTerrain.gap`` for the rover vertices ``V`` (hull topology ``faces``, ``fans``,
    ``edges``): ``min(cap, lowest vertex z, min over rocks of h_k)``.

    Rocks are looked at closest first by a cheap lower bound of ``h_k`` (box separation, and
    the rock's circumscribed sphere against each rover face), in batches of ``batch``: a rock
    whose bound is above the smallest value found so far cannot be the minimum. First the
    rocks whose boxes overlap the rover's; only if none overlaps, the rocks within reach.
    """
    best = min(V[:, 2].min(), cap)
    lo, hi = _bounds(V)
    # In flight: no rock top within `best` below the rover anywhere near it.
    if best > 0.0 and lo[2] - top_over(lo[0] - best, hi[0] + best, lo[1] - best, hi[1] + best,
                                       half, cell, nx, cell_top) >= best:
        return best
    normals, offsets, corners = rover_planes(V, faces, fans)
    near = near_rocks(lo, hi, min(best, 0.0), half, cell, nx, reach, order, cell_start, rock_lo, rock_hi)
    best = _min_separation(near, V, lo, hi, normals, offsets, corners, edges, best, centers, diameters,
                           rock_lo, rock_hi, verts, vert_start, vert_count, axes, axis_start, axis_count,
                           rock_edges, edge_start, edge_count, margin, parallel_tol, batch)
    if best > 0.0:
        wider = near_rocks(lo, hi, best, half, cell, nx, reach, order, cell_start, rock_lo, rock_hi)
        keep = np.ones(wider.shape[0], np.bool_)
        for q in range(wider.shape[0]):
            for r in near:
                if wider[q] == r:
                    keep[q] = False
                    break
        best = _min_separation(wider[keep], V, lo, hi, normals, offsets, corners, edges, best, centers,
                               diameters, rock_lo, rock_hi, verts, vert_start, vert_count, axes, axis_start,
                               axis_count, rock_edges, edge_start, edge_count, margin, parallel_tol, batch)
    return best


@_jit
def terrain_gap_sign(V, faces, fans, edges, cap, half, cell, nx, reach, order, cell_start, cell_top, rock_lo,
                     rock_hi, centers, diameters, verts, vert_start, vert_count, axes, axis_start, axis_count,
                     rock_edges, edge_start, edge_count, margin, parallel_tol, batch):
    """A value with the sign of ``terrain_gap`` (negative, zero or positive exactly when it is),
    cheaper in contact: the lowest vertex height if it is below the ground, else the first
    negative ``h_k`` (exact below 0) of the rocks whose boxes overlap the rover's, taken by
    their lower bound, lowest first; where none is negative, ``terrain_gap`` itself. Every
    rock that makes the gap negative has a negative lower bound and is among them."""
    lowest = V[:, 2].min()
    if lowest < 0.0:
        return lowest
    lo, hi = _bounds(V)
    near = near_rocks(lo, hi, 0.0, half, cell, nx, reach, order, cell_start, rock_lo, rock_hi)
    if near.shape[0] > 0:
        normals, offsets, corners = rover_planes(V, faces, fans)
        bound = np.empty(near.shape[0])
        for q in range(near.shape[0]):
            bound[q] = _lower_bound(near[q], lo, hi, normals, offsets, centers, diameters, rock_lo, rock_hi)
        for q in np.argsort(bound):
            if bound[q] >= 0.0:
                break
            h = separations(near[q:q + 1], V, normals, corners, edges, verts, vert_start, vert_count, axes,
                            axis_start, axis_count, rock_edges, edge_start, edge_count, 0.0, False, margin,
                            parallel_tol)
            if h[0] < 0.0:
                return h[0]
    return terrain_gap(V, faces, fans, edges, cap, half, cell, nx, reach, order, cell_start, cell_top, rock_lo,
                       rock_hi, centers, diameters, verts, vert_start, vert_count, axes, axis_start, axis_count,
                       rock_edges, edge_start, edge_count, margin, parallel_tol, batch)


@_jit
def _min_separation(ids, V, lo, hi, normals, offsets, corners, edges, best, centers, diameters, rock_lo,
                    rock_hi, verts, vert_start, vert_count, axes, axis_start, axis_count, rock_edges,
                    edge_start, edge_count, margin, parallel_tol, batch):
    """``min(best, min over rocks ids of h_k)``, closest rocks first (``terrain_gap``). The first
    batch holds every rock the bounds cannot rule out of an overlap."""
    k = ids.shape[0]
    if k == 0:
        return best
    bound = np.empty(k)
    for q in range(k):
        bound[q] = _lower_bound(ids[q], lo, hi, normals, offsets, centers, diameters, rock_lo, rock_hi)
    order = np.argsort(bound)
    ids = ids[order]
    bound = bound[order]
    done = 0
    size = max(batch, int(np.searchsorted(bound, 0.0)))
    while done < k and bound[done] < best:
        stop = min(done + size, int(np.searchsorted(bound, best)))
        h = separations(ids[done:stop], V, normals, corners, edges, verts, vert_start, vert_count, axes,
                        axis_start, axis_count, rock_edges, edge_start, edge_count, best, True, margin,
                        parallel_tol)
        best = min(best, h.min())
        done, size = stop, batch
    return best


def gap_of(V, arguments):
    """The terrain's gap for the rover vertices ``V`` (n, 3), given the terrain's
    ``gap_sign_arguments``: on flat ground (none) the lowest vertex's height, on a rock field
    ``terrain_gap(V, *arguments)``. Compiled code calls it; Python calls the terrain's ``gap``."""
    return V[:, 2].min() if len(arguments) == 0 else terrain_gap(V, *arguments)


def gap_sign_of(V, arguments):
    """``gap_of``'s sign as ``terrain_gap_sign`` gives it (flat ground: the gap itself)."""
    return V[:, 2].min() if len(arguments) == 0 else terrain_gap_sign(V, *arguments)


@overload(gap_of, jit_options={"cache": True, "nogil": True})
def _gap_of(V, arguments):
    if len(arguments) == 0:
        return lambda V, arguments: V[:, 2].min()
    return lambda V, arguments: terrain_gap(V, *arguments)


@overload(gap_sign_of, jit_options={"cache": True, "nogil": True})
def _gap_sign_of(V, arguments):
    if len(arguments) == 0:
        return lambda V, arguments: V[:, 2].min()
    return lambda V, arguments: terrain_gap_sign(V, *arguments)
