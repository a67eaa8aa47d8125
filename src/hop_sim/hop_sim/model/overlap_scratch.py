"""Scratch arrays of the overlap kernels (``overlap.py``, Numba).

An evaluation on a rock field cuts a few pieces per rock and clips dozens of polygons; when
each step allocated its arrays, the allocations cost about as much as the arithmetic. The
kernels work instead in the arrays made here once per call, and make bigger ones only where
those lack room (``_cut``, ``_columns``):

- a piece (``_piece``): a convex polyhedron as ``(V, idx, start, count, N, O, on_body)``,
  faces as flat index lists with per-face start and count, each marked whether it lies on the
  terrain body's surface; ``_copied`` fills one from a body;
- ``_cut_room`` and ``_column_room``: the scratch of ``overlap._cut`` and ``overlap._columns``;
- ``_work``: two pieces, the cut's and the columns' scratch and a flag per plane, for the
  overlaps of bodies up to a size;
- ``_element_room``: contact elements being written, ``_longer`` when they need more rows.

Cached next to this file as ``overlap``'s kernels are.
"""

from __future__ import annotations

import numba as nb
import numpy as np

_jit = nb.njit(cache=True, nogil=True)
# Inlined into their callers: a tuple of arrays passed to a compiled call updates the
# reference count of each of its arrays.
_jit_inline = nb.njit(cache=True, nogil=True, inline='always')


@_jit
def _piece(n_vertices, n_slots, n_faces):
    """Room for a convex piece of up to ``n_vertices`` vertices, ``n_slots`` face-vertex slots
    and ``n_faces`` faces: ``(V, idx, start, count, N, O, on_body)``."""
    return (np.empty((n_vertices, 3)), np.empty(n_slots, np.int64), np.empty(n_faces, np.int64),
            np.empty(n_faces, np.int64), np.empty((n_faces, 3)), np.empty(n_faces), np.empty(n_faces, np.bool_))


@_jit
def _cut_room(n_vertices, n_slots):
    """``_cut``'s scratch for a piece of up to ``n_vertices`` vertices and ``n_slots`` slots:
    ``(s, remap, edge_lo, edge_hi, cap, angle)``."""
    n_cap = n_vertices + n_slots
    return (np.empty(n_vertices), np.empty(n_vertices, np.int64), np.empty(n_slots, np.int64),
            np.empty(n_slots, np.int64), np.empty(n_cap, np.int64), np.empty(n_cap))


@_jit
def _after_cut(nv, ns, nf):
    """The most vertices, slots and faces a cut of a piece with ``nv``, ``ns`` and ``nf`` of them
    leaves: a new vertex per crossed slot; per face its kept vertices and one per crossed slot,
    and the cap, one more face with a slot per kept or new vertex."""
    return nv + ns, 3 * ns + nv, nf + 1


@_jit
def _column_room(n_vertices, n_faces, width):
    """Scratch of ``_columns`` for a piece of up to ``n_vertices`` vertices and ``n_faces`` faces
    of up to ``width`` vertices: ``(flat, height, cos, bottom, top, polys, box, cur, nxt, dist)``."""
    return (np.empty((n_vertices, 2)), np.empty(n_vertices), np.empty(n_faces), np.empty(n_faces, np.int64),
            np.empty(n_faces, np.int64), np.empty((n_faces, width, 2)), np.empty((n_faces, 4)),
            np.empty((2 * width, 2)), np.empty((2 * width, 2)), np.empty(2 * width))


@_jit
def _work(nv, ns, nf, width):
    """Scratch for the overlap of two bodies of up to ``nv`` vertices, ``ns`` face slots and
    ``nf`` faces of up to ``width`` vertices each, and for its columns: ``(room, spare, cut,
    done, columns)``, two pieces with room for a cut of either body, ``_cut_room``'s arrays, a
    flag per plane, ``_column_room``'s arrays. Sized for what the cuts usually leave (a piece
    smaller than the body); where a step needs more it makes bigger arrays for itself."""
    cv, cs, _ = _after_cut(nv, ns, nf)
    return (_piece(cv, cs, 2 * nf), _piece(cv, cs, 2 * nf), _cut_room(cv, cs), np.empty(nf, np.bool_),
            _column_room(cv, 2 * nf, width + 4))


@_jit
def _element_room(rows, width):
    """Room for ``rows`` contact elements, ``(centers, normals, area, depth, body, cells,
    cell_count)``, the cells ``width`` corners wide (none if ``width`` is 0)."""
    n_cells = rows if width > 0 else 0
    return (np.empty((rows, 3)), np.empty((rows, 3)), np.empty(rows), np.empty(rows), np.empty(rows, np.int64),
            np.zeros((n_cells, width, 3)), np.zeros(n_cells, np.int64))


@_jit
def _longer(out, k, rows, width, keep):
    """The elements ``out`` (``_element_room``) with room for ``rows`` of them and cells
    ``width`` wide, their first ``k`` rows kept."""
    grown = _element_room(max(rows, 2 * out[2].shape[0]), max(width, out[5].shape[1]) if keep else 0)
    for i in range(k):
        for c3 in range(3):
            grown[0][i, c3] = out[0][i, c3]
            grown[1][i, c3] = out[1][i, c3]
        grown[2][i], grown[3][i], grown[4][i] = out[2][i], out[3][i], out[4][i]
        if keep:
            grown[5][i, :out[5].shape[1]] = out[5][i]
            grown[6][i] = out[6][i]
    return grown


@_jit_inline
def _copied(V, idx, start, count, N, O, on_body, room):
    """The polyhedron's arrays (faces as flat lists) copied into the piece ``room``, or into a
    new one where it has not the room, each face marked ``on_body``."""
    nv, nf = V.shape[0], count.shape[0]
    ns = 0
    for f in range(nf):
        ns += count[f]
    if room[0].shape[0] < nv or room[1].shape[0] < ns or room[2].shape[0] < nf:
        room = _piece(nv, ns, nf)
    p_V, p_idx, p_start, p_count, p_N, p_O, p_onb = room
    slot = 0
    for f in range(nf):
        p_start[f] = slot
        p_count[f] = count[f]
        for j in range(count[f]):
            p_idx[slot] = idx[start[f] + j]
            slot += 1
        for c3 in range(3):
            p_N[f, c3] = N[f, c3]
        p_O[f] = O[f]
        p_onb[f] = on_body
    for i in range(nv):
        for c3 in range(3):
            p_V[i, c3] = V[i, c3]
    return room


@_jit
def _work_for(rV, r_idx, rN, rF, bV, b_idx, bN, bF):
    """``_work`` for the overlap of two bodies."""
    return _work(max(rV.shape[0], bV.shape[0]), max(r_idx.shape[0], b_idx.shape[0]), max(rN.shape[0], bN.shape[0]),
                 max(rF.shape[1], bF.shape[1]))
