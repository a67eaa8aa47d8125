"""Compiled kernels on convex polygons in a plane, for ``overlap``'s columns (Numba).

A polygon is the first ``m`` rows of an (n, 2) array, its corners in order; counter-clockwise
where it says so. Cached next to this file as ``overlap``'s kernels are.
"""

from __future__ import annotations

import numba as nb

__all__ = ["area_centroid", "clip_polygon"]

_jit = nb.njit(cache=True, nogil=True)


@_jit
def clip_polygon(subject, n_sub, clipper, n_clip, cur, nxt, dist):
    """Sutherland-Hodgman: the counter-clockwise convex ``subject`` (first ``n_sub`` rows)
    cut to the counter-clockwise convex ``clipper``, worked out in the caller's scratch ``cur``
    and ``nxt`` (n_sub + n_clip, 2) and ``dist`` (n_sub + n_clip,), so that the many small
    clips of a contact evaluation allocate nothing. Returns (points, count): the scratch array
    holding the result, and its number of rows."""
    for i in range(n_sub):
        cur[i, 0], cur[i, 1] = subject[i, 0], subject[i, 1]
    m = n_sub
    for k in range(n_clip):
        if m == 0:
            break
        ax, ay = clipper[k, 0], clipper[k, 1]
        ex = clipper[(k + 1) % n_clip, 0] - ax
        ey = clipper[(k + 1) % n_clip, 1] - ay
        for i in range(m):
            dist[i] = ey * (cur[i, 0] - ax) - ex * (cur[i, 1] - ay)
        out = 0
        for i in range(m):
            j = (i + 1) % m
            d0, d1 = dist[i], dist[j]
            if d0 <= 0.0:
                nxt[out, 0], nxt[out, 1] = cur[i, 0], cur[i, 1]
                out += 1
            if (d0 < 0.0 and d1 > 0.0) or (d0 > 0.0 and d1 < 0.0):
                t = d0 / (d0 - d1)
                nxt[out, 0] = cur[i, 0] + t * (cur[j, 0] - cur[i, 0])
                nxt[out, 1] = cur[i, 1] + t * (cur[j, 1] - cur[i, 1])
                out += 1
        cur, nxt = nxt, cur
        m = out
    return cur, m


@_jit
def area_centroid(poly, m):
    """Signed area and centroid of a polygon's first ``m`` rows, relative to its first vertex,
    the centroid kept in the polygon's bounding box."""
    ox, oy = poly[0, 0], poly[0, 1]
    twice = 0.0
    mx = 0.0
    my = 0.0
    lox, loy, hix, hiy = ox, oy, ox, oy
    for i in range(m):
        j = (i + 1) % m
        qx, qy = poly[i, 0] - ox, poly[i, 1] - oy
        rx, ry = poly[j, 0] - ox, poly[j, 1] - oy
        cr = qx * ry - qy * rx
        twice += cr
        mx += (qx + rx) * cr
        my += (qy + ry) * cr
        lox, hix = min(lox, poly[i, 0]), max(hix, poly[i, 0])
        loy, hiy = min(loy, poly[i, 1]), max(hiy, poly[i, 1])
    safe = twice if twice != 0.0 else 1.0
    cx = min(max(ox + mx / (3.0 * safe), lox), hix)
    cy = min(max(oy + my / (3.0 * safe), loy), hiy)
    return 0.5 * twice, cx, cy
