"""Compiled overlap of the rover with a terrain body, and its contact elements (Numba).

Steps 1-4 of ``geometry.py``'s construction for a rover polyhedron and a rock, or the ground,
as compiled kernels: the array versions spent their time on hundreds of numpy calls on arrays
of a few dozen numbers (one rock pair cost 0.3-1 ms, and a take-off on a rock field evaluates
thousands). The arithmetic is the same, operation for operation, so the results agree to
rounding. The rock field's other queries (which rocks are near, the gap) are in
``separation.py``.

- ``pair_elements`` / ``rocks_elements``: the contact elements of the rover with one rock, or
  with each of a list of rocks packed into shared arrays, concatenated;
- ``ground_elements``: the contact elements of the rover with the ground ``z <= 0``;
- ``ground_outlined`` / ``rocks_outlined``: the same elements with each one's cell polygon,
  for drawing (the integrator's calls do not build them);
- ``overlap_vertices``: the corners of an overlap (the contact patch, for settling);
- ``place``: a hull moved by a rotation and a translation.

Steps of a rock pair:

1. Overlap: the body with more faces is cut by each face plane of the other that some of its
   vertices lie beyond (``_cut``), first by the plane the most of them lie beyond, then the
   same again for what is left. A cut keeps the vertices with ``s = n . x - d <= 0``, adds
   one vertex per edge crossing the plane (strict sign change), interpolated from the edge's
   lower-index end so that the two faces sharing it share the vertex, and closes the hole
   with a cap face on the plane, its vertices ordered by angle about their mean. Faces left
   with fewer than 3 vertices are dropped. Each face carries whether it lies on the rock's
   surface.
2. Contact normal: the normalised sum of the Newell area vectors of the overlap faces on the
   rock's surface; if it vanishes (below ``NORMAL_SUM_TOL`` of the total face area), the
   direction from the rock's centroid to the rover's.
3-4. Columns along ``n``: every bottom face (``normal . n < -VERTICAL_TOL``, reversed so that
   it runs counter-clockwise seen from ``+n``) is intersected with every top face whose
   bounding box it overlaps in the plane normal to ``n`` (Sutherland-Hodgman). Each cell with
   positive area is one element: area, height of the top face minus that of the bottom face
   at the cell centroid, centre at mid-height. A lone bottom (top) face's shadow is the whole
   shadow: the cells are then the other side's faces unclipped.

Polyhedra are passed as the arrays of ``geometry.ConvexPolyhedron``: vertices (n, 3), face
vertex indices padded by repeating the last (F, M), face vertex counts (F,), outward unit
normals (F, 3), offsets (F,). Inside the kernels a polyhedron's faces are one flat index list
with per-face start and count. Compiled on first use and cached next to this file
(``cache=True``; ``tools/setup.sh`` does it once), so later processes load machine code.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from hop_sim.model.polygon import area_centroid, clip_polygon

__all__ = ["NORMAL_SUM_TOL", "VERTICAL_TOL", "ground_elements", "ground_outlined", "overlap_vertices",
           "pair_elements", "place", "rocks_elements", "rocks_outlined"]

#: As ``geometry.VERTICAL_TOL``: faces this close to parallel to ``n`` bound no column.
VERTICAL_TOL = 1e-12
#: As in ``geometry``: the normal sum counts as vanished below this fraction of the area.
NORMAL_SUM_TOL = 1e-9

_jit = nb.njit(cache=True, nogil=True)


@_jit
def _plane_basis(n):
    """``e1, e2`` (3,) orthonormal with ``e1 x e2 = n`` (``geometry._plane_basis``)."""
    x, y, z = n[0], n[1], n[2]
    ax, ay, az = abs(x), abs(y), abs(z)
    if ax <= ay and ax <= az:
        u, v, w = 0.0, -z, y
    elif ay <= az:
        u, v, w = z, 0.0, -x
    else:
        u, v, w = -y, x, 0.0
    norm = (u * u + v * v + w * w) ** 0.5
    u, v, w = u / norm, v / norm, w / norm
    e1 = np.array([u, v, w])
    e2 = np.array([y * w - z * v, z * u - x * w, x * v - y * u])
    return e1, e2


@_jit
def _flatten(face_index, face_count):
    """Padded face rows to a flat index list with per-face start and count."""
    nf = face_count.shape[0]
    start = np.empty(nf, np.int64)
    count = np.empty(nf, np.int64)
    total = 0
    for f in range(nf):
        start[f] = total
        count[f] = face_count[f]
        total += face_count[f]
    idx = np.empty(total, np.int64)
    for f in range(nf):
        for j in range(face_count[f]):
            idx[start[f] + j] = face_index[f, j]
    return idx, start, count


# Long, kept whole for speed: split, its steps would hand a dozen scratch arrays from call to call.
@_jit
def _cut(V, idx, start, count, N, O, onb, n, d, cap_on_body):
    """The polyhedron cut to ``n . x <= d``; ``nf = 0`` when nothing with volume is left.

    Returns ``(V, idx, start, count, N, O, onb, nf)``; the first ``nf`` rows are valid.
    """
    nv = V.shape[0]
    nf = count.shape[0]
    ns = idx.shape[0]
    s = np.empty(nv)
    for i in range(nv):
        s[i] = V[i, 0] * n[0] + V[i, 1] * n[1] + V[i, 2] * n[2] - d
    remap = np.full(nv, -1, np.int64)
    n_kept = 0
    for i in range(nv):
        if s[i] <= 0.0:
            remap[i] = n_kept
            n_kept += 1
    # Crossed edges, each once, as (lower, higher) vertex index.
    edge_lo = np.empty(ns, np.int64)
    edge_hi = np.empty(ns, np.int64)
    n_edges = 0
    out_idx = np.empty(ns + nf, np.int64)
    out_start = np.empty(nf + 1, np.int64)
    out_count = np.empty(nf + 1, np.int64)
    out_N = np.empty((nf + 1, 3))
    out_O = np.empty(nf + 1)
    out_onb = np.empty(nf + 1, np.bool_)
    n_out = 0
    slot = 0
    for f in range(nf):
        first = slot
        c = count[f]
        for j in range(c):
            a = idx[start[f] + j]
            b = idx[start[f] + (j + 1) % c]
            if s[a] <= 0.0:
                out_idx[slot] = remap[a]
                slot += 1
            if (s[a] < 0.0 and s[b] > 0.0) or (s[a] > 0.0 and s[b] < 0.0):
                lo, hi = min(a, b), max(a, b)
                e = -1
                for k in range(n_edges):
                    if edge_lo[k] == lo and edge_hi[k] == hi:
                        e = k
                        break
                if e < 0:
                    e = n_edges
                    edge_lo[e] = lo
                    edge_hi[e] = hi
                    n_edges += 1
                out_idx[slot] = n_kept + e
                slot += 1
        if slot - first >= 3:
            out_start[n_out] = first
            out_count[n_out] = slot - first
            out_N[n_out] = N[f]
            out_O[n_out] = O[f]
            out_onb[n_out] = onb[f]
            n_out += 1
        else:
            slot = first
    out_V = np.empty((n_kept + n_edges, 3))
    for i in range(nv):
        if remap[i] >= 0:
            out_V[remap[i]] = V[i]
    for k in range(n_edges):
        lo, hi = edge_lo[k], edge_hi[k]
        t = s[lo] / (s[lo] - s[hi])
        for c3 in range(3):
            out_V[n_kept + k, c3] = V[lo, c3] + t * (V[hi, c3] - V[lo, c3])
    # The cap: kept vertices on the plane, then the new ones, ordered by angle about their mean.
    cap = np.empty(nv + n_edges, np.int64)
    n_cap = 0
    for i in range(nv):
        if remap[i] >= 0 and s[i] == 0.0:
            cap[n_cap] = remap[i]
            n_cap += 1
    for k in range(n_edges):
        cap[n_cap] = n_kept + k
        n_cap += 1
    if n_cap >= 3:
        e1, e2 = _plane_basis(n)
        mean = np.zeros(3)
        for k in range(n_cap):
            mean += out_V[cap[k]]
        mean /= n_cap
        angle = np.empty(n_cap)
        for k in range(n_cap):
            r0, r1, r2 = out_V[cap[k], 0] - mean[0], out_V[cap[k], 1] - mean[1], out_V[cap[k], 2] - mean[2]
            angle[k] = np.arctan2(r0 * e2[0] + r1 * e2[1] + r2 * e2[2], r0 * e1[0] + r1 * e1[1] + r2 * e1[2])
        order = np.argsort(angle)
        final_idx = np.empty(slot + n_cap, np.int64)
        final_idx[:slot] = out_idx[:slot]
        for k in range(n_cap):
            final_idx[slot + k] = cap[order[k]]
        out_start[n_out] = slot
        out_count[n_out] = n_cap
        out_N[n_out] = n
        out_O[n_out] = d
        out_onb[n_out] = cap_on_body
        n_out += 1
        out_idx = final_idx
    return out_V, out_idx, out_start, out_count, out_N, out_O, out_onb, n_out


@_jit
def _centroid(V, idx, start, count):
    """Centroid of a solid from the fan tetrahedra of its faces about the vertex mean."""
    ref = np.zeros(3)
    for i in range(V.shape[0]):
        ref += V[i]
    ref /= V.shape[0]
    total = 0.0
    acc = np.zeros(3)
    for f in range(count.shape[0]):
        a = V[idx[start[f]]] - ref
        for j in range(1, count[f] - 1):
            b = V[idx[start[f] + j]] - ref
            c = V[idx[start[f] + j + 1]] - ref
            vol6 = (a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]))
            total += vol6
            acc += vol6 * (ref + (a + b + c) / 4.0)
    return acc / total


@_jit
def _overlap(rV, r_idx, r_start, r_count, rN, rO, bV, b_idx, b_start, b_count, bN, bO):
    """Step 1: the overlap as ``(V, idx, start, count, N, O, on_body, nf)``, ``nf = 0`` if none.
    Faces are flat index lists with per-face start and count.

    The cuts come in the order that shrinks the piece fastest: each time by the plane that
    the most vertices of the piece lie beyond. A plane no vertex lies beyond cuts nothing, now
    or later (the piece only shrinks); a plane every vertex lies on or beyond leaves nothing.
    """
    clip_body = bN.shape[0] >= rN.shape[0]
    if clip_body:
        V, idx, start, count, N, O = bV, b_idx, b_start, b_count, bN, bO
        cN, cO = rN, rO
    else:
        V, idx, start, count, N, O = rV, r_idx, r_start, r_count, rN, rO
        cN, cO = bN, bO
    onb = np.full(N.shape[0], clip_body)
    nf = N.shape[0]
    for a in range(3):
        if rV[:, a].min() >= bV[:, a].max() or bV[:, a].min() >= rV[:, a].max():
            return V, idx, start, count, N, O, onb, 0
    n_planes = cN.shape[0]
    done = np.zeros(n_planes, np.bool_)
    while True:
        best, most = -1, 0
        for j in range(n_planes):
            if done[j]:
                continue
            lo = np.inf
            beyond = 0
            for i in range(V.shape[0]):
                s = V[i, 0] * cN[j, 0] + V[i, 1] * cN[j, 1] + V[i, 2] * cN[j, 2] - cO[j]
                lo = min(lo, s)
                if s > 0.0:
                    beyond += 1
            if lo >= 0.0:
                return V, idx, start, count, N, O, onb, 0
            if beyond == 0:
                done[j] = True
            elif beyond > most:
                best, most = j, beyond
        if best < 0:
            break
        done[best] = True
        V, idx, start, count, N, O, onb, nf = _cut(V, idx, start[:nf], count[:nf], N[:nf], O[:nf], onb[:nf],
                                                   cN[best], cO[best], not clip_body)
        if nf == 0:
            break
    return V, idx, start, count, N, O, onb, nf


@_jit
def overlap_vertices(rV, rF, rC, rN, rO, bV, bF, bC, bN, bO):
    """The vertices (k, 3) of the overlap of the rover ``r*`` and the rock ``b*`` (none if they
    do not overlap with volume): for a shallow overlap, the corners of the contact patch."""
    r_idx, r_start, r_count = _flatten(rF, rC)
    b_idx, b_start, b_count = _flatten(bF, bC)
    V, _, _, _, _, _, _, nf = _overlap(rV, r_idx, r_start, r_count, rN, rO, bV, b_idx, b_start, b_count, bN, bO)
    return V.copy() if nf > 0 else np.zeros((0, 3))


@_jit
def pair_elements(rV, rF, rC, rN, rO, bV, bF, bC, bN, bO):
    """Contact elements of the rover ``r*`` with the rock ``b*`` (both in the terrain frame).

    Returns ``(centers (k, 3), area (k,), depth (k,), normal (3,))``; ``k = 0`` when they do not
    overlap with volume.
    """
    r_idx, r_start, r_count = _flatten(rF, rC)
    b_idx, b_start, b_count = _flatten(bF, bC)
    centers, area, depth, n, _, _ = _pair(rV, r_idx, r_start, r_count, rN, rO, bV, b_idx, b_start, b_count, bN, bO,
                                          False)
    return centers, area, depth, n


@_jit
def rocks_elements(rV, rF, rC, rN, rO, ids, pV, p_idx, p_fstart, p_fcount, pN, pO, rock_v0, rock_nv,
                   rock_f0, rock_nf):
    """``pair_elements`` for the rover and each rock of ``ids``, concatenated: ``(centers (K, 3),
    normals (K, 3), area (K,), depth (K,), body_id (K,))``.

    The rocks are packed: rock ``r``'s vertices are rows ``rock_v0[r]`` on of ``pV``
    (``rock_nv[r]`` of them), its faces rows ``rock_f0[r]`` on of ``p_fstart`` / ``p_fcount`` /
    ``pN`` / ``pO`` (``rock_nf[r]``), each face's vertex indices (local to the rock) at
    ``p_idx[p_fstart[f]:p_fstart[f] + p_fcount[f]]``, a rock's faces one after the other.
    """
    centers, normals, area, depth, body, _, _ = _rocks(rV, rF, rC, rN, rO, ids, pV, p_idx, p_fstart, p_fcount, pN, pO,
                                                       rock_v0, rock_nv, rock_f0, rock_nf, False)
    return centers, normals, area, depth, body


@_jit
def rocks_outlined(rV, rF, rC, rN, rO, ids, pV, p_idx, p_fstart, p_fcount, pN, pO, rock_v0, rock_nv,
                   rock_f0, rock_nf):
    """``rocks_elements`` and each element's cell polygon: ``(..., cells (K, W, 3), cell_count
    (K,))``, element ``k``'s polygon the first ``cell_count[k]`` rows of ``cells[k]``, in the
    plane through its centre normal to its normal (``_columns``)."""
    return _rocks(rV, rF, rC, rN, rO, ids, pV, p_idx, p_fstart, p_fcount, pN, pO, rock_v0, rock_nv, rock_f0,
                  rock_nf, True)


@_jit
def _rocks(rV, rF, rC, rN, rO, ids, pV, p_idx, p_fstart, p_fcount, pN, pO, rock_v0, rock_nv, rock_f0, rock_nf,
           keep):
    """``rocks_elements``, with the cells when ``keep``."""
    r_idx, r_start, r_count = _flatten(rF, rC)
    parts = []
    total = 0
    width = 1
    for r in ids:
        v0, f0, nfc = rock_v0[r], rock_f0[r], rock_nf[r]
        s0 = p_fstart[f0]
        s1 = p_fstart[f0 + nfc - 1] + p_fcount[f0 + nfc - 1]
        part = _pair(rV, r_idx, r_start, r_count, rN, rO, pV[v0:v0 + rock_nv[r]], p_idx[s0:s1],
                     p_fstart[f0:f0 + nfc] - s0, p_fcount[f0:f0 + nfc], pN[f0:f0 + nfc], pO[f0:f0 + nfc], keep)
        parts.append(part)
        total += part[1].shape[0]
        width = max(width, part[4].shape[1])
    centers = np.empty((total, 3))
    normals = np.empty((total, 3))
    area = np.empty(total)
    depth = np.empty(total)
    body = np.empty(total, np.int64)
    all_cells = np.zeros((total if keep else 0, width, 3))
    all_m = np.zeros(total if keep else 0, np.int64)
    k = 0
    for q in range(len(parts)):
        c, a, d, n, cells, cell_count = parts[q]
        m = a.shape[0]
        centers[k:k + m] = c
        area[k:k + m] = a
        depth[k:k + m] = d
        if keep:
            all_cells[k:k + m, :cells.shape[1]] = cells
            all_m[k:k + m] = cell_count
        for j in range(m):
            normals[k + j] = n
            body[k + j] = ids[q]
        k += m
    return centers, normals, area, depth, body, all_cells, all_m


@_jit
def _pair(rV, r_idx, r_start, r_count, rN, rO, bV, b_idx, b_start, b_count, bN, bO, keep):
    """``pair_elements`` on flat faces, and the cells of ``_columns``."""
    V, idx, start, count, N, O, onb, nf = _overlap(rV, r_idx, r_start, r_count, rN, rO,
                                                   bV, b_idx, b_start, b_count, bN, bO)
    if nf == 0:
        return (np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.array([0.0, 0.0, 1.0]), np.zeros((0, 0, 3)),
                np.zeros(0, np.int64))

    # Step 2: the contact normal.
    area_vec = np.zeros((nf, 3))
    pushed = np.zeros(3)
    total = 0.0
    for f in range(nf):
        p = idx[start[f]]
        acc0 = acc1 = acc2 = 0.0
        for j in range(1, count[f] - 1):
            a, b = idx[start[f] + j], idx[start[f] + j + 1]
            q0, q1, q2 = V[a, 0] - V[p, 0], V[a, 1] - V[p, 1], V[a, 2] - V[p, 2]
            r0, r1, r2 = V[b, 0] - V[p, 0], V[b, 1] - V[p, 1], V[b, 2] - V[p, 2]
            acc0 += q1 * r2 - q2 * r1
            acc1 += q2 * r0 - q0 * r2
            acc2 += q0 * r1 - q1 * r0
        area_vec[f, 0], area_vec[f, 1], area_vec[f, 2] = 0.5 * acc0, 0.5 * acc1, 0.5 * acc2
        total += np.sqrt(area_vec[f, 0] ** 2 + area_vec[f, 1] ** 2 + area_vec[f, 2] ** 2)
        if onb[f]:
            for c3 in range(3):
                pushed[c3] += area_vec[f, c3]
    size = np.sqrt(pushed[0] ** 2 + pushed[1] ** 2 + pushed[2] ** 2)
    if size > NORMAL_SUM_TOL * total:
        n = pushed / size
    else:
        away = _centroid(rV, r_idx, r_start, r_count) - _centroid(bV, b_idx, b_start, b_count)
        dist = np.sqrt(away[0] ** 2 + away[1] ** 2 + away[2] ** 2)
        n = away / dist if dist > 0.0 else np.array([0.0, 0.0, 1.0])

    centers, area, depth, cells, cell_count = _columns(V, idx, start, count, N, nf, n, keep)
    return centers, area, depth, n, cells, cell_count


# Long, kept whole for speed: split, its steps would allocate and return the face polygons and boxes.
@_jit
def _columns(V, idx, start, count, N, nf, n, keep):
    """Steps 3-4: the elements ``(centers (k, 3), area (k,), depth (k,), cells, cell_count)`` of
    the overlap (its first ``nf`` faces) as columns along the unit normal ``n``. With ``keep``,
    ``cells`` (k, W, 3) holds each element's cell polygon (first ``cell_count[k]`` rows, in
    order) in the plane through its centre normal to ``n``; without, both are empty."""
    e1, e2 = _plane_basis(n)
    nv = V.shape[0]
    flat = np.empty((nv, 2))
    height = np.empty(nv)
    for i in range(nv):
        flat[i, 0] = V[i, 0] * e1[0] + V[i, 1] * e1[1] + V[i, 2] * e1[2]
        flat[i, 1] = V[i, 0] * e2[0] + V[i, 1] * e2[1] + V[i, 2] * e2[2]
        height[i] = V[i, 0] * n[0] + V[i, 1] * n[1] + V[i, 2] * n[2]
    cos = np.empty(nf)
    n_bot = 0
    n_top = 0
    width = 0
    for f in range(nf):
        cos[f] = N[f, 0] * n[0] + N[f, 1] * n[1] + N[f, 2] * n[2]
        if cos[f] < -VERTICAL_TOL:
            n_bot += 1
        elif cos[f] > VERTICAL_TOL:
            n_top += 1
        width = max(width, count[f])
    if n_bot == 0 or n_top == 0:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((0, 0, 3)), np.zeros(0, np.int64)
    bottom = np.empty(n_bot, np.int64)
    top = np.empty(n_top, np.int64)
    ib = 0
    it = 0
    for f in range(nf):
        if cos[f] < -VERTICAL_TOL:
            bottom[ib] = f
            ib += 1
        elif cos[f] > VERTICAL_TOL:
            top[it] = f
            it += 1
    # Face polygons in the plane, bottom ones reversed, with their bounding boxes.
    polys = np.empty((nf, width, 2))
    box = np.empty((nf, 4))
    for f in range(nf):
        c = count[f]
        rev = cos[f] < -VERTICAL_TOL
        for j in range(c):
            v = idx[start[f] + (c - 1 - j if rev else j)]
            polys[f, j] = flat[v]
        box[f, 0], box[f, 1] = polys[f, :c, 0].min(), polys[f, :c, 1].min()
        box[f, 2], box[f, 3] = polys[f, :c, 0].max(), polys[f, :c, 1].max()
    n_pairs = 0
    for fb in bottom:
        for ft in top:
            if (box[fb, 0] < box[ft, 2] and box[ft, 0] < box[fb, 2]
                    and box[fb, 1] < box[ft, 3] and box[ft, 1] < box[fb, 3]):
                n_pairs += 1
    centers = np.empty((n_pairs, 3))
    area = np.empty(n_pairs)
    depth = np.empty(n_pairs)
    cells = np.empty((n_pairs if keep else 0, 2 * width, 3))
    cell_count = np.zeros(n_pairs if keep else 0, np.int64)
    k = 0
    for fb in bottom:
        for ft in top:
            if not (box[fb, 0] < box[ft, 2] and box[ft, 0] < box[fb, 2]
                    and box[fb, 1] < box[ft, 3] and box[ft, 1] < box[fb, 3]):
                continue
            if n_bot == 1:
                cell, m = polys[ft], count[ft]
            elif n_top == 1:
                cell, m = polys[fb], count[fb]
            else:
                cell, m = clip_polygon(polys[fb], count[fb], polys[ft], count[ft])
            if m < 3:
                continue
            a, cx, cy = area_centroid(cell, m)
            if not a > 0.0:
                continue
            h_bottom = h_top = 0.0
            for side in range(2):
                f = fb if side == 0 else ft
                ref = idx[start[f]]
                sx = N[f, 0] * e1[0] + N[f, 1] * e1[1] + N[f, 2] * e1[2]
                sy = N[f, 0] * e2[0] + N[f, 1] * e2[1] + N[f, 2] * e2[2]
                h = height[ref] - (sx * (cx - flat[ref, 0]) + sy * (cy - flat[ref, 1])) / cos[f]
                if side == 0:
                    h_bottom = h
                else:
                    h_top = h
            mid = 0.5 * (h_top + h_bottom)
            for c3 in range(3):
                centers[k, c3] = cx * e1[c3] + cy * e2[c3] + mid * n[c3]
            area[k] = a
            depth[k] = h_top - h_bottom
            if keep:
                for j in range(m):
                    for c3 in range(3):
                        cells[k, j, c3] = cell[j, 0] * e1[c3] + cell[j, 1] * e2[c3] + mid * n[c3]
                cell_count[k] = m
            k += 1
    return centers[:k], area[:k], depth[:k], cells[:k], cell_count[:k]


@_jit
def ground_elements(rV, rF, rC, rN, rO, sliver_tol):
    """Contact elements of the rover ``r*`` with the ground half-space ``z <= 0``:
    ``(centers (k, 3), area (k,), depth (k,))``, normal +z (``geometry.ground_contact_elements``),
    by ``_ground``."""
    centers, area, depth, _, _ = _ground(rV, rF, rC, rN, rO, sliver_tol, False)
    return centers, area, depth


@_jit
def ground_outlined(rV, rF, rC, rN, rO, sliver_tol):
    """``ground_elements`` and each element's cell polygon: ``(..., cells (k, W, 3), cell_count
    (k,))``, element ``k``'s polygon the first ``cell_count[k]`` rows of ``cells[k]``, on the
    horizontal plane through its centre."""
    return _ground(rV, rF, rC, rN, rO, sliver_tol, True)


# Long, kept whole for speed: the fast path runs at every step on the ground; split, it would allocate per face.
@_jit
def _ground(rV, rF, rC, rN, rO, sliver_tol, keep):
    """The elements of ``ground_elements``, and with ``keep`` their cells (else empty).

    The fast path when no up-facing face (``n_z > sliver_tol``) dips below the ground and
    some vertex is above it: each down-facing face cut to ``z <= 0`` is one element, its area
    and centroid from the cut polygon's shoelace, taken relative to the face's lowest vertex,
    its depth that of the face over the centroid. Otherwise the rover is cut by ``z = 0`` (the
    cap on the ground) and split into columns along +z.
    """
    nv = rV.shape[0]
    z_lo, z_hi = np.inf, -np.inf
    for i in range(nv):
        z_lo = min(z_lo, rV[i, 2])
        z_hi = max(z_hi, rV[i, 2])
    if z_lo >= 0.0:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((0, 0, 3)), np.zeros(0, np.int64)
    nf = rC.shape[0]
    low = np.zeros(nf, np.bool_)
    general = z_hi <= 0.0
    for f in range(nf):
        for j in range(rC[f]):
            if rV[rF[f, j], 2] < 0.0:
                low[f] = True
                break
        if low[f] and rN[f, 2] > sliver_tol:
            general = True
    idx, start, count = _flatten(rF, rC)
    if general:
        up = np.array([0.0, 0.0, 1.0])
        V, idx, start, count, N, O, onb, n_out = rV, idx, start, count, rN, rO, np.zeros(nf, np.bool_), nf
        if z_hi > 0.0:
            V, idx, start, count, N, O, onb, n_out = _cut(rV, idx, start, count, rN, rO, onb, up, 0.0, True)
            if n_out == 0:
                return np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((0, 0, 3)), np.zeros(0, np.int64)
        return _columns(V, idx, start, count, N, n_out, up, keep)
    centers = np.empty((nf, 3))
    area = np.empty(nf)
    depth = np.empty(nf)
    cells = np.empty((nf if keep else 0, rF.shape[1] + 1, 3))
    cell_count = np.zeros(nf if keep else 0, np.int64)
    k = 0
    for f in range(nf):
        if not (low[f] and rN[f, 2] < -VERTICAL_TOL):
            continue
        c = rC[f]
        o = rF[f, 0]
        for j in range(1, c):
            if rV[rF[f, j], 2] < rV[o, 2]:
                o = rF[f, j]
        ox, oy, oz = rV[o, 0], rV[o, 1], rV[o, 2]
        twice = 0.0
        mx = 0.0
        my = 0.0
        lx, ly, hx, hy = np.inf, np.inf, -np.inf, -np.inf
        leave_x = leave_y = enter_x = enter_y = 0.0
        for j in range(c):
            a = rF[f, j]
            b = rF[f, (j + 1) % c]
            lx, hx = min(lx, rV[a, 0]), max(hx, rV[a, 0])
            ly, hy = min(ly, rV[a, 1]), max(hy, rV[a, 1])
            za, zb = rV[a, 2], rV[b, 2]
            ax, ay = rV[a, 0] - ox, rV[a, 1] - oy
            bx, by = rV[b, 0] - ox, rV[b, 1] - oy
            below_a, below_b = za <= 0.0, zb <= 0.0
            if below_a != below_b:
                t = za / (za - zb)
                hit_x, hit_y = ax + t * (bx - ax), ay + t * (by - ay)
            else:
                hit_x, hit_y = ax, ay
            if keep:
                # The face cut to z <= 0, in order: each vertex below, then where an edge crosses.
                if below_a:
                    cells[k, cell_count[k], 0], cells[k, cell_count[k], 1] = ax + ox, ay + oy
                    cell_count[k] += 1
                if below_a != below_b:
                    cells[k, cell_count[k], 0], cells[k, cell_count[k], 1] = hit_x + ox, hit_y + oy
                    cell_count[k] += 1
            sx, sy = (ax, ay) if below_a else (hit_x, hit_y)
            ex, ey = (bx, by) if below_b else (hit_x, hit_y)
            if below_a and not below_b:
                leave_x, leave_y = hit_x, hit_y
            elif below_b and not below_a:
                enter_x, enter_y = hit_x, hit_y
            cr = sx * ey - sy * ex
            twice += cr
            mx += (sx + ex) * cr
            my += (sy + ey) * cr
        # The cap edge on z = 0, from where the boundary leaves the half-space to where it re-enters.
        cr = leave_x * enter_y - leave_y * enter_x
        twice += cr
        mx += (leave_x + enter_x) * cr
        my += (leave_y + enter_y) * cr
        if not 0.5 * twice < 0.0:  # down-facing faces run clockwise seen from above
            if keep:
                cell_count[k] = 0
            continue
        cx = min(max(ox + mx / (3.0 * twice), lx), hx)
        cy = min(max(oy + my / (3.0 * twice), ly), hy)
        z_bot = oz - (rN[f, 0] / rN[f, 2] * (cx - ox) + rN[f, 1] / rN[f, 2] * (cy - oy))
        centers[k, 0], centers[k, 1], centers[k, 2] = cx, cy, 0.5 * z_bot
        area[k] = -0.5 * twice
        depth[k] = -z_bot
        if keep:
            cells[k, :, 2] = 0.5 * z_bot
        k += 1
    return centers[:k], area[:k], depth[:k], cells[:k], cell_count[:k]


@_jit
def place(bV, bN, bO, rot, t):
    """The hull with body-frame vertices ``bV`` (n, 3), face normals ``bN`` (F, 3) and offsets
    ``bO`` (F,) moved by ``x' = rot x + t``: ``(V, N, O)`` (``ConvexPolyhedron.moved``)."""
    V = np.empty_like(bV)
    N = np.empty_like(bN)
    O = np.empty_like(bO)
    for i in range(bV.shape[0]):
        for a in range(3):
            V[i, a] = rot[a, 0] * bV[i, 0] + rot[a, 1] * bV[i, 1] + rot[a, 2] * bV[i, 2] + t[a]
    for f in range(bN.shape[0]):
        for a in range(3):
            N[f, a] = rot[a, 0] * bN[f, 0] + rot[a, 1] * bN[f, 1] + rot[a, 2] * bN[f, 2]
        O[f] = bO[f] + N[f, 0] * t[0] + N[f, 1] * t[1] + N[f, 2] * t[2]
    return V, N, O
