"""Compiled parts of placing the rover at rest (``placement.py``): the pivot line of the
quasi-static tip, the static finish's residual and the height at which the springs carry the
weight, each in one compiled call where Python used to pay for every small array operation.

They compute what ``placement.py`` computed in Python, operation for operation in the same
order (no fused multiply-adds: numba does not contract without ``fastmath``), so the placed
states are the same bit for bit:

- ``pivot_line``: ``placement._pivot`` after the convex hull of the supports (``_ring``, which
  stays with Qhull).
- ``static_residual``: ``placement._static_pose``'s pose (a tilt ``quat_from_rotvec`` then
  ``quat_multiply``, taken at rest with ``dynamics.at_rest``) and its residual, with the
  springs' wrench of ``contact.terrain_wrench`` (the arguments of ``Terrain.wrench_arguments``,
  fetched once per pose search rather than rebuilt at every call).
- ``balance_columns``: the columns of ``placement.coulomb_balance``'s balance, the friction
  pyramids' edges at the contact patches' corners with their moments.
- ``pressed_height``: ``placement._pressed``'s doubling search for a bracket and SciPy's
  ``brentq`` (``scipy/optimize/Zeros/brentq.c``, the same iteration) on the springs' vertical
  load, without a Python call per evaluation.

Where a candidate rock is not built yet (``terrain_wrench`` reports it missing) the callers
take the Python route once, which builds it, and ask for the arguments again; where an
evaluation is not finite or ``brentq`` would not converge, ``pressed_height`` says so and the
caller takes the Python route, which raises as it always did.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from hop_sim.model.attitude import _quat_product, _rotation
from hop_sim.model.contact import terrain_wrench

__all__ = ["MISSING", "NO_HEIGHT", "PRESSED", "UNSURE", "balance_columns", "pivot_line", "pressed_height",
           "static_residual"]

#: Outcomes of ``pressed_height``: the height found; no bracket within the doubling steps;
#: a candidate rock not built yet (at the returned offset); a value the Python route must
#: judge (not finite, no sign change, no convergence).
PRESSED, NO_HEIGHT, MISSING, UNSURE = 0, 1, 2, 3


@nb.njit(cache=True, nogil=True)
def pivot_line(supports, ring, com, tol):
    """``placement._pivot`` for the supports (k, 3) whose convex hull seen from above is
    ``ring`` (indices, counter-clockwise; two for points that span no area, one for a single
    point): ``(False, point, axis)`` if ``com`` is over the hull by more than ``tol``, else
    ``(True, point, unit axis)``, the line about which gravity (along -z) turns the rover."""
    m = ring.shape[0]
    cx, cy = com[0], com[1]
    if m >= 3:
        inside, unknown = np.inf, False
        for i in range(m):
            a, b = ring[i], ring[(i + 1) % m]
            ex, ey = supports[b, 0] - supports[a, 0], supports[b, 1] - supports[a, 1]
            rx, ry = cx - supports[a, 0], cy - supports[a, 1]
            value = (ex * ry - ey * rx) / np.sqrt(ex * ex + ey * ey)
            # NaN (a zero-length edge) fails the test, as it does numpy's min.
            unknown |= np.isnan(value)
            inside = min(inside, value)
        if not unknown and inside > tol:
            return False, np.zeros(3), np.zeros(3)
    elif m == 1:
        ring = np.array([ring[0], ring[0]])
        m = 2
    best, bp, bq, bt = np.inf, -1, -1, 0.0
    for i in range(m):
        p, q = ring[i], ring[(i + 1) % m]
        dx, dy = supports[q, 0] - supports[p, 0], supports[q, 1] - supports[p, 1]
        length2 = dx * dx + dy * dy
        if length2 == 0.0:
            t = 0.0
        else:
            # min(max(s, 0.0), 1.0) as Python's builtins take it.
            t = ((cx - supports[p, 0]) * dx + (cy - supports[p, 1]) * dy) / length2
            t = 0.0 if 0.0 > t else t
            t = 1.0 if 1.0 < t else t
        dist = np.hypot(cx - (supports[p, 0] + t * dx), cy - (supports[p, 1] + t * dy))
        if dist < best:
            best, bp, bq, bt = dist, p, q, t
    axis = np.empty(3)
    if 0.0 < bt < 1.0:
        point = supports[bp].copy()
        d = supports[bq] - supports[bp]
        size = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        for a in range(3):
            axis[a] = d[a] / size
    else:
        point = supports[bp].copy() if bt == 0.0 else supports[bq].copy()
        # _UP x (com - point, horizontal), term for term as np.cross takes it.
        ax, ay = cx - point[0], cy - point[1]
        axis[0], axis[1], axis[2] = 0.0 * 0.0 - 1.0 * ay, 1.0 * ax - 0.0 * 0.0, 0.0 * ay - 0.0 * ax
        size = np.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
        if size > 0.0:
            for a in range(3):
                axis[a] = axis[a] / size
        else:
            axis[0], axis[1], axis[2] = 1.0, 0.0, 0.0
    # Turn the way that lowers the centre of mass: d(com_z)/dphi = (axis x (com - point))_z < 0.
    if axis[0] * (com[1] - point[1]) - axis[1] * (com[0] - point[0]) > 0.0:
        for a in range(3):
            axis[a] = -axis[a]
    return True, point, axis


@nb.njit(cache=True, nogil=True)
def _tilted(p, rest, rot, spin, height_step, tilt_step):
    """``rest`` raised by ``p[0]`` height steps and tilted by ``p[1:3]`` tilt steps about x and
    y (the rotation vector's quaternion, ``attitude.quat_from_rotvec``, times the attitude
    ``rot``), at rest in the frame (``dynamics.at_rest``)."""
    out = rest.copy()
    out[2] += p[0] * height_step
    tx, ty = p[1] * tilt_step, p[2] * tilt_step
    angle = np.sqrt(tx * tx + ty * ty + 0.0 * 0.0)
    half = 0.5 * angle
    # sin(a/2)/a, with its Taylor series near 0 where the quotient loses all its digits.
    scale = 0.5 - angle * angle / 48.0 if angle < 1e-4 else np.sin(half) / angle
    turn = np.array([scale * tx, scale * ty, scale * 0.0, np.cos(half)])
    out[6:10] = _quat_product(turn, rot)
    out[3:6] = 0.0
    r = _rotation(out[6:10])
    for j in range(3):
        out[10 + j] = spin[0] * r[0, j] + spin[1] * r[1, j] + spin[2] * r[2, j]
    return out


@nb.njit(cache=True, nogil=True)
def static_residual(p, rest, rot, spin, weight, radius, height_step, tilt_step, wrench):
    """``placement._static_pose``'s residual (3,) at ``p``: the springs' vertical load less the
    weight ``-weight`` (N, ``weight`` < 0 along z) relative to it, and their tilting moments
    about x and y relative to it times ``radius``; empty where a candidate rock is not built
    yet."""
    force, moment, missing = terrain_wrench(_tilted(p, rest, rot, spin, height_step, tilt_step), spin, *wrench)
    if missing.shape[0] > 0:
        return np.empty(0)
    scale = abs(weight)
    out = np.empty(3)
    out[0] = (force[2] + weight) / scale
    out[1] = moment[0] / (scale * radius)
    out[2] = moment[1] / (scale * radius)
    return out


@nb.njit(cache=True, nogil=True)
def _lift(still, dz, spin, weight, wrench):
    """The springs' vertical load less the weight, relative to it, with ``still`` moved up by
    ``dz``; whether a candidate rock is not built yet."""
    moved = still.copy()
    moved[2] += dz
    force, _, missing = terrain_wrench(moved, spin, *wrench)
    return (force[2] + weight) / abs(weight), missing.shape[0] > 0


@nb.njit(cache=True, nogil=True)
def pressed_height(still, spin, weight, wrench, first_step, steps, xtol, rtol, maxiter):
    """``(outcome, dz)``: the offset along z of ``still`` (at rest) at which the springs' vertical
    load carries the weight (``weight`` < 0, along z), as ``placement._pressed`` finds it: from
    ``first_step`` doubling up to ``steps`` times for the side where the load changes sign, then
    ``brentq`` with ``xtol``, ``rtol`` and ``maxiter`` (SciPy's ``brentq.c``, step for step).
    ``outcome`` is ``PRESSED``, ``NO_HEIGHT``, ``MISSING`` (``dz``: where a rock is missing) or
    ``UNSURE``."""
    start, missing = _lift(still, 0.0, spin, weight, wrench)
    if missing:
        return MISSING, 0.0
    if np.isnan(start):
        return UNSURE, 0.0
    side = -1.0 if start < 0.0 else 1.0
    step = first_step
    found = False
    end = 0.0
    for _ in range(steps):
        end, missing = _lift(still, side * step, spin, weight, wrench)
        if missing:
            return MISSING, side * step
        if np.isnan(end):
            return UNSURE, 0.0
        if (end > 0.0) != (start > 0.0):
            found = True
            break
        step *= 2.0
    if not found:
        return NO_HEIGHT, 0.0
    if start == 0.0:
        return PRESSED, 0.0
    # brentq(lift, 0.0, side * step): f(xa) and f(xb) are the values just found.
    return _brentq(still, spin, weight, wrench, 0.0, side * step, start, end, xtol, rtol, maxiter)


@nb.njit(cache=True, nogil=True)
def _brentq(still, spin, weight, wrench, xpre, xcur, fpre, fcur, xtol, rtol, maxiter):
    """SciPy's ``brentq`` (``scipy/optimize/Zeros/brentq.c``, step for step) on ``_lift``
    between ``xpre`` and ``xcur``, where it is ``fpre`` and ``fcur``: ``(outcome, root)``, as
    ``pressed_height``."""
    xblk, fblk, spre, scur = 0.0, 0.0, 0.0, 0.0
    if fpre * fcur > 0.0:
        return UNSURE, 0.0
    if fpre == 0.0:
        return PRESSED, xpre
    if fcur == 0.0:
        return PRESSED, xcur
    for _ in range(maxiter):
        if fpre != 0.0 and fcur != 0.0 and (fpre < 0.0) != (fcur < 0.0):
            xblk = xpre
            fblk = fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre = xcur
            xcur = xblk
            xblk = xpre
            fpre = fcur
            fcur = fblk
            fblk = fpre
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0.0 or abs(sbis) < delta:
            return PRESSED, xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:
                # extrapolate
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                # good short step
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:
            spre = sbis
            scur = sbis
        xpre = xcur
        fpre = fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur, missing = _lift(still, xcur, spin, weight, wrench)
        if missing:
            return MISSING, xcur
        if np.isnan(fcur):
            return UNSURE, 0.0
    return UNSURE, 0.0


@nb.njit(cache=True, nogil=True)
def balance_columns(cells, cell_count, element_normals, com, cos_phi, sin_phi, mu, radius):
    """``placement.coulomb_balance``'s unknowns' columns (n, 6), n = corners x pyramid edges:
    for each corner of each element's cell (``cells`` (k, W, 3), ``cell_count`` (k,)) and each
    edge ``j`` of the pyramid in its Coulomb cone about the element's normal, the edge
    ``normal + mu (cos_phi[j] side + sin_phi[j] other)`` (``side``: the normal crossed with the
    x axis, or the y axis where the normal is within 0.9 of x, made unit; ``other``: the normal
    crossed with it) and its moment about ``com`` over ``radius``; as numpy's ``cross``,
    ``norm`` and broadcasting take them, term for term."""
    edges_per = cos_phi.shape[0]
    total = 0
    for k in range(cell_count.shape[0]):
        total += cell_count[k]
    out = np.empty((total * edges_per, 6))
    row = 0
    for k in range(cell_count.shape[0]):
        n0, n1, n2 = element_normals[k, 0], element_normals[k, 1], element_normals[k, 2]
        e0, e1, e2 = (1.0, 0.0, 0.0) if abs(n0) < 0.9 else (0.0, 1.0, 0.0)
        s0, s1, s2 = n1 * e2 - n2 * e1, n2 * e0 - n0 * e2, n0 * e1 - n1 * e0
        size = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        s0, s1, s2 = s0 / size, s1 / size, s2 / size
        o0, o1, o2 = n1 * s2 - n2 * s1, n2 * s0 - n0 * s2, n0 * s1 - n1 * s0
        for c in range(cell_count[k]):
            a0, a1, a2 = cells[k, c, 0] - com[0], cells[k, c, 1] - com[1], cells[k, c, 2] - com[2]
            for j in range(edges_per):
                g0 = n0 + mu * (cos_phi[j] * s0 + sin_phi[j] * o0)
                g1 = n1 + mu * (cos_phi[j] * s1 + sin_phi[j] * o1)
                g2 = n2 + mu * (cos_phi[j] * s2 + sin_phi[j] * o2)
                out[row, 0], out[row, 1], out[row, 2] = g0, g1, g2
                out[row, 3] = (a1 * g2 - a2 * g1) / radius
                out[row, 4] = (a2 * g0 - a0 * g2) / radius
                out[row, 5] = (a0 * g1 - a1 * g0) / radius
                row += 1
    return out
