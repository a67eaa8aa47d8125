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
   surface. Bodies with apart bounding boxes, or one beyond a face plane of the other, are
   answered at once (``_apart``). The pieces live in scratch made once a call (``overlap_scratch``).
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

from hop_sim.model.overlap_scratch import (_after_cut, _column_room, _copied, _cut_room, _element_room, _longer,
                                           _piece, _work, _work_for)
from hop_sim.model.polygon import area_centroid, clip_polygon

__all__ = ["NORMAL_SUM_TOL", "VERTICAL_TOL", "ground_elements", "ground_outlined", "overlap_vertices",
           "pair_elements", "place", "rocks_elements", "rocks_outlined"]

#: As ``geometry.VERTICAL_TOL``: faces this close to parallel to ``n`` bound no column.
VERTICAL_TOL = 1e-12
#: As in ``geometry``: the normal sum counts as vanished below this fraction of the area.
NORMAL_SUM_TOL = 1e-9
#: Bodies one of which lies farther than this (m) beyond a face plane of the other do not
#: overlap (``_overlap``): far above the rounding of the cuts (~1e-15 m) and of a rock's
#: vertices on its planes.
SEPARATION_TOL = 1e-9

_jit = nb.njit(cache=True, nogil=True)
# For kernels that take scratch as tuples of arrays (``overlap_scratch``): a tuple passed to a
# compiled call updates each array's reference count, which costs more than a small step.
_jit_inline = nb.njit(cache=True, nogil=True, inline='always')


@_jit
def _plane_basis(n):
    """``e1, e2`` (3-tuples) orthonormal with ``e1 x e2 = n`` (``geometry._plane_basis``)."""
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
    return (u, v, w), (y * w - z * v, z * u - x * w, x * v - y * u)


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
@_jit_inline
def _cut(src, nv, nf, n, d, cap_on_body, dst, scratch):
    """The piece ``src`` (``_piece``; its first ``nv`` vertices and ``nf`` faces) cut to
    ``n . x <= d``, written into the piece ``dst`` with the scratch ``scratch`` (``_cut_room``),
    or into bigger ones where those have not the room. Returns ``(piece, nv, nf)``, ``nf = 0``
    when nothing with volume is left."""
    V, idx, start, count, N, O, onb = src
    ns = 0
    for f in range(nf):
        ns += count[f]
    most_v, most_s, most_f = _after_cut(nv, ns, nf)
    if dst[0].shape[0] < most_v or dst[1].shape[0] < most_s or dst[2].shape[0] < most_f:
        dst = _piece(most_v, most_s, most_f)
    s, remap, edge_lo, edge_hi, cap, angle = scratch
    if s.shape[0] < nv or edge_lo.shape[0] < ns:
        s, remap, edge_lo, edge_hi, cap, angle = _cut_room(nv, ns)
    out_V, out_idx, out_start, out_count, out_N, out_O, out_onb = dst
    for i in range(nv):
        s[i] = V[i, 0] * n[0] + V[i, 1] * n[1] + V[i, 2] * n[2] - d
    n_kept = 0
    for i in range(nv):
        remap[i] = -1
        if s[i] <= 0.0:
            remap[i] = n_kept
            n_kept += 1
    # Crossed edges, each once, as (lower, higher) vertex index.
    n_edges = 0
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
            for c3 in range(3):
                out_N[n_out, c3] = N[f, c3]
            out_O[n_out] = O[f]
            out_onb[n_out] = onb[f]
            n_out += 1
        else:
            slot = first
    for i in range(nv):
        if remap[i] >= 0:
            for c3 in range(3):
                out_V[remap[i], c3] = V[i, c3]
    for k in range(n_edges):
        lo, hi = edge_lo[k], edge_hi[k]
        t = s[lo] / (s[lo] - s[hi])
        for c3 in range(3):
            out_V[n_kept + k, c3] = V[lo, c3] + t * (V[hi, c3] - V[lo, c3])
    # The cap: kept vertices on the plane, then the new ones, ordered by angle about their mean.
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
        m0 = m1 = m2 = 0.0
        for k in range(n_cap):
            m0 += out_V[cap[k], 0]
            m1 += out_V[cap[k], 1]
            m2 += out_V[cap[k], 2]
        m0, m1, m2 = m0 / n_cap, m1 / n_cap, m2 / n_cap
        for k in range(n_cap):
            r0, r1, r2 = out_V[cap[k], 0] - m0, out_V[cap[k], 1] - m1, out_V[cap[k], 2] - m2
            angle[k] = np.arctan2(r0 * e2[0] + r1 * e2[1] + r2 * e2[2], r0 * e1[0] + r1 * e1[1] + r2 * e1[2])
        order = np.argsort(angle[:n_cap])
        for k in range(n_cap):
            out_idx[slot + k] = cap[order[k]]
        out_start[n_out] = slot
        out_count[n_out] = n_cap
        for c3 in range(3):
            out_N[n_out, c3] = n[c3]
        out_O[n_out] = d
        out_onb[n_out] = cap_on_body
        n_out += 1
    return dst, n_kept + n_edges, n_out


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
def _beyond_a_face(P, N, O):
    """Whether every point ``P`` lies more than ``SEPARATION_TOL`` beyond one of the planes
    ``N . x = O``."""
    for f in range(N.shape[0]):
        lo = np.inf
        for i in range(P.shape[0]):
            lo = min(lo, P[i, 0] * N[f, 0] + P[i, 1] * N[f, 1] + P[i, 2] * N[f, 2] - O[f])
        if lo > SEPARATION_TOL:
            return True
    return False


@_jit
def _apart(rV, rN, rO, bV, bN, bO):
    """Whether two bodies certainly do not overlap with volume: their bounding boxes at most
    touch, or one lies beyond a face plane of the other (``SEPARATION_TOL``). ``_overlap`` would
    find the same, after its cuts: its pieces stay in each body to rounding."""
    for a in range(3):
        r_lo, r_hi = np.inf, -np.inf
        for i in range(rV.shape[0]):
            r_lo, r_hi = min(r_lo, rV[i, a]), max(r_hi, rV[i, a])
        b_lo, b_hi = np.inf, -np.inf
        for i in range(bV.shape[0]):
            b_lo, b_hi = min(b_lo, bV[i, a]), max(b_hi, bV[i, a])
        if r_lo >= b_hi or b_lo >= r_hi:
            return True
    return _beyond_a_face(rV, bN, bO) or _beyond_a_face(bV, rN, rO)


@_jit
def _most_beyond(V, nv, cN, cO, done):
    """The plane ``cN . x = cO`` not ``done`` that the most of the first ``nv`` vertices ``V`` lie
    beyond: its index, -1 if none has any beyond, -2 if one has them all on or beyond. A plane no
    vertex lies beyond cuts nothing, now or later (the piece only shrinks): it is marked done."""
    best, most = -1, 0
    for j in range(cN.shape[0]):
        if done[j]:
            continue
        lo = np.inf
        beyond = 0
        for i in range(nv):
            s = V[i, 0] * cN[j, 0] + V[i, 1] * cN[j, 1] + V[i, 2] * cN[j, 2] - cO[j]
            lo = min(lo, s)
            if s > 0.0:
                beyond += 1
        if lo >= 0.0:
            return -2
        if beyond == 0:
            done[j] = True
        elif beyond > most:
            best, most = j, beyond
    return best


@_jit_inline
def _overlap(rV, r_idx, r_start, r_count, rN, rO, bV, b_idx, b_start, b_count, bN, bO, work):
    """Step 1: the overlap as ``(piece, nv, nf)`` (``_piece``), ``nf = 0`` if none, cut in the
    pieces of ``work`` (``_work``) in turn. Faces are flat index lists with per-face start and
    count.

    The cuts come in the order that shrinks the piece fastest: each time by the plane that
    the most vertices of the piece lie beyond (``_most_beyond``). For bodies not ``_apart``.
    """
    room, spare, scratch, done, _ = work
    clip_body = bN.shape[0] >= rN.shape[0]
    if clip_body:
        V, idx, start, count, N, O = bV, b_idx, b_start, b_count, bN, bO
        cN, cO = rN, rO
    else:
        V, idx, start, count, N, O = rV, r_idx, r_start, r_count, rN, rO
        cN, cO = bN, bO
    if done.shape[0] < cN.shape[0]:
        done = np.empty(cN.shape[0], np.bool_)
    done[:] = False
    best = _most_beyond(V, V.shape[0], cN, cO, done)
    if best == -2:
        return room, 0, 0
    piece = _copied(V, idx, start, count, N, O, clip_body, room)
    nv, nf = V.shape[0], count.shape[0]
    while best >= 0:
        done[best] = True
        cut, nv, nf = _cut(piece, nv, nf, cN[best], cO[best], not clip_body, spare, scratch)
        spare, piece = piece, cut
        if nf == 0:
            break
        best = _most_beyond(piece[0], nv, cN, cO, done)
        if best == -2:
            return piece, nv, 0
    return piece, nv, nf


@_jit
def overlap_vertices(rV, rF, rC, rN, rO, bV, bF, bC, bN, bO):
    """The vertices (k, 3) of the overlap of the rover ``r*`` and the rock ``b*`` (none if they
    do not overlap with volume): for a shallow overlap, the corners of the contact patch."""
    r_idx, r_start, r_count = _flatten(rF, rC)
    b_idx, b_start, b_count = _flatten(bF, bC)
    if _apart(rV, rN, rO, bV, bN, bO):
        return np.zeros((0, 3))
    work = _work_for(rV, r_idx, rN, rF, bV, b_idx, bN, bF)
    piece, nv, nf = _overlap(rV, r_idx, r_start, r_count, rN, rO, bV, b_idx, b_start, b_count, bN, bO, work)
    return piece[0][:nv].copy() if nf > 0 else np.zeros((0, 3))


@_jit
def pair_elements(rV, rF, rC, rN, rO, bV, bF, bC, bN, bO):
    """Contact elements of the rover ``r*`` with the rock ``b*`` (both in the terrain frame).

    Returns ``(centers (k, 3), area (k,), depth (k,), normal (3,))``; ``k = 0`` when they do not
    overlap with volume.
    """
    r_idx, r_start, r_count = _flatten(rF, rC)
    b_idx, b_start, b_count = _flatten(bF, bC)
    if _apart(rV, rN, rO, bV, bN, bO):
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.array([0.0, 0.0, 1.0])
    work = _work_for(rV, r_idx, rN, rF, bV, b_idx, bN, bF)
    out, k, n = _pair(rV, r_idx, r_start, r_count, rN, rO, bV, b_idx, b_start, b_count, bN, bO, False, work,
                      _element_room(16, 0), 0)
    return out[0][:k], out[2][:k], out[3][:k], np.array(n)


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
    """``rocks_elements``, with the cells when ``keep``: the rocks not ``_apart`` from the rover,
    in one scratch sized for the largest. A rock's faces index ``p_idx`` from their own starts,
    as the rover's do."""
    near = np.empty(ids.shape[0], np.int64)
    n_near = 0
    for r in ids:
        v0, f0, nfc = rock_v0[r], rock_f0[r], rock_nf[r]
        if not _apart(rV, rN, rO, pV[v0:v0 + rock_nv[r]], pN[f0:f0 + nfc], pO[f0:f0 + nfc]):
            near[n_near] = r
            n_near += 1
    ids = near[:n_near]
    r_idx, r_start, r_count = _flatten(rF, rC)
    nv, ns, nf, width = rV.shape[0], r_idx.shape[0], rN.shape[0], rF.shape[1]
    for r in ids:
        nv, nf = max(nv, rock_nv[r]), max(nf, rock_nf[r])
        n_slots = 0
        for f in range(rock_f0[r], rock_f0[r] + rock_nf[r]):
            n_slots += p_fcount[f]
            width = max(width, p_fcount[f])
        ns = max(ns, n_slots)
    work = _work(nv, ns, nf, width)
    out = _element_room(16 * n_near, 2 * width if keep else 0)
    k = 0
    for r in ids:
        v0, f0, nfc = rock_v0[r], rock_f0[r], rock_nf[r]
        first = k
        out, k, n = _pair(rV, r_idx, r_start, r_count, rN, rO, pV[v0:v0 + rock_nv[r]], p_idx, p_fstart[f0:f0 + nfc],
                          p_fcount[f0:f0 + nfc], pN[f0:f0 + nfc], pO[f0:f0 + nfc], keep, work, out, k)
        normals, body = out[1], out[4]
        for j in range(first, k):
            normals[j, 0], normals[j, 1], normals[j, 2] = n[0], n[1], n[2]
            body[j] = r
    centers, normals, area, depth, body, cells, cell_count = out
    return centers[:k], normals[:k], area[:k], depth[:k], body[:k], cells[:k], cell_count[:k]


@_jit_inline
def _pair(rV, r_idx, r_start, r_count, rN, rO, bV, b_idx, b_start, b_count, bN, bO, keep, work, out, k):
    """``pair_elements`` on flat faces, written to the elements ``out`` (``_element_room``) from
    row ``k`` on by ``_columns`` (with their cells when ``keep``), in the scratch ``work``
    (``_work``). Returns ``(out, k, n)``: ``out`` or a longer copy, the rows now filled, and the
    contact normal (3-tuple)."""
    piece, nv, nf = _overlap(rV, r_idx, r_start, r_count, rN, rO, bV, b_idx, b_start, b_count, bN, bO, work)
    if nf == 0:
        return out, k, (0.0, 0.0, 1.0)
    V, idx, start, count, N, _, onb = piece

    # Step 2: the contact normal.
    p0 = p1 = p2 = 0.0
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
        a0, a1, a2 = 0.5 * acc0, 0.5 * acc1, 0.5 * acc2
        total += np.sqrt(a0 ** 2 + a1 ** 2 + a2 ** 2)
        if onb[f]:
            p0, p1, p2 = p0 + a0, p1 + a1, p2 + a2
    size = np.sqrt(p0 ** 2 + p1 ** 2 + p2 ** 2)
    if size > NORMAL_SUM_TOL * total:
        n = (p0 / size, p1 / size, p2 / size)
    else:
        away = _centroid(rV, r_idx, r_start, r_count) - _centroid(bV, b_idx, b_start, b_count)
        dist = np.sqrt(away[0] ** 2 + away[1] ** 2 + away[2] ** 2)
        n = (away[0] / dist, away[1] / dist, away[2] / dist) if dist > 0.0 else (0.0, 0.0, 1.0)

    out, k = _columns(V, idx, start, count, N, nv, nf, n, keep, work[4], out, k)
    return out, k, n


# Long, kept whole for speed: split, its steps would allocate and return the face polygons and boxes.
@_jit_inline
def _columns(V, idx, start, count, N, nv, nf, n, keep, scratch, out, k):
    """Steps 3-4: the elements of the overlap (its first ``nv`` vertices and ``nf`` faces) as
    columns along the unit normal ``n``, written to ``out`` (``_element_room``) from row ``k`` on:
    centre, area, depth and, with ``keep``, the cell polygon (first ``cell_count`` rows, in
    order) in the plane through the centre normal to ``n``. ``scratch``: ``_column_room``'s
    arrays (bigger ones are made if they have not the room). Returns ``(out, k)``: ``out`` or a
    longer copy, and the rows now filled."""
    e1, e2 = _plane_basis(n)
    width = 0
    for f in range(nf):
        width = max(width, count[f])
    flat, height, cos, bottom, top, polys, box, cur, nxt, dist = scratch
    if flat.shape[0] < nv or cos.shape[0] < nf or polys.shape[1] < width:
        flat, height, cos, bottom, top, polys, box, cur, nxt, dist = _column_room(nv, nf, width)
    for i in range(nv):
        flat[i, 0] = V[i, 0] * e1[0] + V[i, 1] * e1[1] + V[i, 2] * e1[2]
        flat[i, 1] = V[i, 0] * e2[0] + V[i, 1] * e2[1] + V[i, 2] * e2[2]
        height[i] = V[i, 0] * n[0] + V[i, 1] * n[1] + V[i, 2] * n[2]
    n_bot = 0
    n_top = 0
    for f in range(nf):
        cos[f] = N[f, 0] * n[0] + N[f, 1] * n[1] + N[f, 2] * n[2]
        if cos[f] < -VERTICAL_TOL:
            bottom[n_bot] = f
            n_bot += 1
        elif cos[f] > VERTICAL_TOL:
            top[n_top] = f
            n_top += 1
    if n_bot == 0 or n_top == 0:
        return out, k
    # Face polygons in the plane, bottom ones reversed, with their bounding boxes.
    for f in range(nf):
        c = count[f]
        rev = cos[f] < -VERTICAL_TOL
        for j in range(c):
            v = idx[start[f] + (c - 1 - j if rev else j)]
            polys[f, j, 0], polys[f, j, 1] = flat[v, 0], flat[v, 1]
        box[f, 0], box[f, 1], box[f, 2], box[f, 3] = np.inf, np.inf, -np.inf, -np.inf
        for j in range(c):
            box[f, 0], box[f, 1] = min(box[f, 0], polys[f, j, 0]), min(box[f, 1], polys[f, j, 1])
            box[f, 2], box[f, 3] = max(box[f, 2], polys[f, j, 0]), max(box[f, 3], polys[f, j, 1])
    n_pairs = 0
    for ib in range(n_bot):
        for it in range(n_top):
            fb, ft = bottom[ib], top[it]
            if (box[fb, 0] < box[ft, 2] and box[ft, 0] < box[fb, 2]
                    and box[fb, 1] < box[ft, 3] and box[ft, 1] < box[fb, 3]):
                n_pairs += 1
    if k + n_pairs > out[2].shape[0] or (keep and out[5].shape[1] < 2 * width):
        out = _longer(out, k, k + n_pairs, 2 * width, keep)
    centers, _, area, depth, _, cells, cell_count = out
    for ib in range(n_bot):
        for it in range(n_top):
            fb, ft = bottom[ib], top[it]
            if not (box[fb, 0] < box[ft, 2] and box[ft, 0] < box[fb, 2]
                    and box[fb, 1] < box[ft, 3] and box[ft, 1] < box[fb, 3]):
                continue
            if n_bot == 1:
                cell, m = polys[ft], count[ft]
            elif n_top == 1:
                cell, m = polys[fb], count[fb]
            else:
                cell, m = clip_polygon(polys[fb], count[fb], polys[ft], count[ft], cur, nxt, dist)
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
    return out, k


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
        up = (0.0, 0.0, 1.0)
        work = _work(nv, idx.shape[0], nf, rF.shape[1])
        piece = _copied(rV, idx, start, count, rN, rO, False, work[0])
        n_vertices, n_out = nv, nf
        if z_hi > 0.0:
            piece, n_vertices, n_out = _cut(piece, nv, nf, up, 0.0, True, work[1], work[2])
            if n_out == 0:
                return np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((0, 0, 3)), np.zeros(0, np.int64)
        out, k = _columns(piece[0], piece[1], piece[2], piece[3], piece[4], n_vertices, n_out, up, keep, work[4],
                          _element_room(nf * nf, 2 * rF.shape[1] + 2 if keep else 0), 0)
        return out[0][:k], out[2][:k], out[3][:k], out[5][:k], out[6][:k]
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
