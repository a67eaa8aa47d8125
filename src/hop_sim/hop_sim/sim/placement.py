"""Placing the rover on a terrain: at rest (``settled_state``) or level above it (``placed_state``).

The configured starts of a hop (``start.placement``): ``settled`` puts the rover at rest where
it is placed, on the bodies that hold it, by a quasi-static tip onto its supports and a static
finish in which the springs of eq. 8 carry the weight; whether friction holds it there is
decided by ``start.rest`` (``REST_TESTS``), and where it does not, a dynamic settle with
``HopSimulation.settle`` finds the rest. ``placed`` lowers it, level, to a clearance above the
first terrain body under it. Both are functions of a
``HopSimulation`` (its rover, contact law, terrain and gravity) and a pose, and ask it for
the gap, the contact state and the settle; neither changes it.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, linprog, nnls, root
from scipy.spatial import ConvexHull, QhullError

from hop_sim.config import is_number
from hop_sim.errors import ConfigError
from hop_sim.model.attitude import _quat_product, _rotation, quat_from_rotvec, quat_multiply, rotation_matrix
from hop_sim.model.separation import gap_of
from hop_sim.sim.dopri import placed
from hop_sim.sim.dynamics import STATE_SIZE, at_rest
from hop_sim.sim.hop import HopSimulation
from hop_sim.sim.placement_kernels import (MISSING, NO_HEIGHT, PRESSED, balance_columns, pivot_line, pressed_height,
                                          static_residual)

__all__ = ["REST_TESTS", "coulomb_balance", "placed_state", "settled_state"]

#: How ``settled_state`` decides that friction holds the rover where it tipped (``start.rest``):
#: ``coulomb``, rigid contact with Coulomb friction at the contact patches can balance its weight
#: (``coulomb_balance``); ``settle``, the net load of the springs leans less than ``mu`` and, where
#: it does not or no spring balance is found, the regularised model itself settles it
#: (``HopSimulation.settle``), creeping until it is slower than ``hop.settle_speed_m_s``.
REST_TESTS = ("coulomb", "settle")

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
# Coulomb's cone at each contact-patch corner, as the pyramid of this many edges inscribed in it
# (it holds a friction force at most 1 - cos(pi / 16) = 1.9 % short of mu F_n), and how closely
# the balance found must match the weight (relative to it, moments to it times the hull radius).
_CONE_EDGES = 16
_BALANCE_TOL = 1e-6
_CONE_COS = np.cos(2.0 * math.pi * np.arange(_CONE_EDGES) / _CONE_EDGES)
_CONE_SIN = np.sin(2.0 * math.pi * np.arange(_CONE_EDGES) / _CONE_EDGES)
# The compiled `_pressed`: brentq's defaults (relative tolerance, iterations) and how many
# times it starts again after the Python route has built a rock it found missing.
_BRENTQ_RTOL = 4.0 * float(np.finfo(float).eps)
_BRENTQ_ITERATIONS = 100
_BUILD_TRIES = 8


def settled_state(sim: HopSimulation, x_m: float, y_m: float, yaw_rad: float = 0.0, *,
                  drop_m: float = 0.0, max_time_s: float = 3000.0, dynamic: bool = False,
                  rest: str = "coulomb") -> NDArray[np.float64]:
    """The rover of ``sim`` at rest on its terrain at (x, y), turned by ``yaw`` about +z:
    state (13,).

    1. The rover, level, is lowered until its hull is ``drop_m`` above the first terrain body
       under it (stepping down by the gap, which never exceeds the true distance).
    2. It tips onto the bodies that will hold it, quasi-statically (``_tip_to_rest``): it turns
       about its support, a point or an edge, the way gravity pulls it until it touches
       something new, and again, until its centre of mass is over the polygon of its supports.
       That is the path of a slow tip with friction holding the supports, with no bounce: the
       paper places its rover at rest, and how it came to rest is not part of its study.
    3. The pose is finished statically: height and tilt are adjusted until the springs
       (eq. 8) carry the weight with no tilting moment, or, where no such pose is near, the
       height alone until they carry the weight. (Integrating that last part would take
       minutes: eq. 9 scales the damping with the depth, here a fraction of a millimetre,
       and barely damps the small bounce left on the rocks.)
    4. Friction must hold it there. With ``rest = "coulomb"``: rigid contact with Coulomb
       friction at the corners of the contact patches can balance the weight, force and
       moment (``coulomb_balance``). With ``rest = "settle"``: the springs' net load leans less
       than ``mu`` from the vertical at a pose of exact spring balance.

    Where that path finds no rest (friction does not hold, no next contact, too many pivots),
    and with ``dynamic=True`` or a ``drop_m``, the rover is released at rest, where the path
    ended or else where it was lowered, and integrated with the model as it is
    (``HopSimulation.settle``) until at rest in contact by the hop's rest test
    (``hop.settle_speed_m_s`` for ``hop.settle_time_s``), then finished as in 3. Under the
    regularised friction of eq. 11 a rover that Coulomb friction holds still creeps, at
    ``v_eps F_t / (2 mu F_n)``, so that settle ends only where the load leans little.

    The state returned is at rest in the frame (``dynamics.at_rest``: zero velocity, the shell
    turning with a spinning frame).

    Raises ``ConfigError`` naming ``start.x_m`` / ``start.y_m`` / ``start.yaw_rad`` for a
    position off the terrain (the hull must fit on the plane) or a non-finite value, or
    ``start.rest`` for an unknown rest test, and ``hop.SimulationError`` if the dynamic settle
    is not at rest after ``max_time_s``.
    """
    if rest not in REST_TESTS:
        raise ConfigError("start.rest", rest, f"must be one of {', '.join(REST_TESTS)}")
    state = placed_state(sim, x_m, y_m, yaw_rad, drop_m, pressed=False)
    if not dynamic and drop_m == 0.0:
        tipped = _tip_to_rest(sim, state)
        if tipped is not None:
            pressed = _pressed(sim, tipped)
            static = _static_pose(sim, tipped, pressed)
            if rest == "coulomb":
                # The spring balance, else (or if its tilt has lifted a support) the tipped pose
                # pressed in until the springs carry the weight.
                if static is not tipped and coulomb_balance(sim, static) is not None:
                    return static
                if pressed is not None and coulomb_balance(sim, pressed) is not None:
                    return at_rest(pressed, sim.gravity)
            # _static_pose returns states at rest in the frame (its poses go through at_rest).
            elif static is not tipped and _held_by_friction(sim, static):
                return static
            # Released where the quasi-static path ended, on the supports it found.
            state = at_rest(tipped, sim.gravity)
    settled = at_rest(sim.settle(state, max_time_s), sim.gravity)
    return _static_pose(sim, settled, _pressed(sim, settled))


def coulomb_balance(sim: HopSimulation, state: NDArray[np.float64]) -> float | None:
    """Whether rigid contact with Coulomb friction (``contact.friction_mu``) holds the rover of
    ``sim`` at rest in ``state`` (13,): the largest residual of the best balance of its
    weight (``effective_acceleration``) by forces at the corners of its contact patches
    (the cells of the elements of eq. 8), each inside the friction cone about its element's
    normal, relative to the weight (moments to the weight times the hull radius); ``None`` if
    no such forces balance it.

    Each corner's force is a non-negative combination of the ``_CONE_EDGES`` edges of the
    pyramid inscribed in its cone, and the forces must sum to minus the weight with no moment
    about the centre of mass: whether the weight's negative lies in the cone those edges span,
    decided by the nearest combination to it (non-negative least squares, Lawson-Hanson's
    ``scipy.optimize.nnls``: 6 rows, 300 to 1,300 columns, 0.4 ms where the linear program of
    the same test through HiGHS took 5 ms, with the same verdict on all 241 balances of a third
    of the paper study; where nnls stops at its iteration limit, that linear program decides). The spring forces of eq. 8 are one such set
    when friction holds with no slip; the regularised friction of eq. 11 gives none at rest,
    which is why the rest test is rigid."""
    elements = sim.terrain.elements(sim.placed_hull(state), outlined=True)
    if len(elements) == 0:
        return None
    weight = sim.model.mass_kg * _felt(sim.gravity, state[0:3])
    scale = float(np.linalg.norm(weight))
    if scale == 0.0:
        return 0.0
    # Unknowns: the edges' weights, in units of the weight; rows: force, then moment / radius
    # (compiled: ``placement_kernels.balance_columns``, corner by corner, edge by edge).
    a_eq = balance_columns(elements.cells, elements.cell_count.astype(np.int64), elements.normals,
                           np.ascontiguousarray(state[0:3], dtype=float), _CONE_COS, _CONE_SIN,
                           float(sim.contact.friction_mu), float(sim.hull_radius_m)).T
    b_eq = np.concatenate([-weight / scale, np.zeros(3)])
    try:
        weights = nnls(a_eq, b_eq)[0]
    except RuntimeError:  # nnls's iteration limit
        solution = linprog(np.ones(a_eq.shape[1]), A_eq=a_eq, b_eq=b_eq, bounds=(0.0, None), method="highs")
        if solution.status != 0:
            return None
        weights = solution.x
    residual = float(np.abs(a_eq @ weights - b_eq).max())
    return residual if residual <= _BALANCE_TOL else None


def placed_state(sim: HopSimulation, x_m: float, y_m: float, yaw_rad: float = 0.0,
                 clearance_m: float = 0.0, *, pressed: bool = True) -> NDArray[np.float64]:
    """The rover level at (x, y), turned by ``yaw`` about +z, at rest, lowered until its hull
    is ``clearance_m`` above the first terrain body under it (``start.placement = placed``;
    step 1 of ``settled_state``): state (13,). With no clearance and ``pressed``, it is then
    pressed in, level, until the springs carry its weight (on flat ground: the resting
    state); nothing balances the moment of that load about the centre of mass, so on rocks
    it starts to tip as the brake starts. (Merely touching, with nothing pressed in, the
    rover would bounce on the elastic layer at nanometres with next to no damping, eq. 9,
    and the integrator would chatter between contact start and end.)

    Raises ``ConfigError`` naming ``start.x_m`` / ``start.y_m`` / ``start.yaw_rad`` /
    ``start.clearance_m`` for a position off the terrain (the hull must fit on the plane) or a
    non-finite value."""
    terrain = sim.terrain
    radius = sim.hull_radius_m
    if not (is_number(clearance_m) and math.isfinite(clearance_m) and clearance_m >= 0.0):
        raise ConfigError("start.clearance_m", clearance_m, "must be a finite number >= 0")
    for key, value in (("start.x_m", x_m), ("start.y_m", y_m), ("start.yaw_rad", yaw_rad)):
        if not (is_number(value) and math.isfinite(value)):
            raise ConfigError(key, value, "must be a finite number")
    size = terrain.size_m
    if size is not None:
        limit = 0.5 * size - radius
        for key, value in (("start.x_m", x_m), ("start.y_m", y_m)):
            if abs(value) > limit:
                raise ConfigError(key, value, f"off the terrain; the rover (hull radius {radius:.3f} m) "
                                              f"fits on the {size:g} m plane for |{key}| <= {limit:.3f}")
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


def _held_by_friction(sim: HopSimulation, state: NDArray[np.float64]) -> bool:
    """Whether friction can hold the springs' load at ``state``, taken at rest in the frame:
    its horizontal part below ``mu`` times its vertical part (at rest the springs alone act;
    friction must cancel the horizontal part)."""
    force = sim.contact_state(at_rest(state, sim.gravity))[1]
    return bool(np.hypot(force[0], force[1]) < sim.contact.friction_mu * force[2])


def _tip_to_rest(sim: HopSimulation, state: NDArray[np.float64]) -> NDArray[np.float64] | None:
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
    hull_vertices = np.ascontiguousarray(sim.model.hull_vertices, dtype=float)
    arguments = sim.terrain.gap_sign_arguments(hull_vertices)
    grow = 1.0 + _PROBE_DEPTH_M / float(sim.hull.offsets.min())
    probe = sim.hull.scaled(grow)
    for _ in range(_PIVOTS):
        # ``moved``: ``transformed`` without its checks, for the rotation of a quaternion.
        supports = sim.terrain.contact_points(probe.moved(rotation_matrix(state[6:10]), state[0:3]))
        if len(supports) == 0:
            return None
        pivot = _pivot(state[0:3], supports)
        if pivot is None:
            return state
        point, axis = pivot
        point = point + _PIVOT_LIFT_M * _UP
        lifted = state.copy()
        lifted[2] += _PIVOT_LIFT_M
        arm = lifted[0:3] - point
        reach = float(np.linalg.norm(_cross_rows(hull_vertices @ rotation_matrix(lifted[6:10]).T + arm, axis),
                                     axis=1).max())
        phi = _turn_to_contact(lifted, point, axis, reach, hull_vertices, arguments, _PIVOT_STEP_RAD,
                               _PIVOT_MAX_RAD, _PIVOT_TOL_M)
        if phi < 0.0:
            return None
        state = _turned(phi, axis, point, lifted)
    return None


def _cross_rows(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.cross(a, b)`` of the rows of ``a`` (n, 3) with ``b`` (3,), term for term, without its
    generic broadcasting."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[2] - a[:, 2] * b[1]
    out[:, 1] = a[:, 2] * b[0] - a[:, 0] * b[2]
    out[:, 2] = a[:, 0] * b[1] - a[:, 1] * b[0]
    return out


@nb.njit(cache=True, nogil=True)
def _turned(phi, axis, point, lifted):
    """The state ``lifted`` turned by ``phi`` (rad) about the line through ``point`` along the
    unit ``axis``: the centre of mass about the line, the attitude by the turn
    (``attitude.quat_from_rotvec``, ``quat_multiply``)."""
    angle = abs(phi)
    half = 0.5 * angle
    # sin(a/2)/a, with its Taylor series near 0 where the quotient loses all its digits.
    scale = 0.5 - angle * angle / 48.0 if angle < 1e-4 else np.sin(half) / angle
    turn = np.array([scale * phi * axis[0], scale * phi * axis[1], scale * phi * axis[2], np.cos(half)])
    rot = _rotation(turn)
    out = lifted.copy()
    for a in range(3):
        out[a] = point[a] + (rot[a, 0] * (lifted[0] - point[0]) + rot[a, 1] * (lifted[1] - point[1])
                             + rot[a, 2] * (lifted[2] - point[2]))
    out[6:10] = _quat_product(turn, lifted[6:10])
    return out


@nb.njit(cache=True, nogil=True)
def _turn_to_contact(lifted, point, axis, reach, hull, arguments, step, largest, tol):
    """The smallest turn (rad) of ``lifted`` about the pivot line (``_turned``) at which the
    rover's ``hull`` (body vertices) meets the terrain (``separation.gap_of`` with the terrain's
    ``arguments``): stepping by ``step`` up to ``largest``, then bisecting until the hull's
    farthest point (``reach`` from the line) moves less than ``tol``; the last clear turn, or -1
    if none up to ``largest`` meets it."""
    lo, hi = 0.0, -1.0
    while lo < largest:
        phi = min(lo + step, largest)
        if gap_of(placed(hull, _turned(phi, axis, point, lifted)), arguments) < 0.0:
            hi = phi
            break
        lo = phi
    if hi < 0.0:
        return -1.0
    while (hi - lo) * reach > tol:
        mid = 0.5 * (lo + hi)
        if gap_of(placed(hull, _turned(mid, axis, point, lifted)), arguments) < 0.0:
            hi = mid
        else:
            lo = mid
    return lo


def _pivot(com: NDArray[np.float64], supports: NDArray[np.float64]):
    """``None`` if ``com`` is over the convex hull of ``supports`` (k, 3) seen from above;
    else ``(point, unit axis)``: the line through the hull's nearest point to ``com`` about
    which gravity (along -z) turns the rover, along the hull edge there or, at a hull corner,
    horizontal and square to the corner-to-``com`` direction (the first such edge along the
    hull's ring, ``_ring``, where two are as near; compiled: ``placement_kernels.pivot_line``)."""
    supports = np.ascontiguousarray(supports, dtype=float)
    ring = np.ascontiguousarray(_ring(supports[:, :2]), dtype=np.int64)
    turns, point, axis = pivot_line(supports, ring, np.ascontiguousarray(com, dtype=float), _PIVOT_TOL_M)
    return (point, axis) if turns else None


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


def _static_pose(sim: HopSimulation, rest: NDArray[np.float64], pressed: NDArray[np.float64] | None
                 ) -> NDArray[np.float64]:
    """``rest`` moved in height and tilted about the centre of mass (x, y and yaw are held by
    friction) to where the spring forces of the elements (eq. 8; with no motion, damping and
    friction vanish) balance the weight and exert no tilting moment, from ``pressed``, its
    ``_pressed(sim, rest)``. ``rest`` itself if that pose is not found nearby or no longer
    touches the terrain."""
    weight = sim.model.mass_kg * float(_felt(sim.gravity, rest[0:3])[2])
    scale = abs(weight)
    rot = rest[6:10].copy()

    def pose(p):
        out = rest.copy()
        out[2] += p[0] * _HEIGHT_STEP_M
        out[6:10] = quat_multiply(quat_from_rotvec([p[1] * _TILT_STEP_RAD, p[2] * _TILT_STEP_RAD, 0.0]), rot)
        return at_rest(out, sim.gravity)

    # The pose and the residual in one compiled call (``placement_kernels.static_residual``),
    # the same numbers as the Python route, which builds a rock not built yet.
    wrench = [_wrench_arguments(sim)]
    still, spin = np.ascontiguousarray(rest, dtype=float), _spin(sim)
    # Residuals by the bytes of ``p``: root asks for some points more than once (the start,
    # for the shape and then for hybrd's first step; the solution, checked below; about 4 of
    # the 37 asked for per pose in the paper study).
    known: dict[bytes, NDArray[np.float64]] = {}

    def residual(p):
        key = np.asarray(p, dtype=float).tobytes()
        if key not in known:
            known[key] = np.asarray(evaluated(p), dtype=float)
        return known[key].copy()

    def evaluated(p):
        if wrench[0] is not None:
            out = static_residual(p, still, rot, spin, weight, sim.hull_radius_m, _HEIGHT_STEP_M, _TILT_STEP_RAD,
                                  wrench[0])
            if out.shape[0]:
                return out
        force, moment = _spring_wrench(sim, pose(p))
        wrench[0] = _wrench_arguments(sim)
        return [(force[2] + weight) / scale, moment[0] / (scale * sim.hull_radius_m),
                moment[1] / (scale * sim.hull_radius_m)]

    # First the height alone (``pressed``), where the springs carry the weight, a start from
    # which the full search converges: pressed just into a rock's tip, a rover feels almost
    # nothing, and a Newton step from there overshoots.
    if pressed is None:
        return rest
    dz = (pressed[2] - rest[2]) / _HEIGHT_STEP_M
    solution = root(residual, np.array([dz, 0.0, 0.0]), method="hybr")
    if not (solution.success and np.abs(solution.x).max() < _STATIC_REACH
            and np.abs(residual(solution.x)).max() < _STATIC_RESIDUAL):
        return rest
    static = pose(solution.x)
    return static if sim.gap(static) < 0.0 else rest


def _pressed(sim: HopSimulation, state: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """``state`` at rest (``dynamics.at_rest``) moved along z, attitude held, to where the
    vertical load of the springs (eq. 8) carries the weight (it grows with the depth); ``None``
    if no such height is found within 2^60 nm of it."""
    weight = sim.model.mass_kg * float(_felt(sim.gravity, state[0:3])[2])

    still = at_rest(state, sim.gravity)
    # Compiled (``placement_kernels.pressed_height``: the same search and brentq's steps), and
    # where a rock is not built yet, once more after the Python route has built it there.
    wrench, spin = _wrench_arguments(sim), _spin(sim)
    for _ in range(_BUILD_TRIES if wrench is not None else 0):
        outcome, dz = pressed_height(still, spin, weight, wrench, 1e-9, 60, 1e-12, _BRENTQ_RTOL, _BRENTQ_ITERATIONS)
        if outcome == PRESSED:
            out = still.copy()
            out[2] += dz
            return out
        if outcome == NO_HEIGHT:
            return None
        if outcome != MISSING:
            break
        moved = still.copy()
        moved[2] += dz
        _spring_wrench(sim, moved)
        wrench = _wrench_arguments(sim)

    def lift(dz):
        moved = still.copy()
        moved[2] += dz
        return (_spring_wrench(sim, moved)[0][2] + weight) / abs(weight)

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


def _spring_wrench(sim: HopSimulation, still: NDArray[np.float64]):
    """The contact force and moment about the centre of mass (3,) (3,) on the rover at rest in
    the frame in ``still``: the springs of eq. 8 alone (no motion, so no damping or friction),
    in the integrator's one compiled call (``terrain.wrench``)."""
    return sim.terrain.wrench(sim.hull, still, sim.contact, sim.gravity.spin_rad_s)


def _wrench_arguments(sim: HopSimulation) -> tuple | None:
    """The arguments of ``contact.terrain_wrench`` after the state and the spin for the rover of
    ``sim`` (``Terrain.wrench_arguments``: the rocks built so far); ``None`` for a terrain
    without them (the Python route, ``_spring_wrench``, throughout)."""
    arguments = getattr(sim.terrain, "wrench_arguments", None)
    return None if arguments is None else arguments(sim.hull, sim.contact)


def _felt(gravity, r: NDArray[np.float64]) -> NDArray[np.float64]:
    """``ballistic.effective_acceleration(gravity, r)``, its cross products term for term as
    ``np.cross`` takes them, on floats (``np.cross`` costs ~15 us on two 3-vectors)."""
    r = np.asarray(r, dtype=float)
    w0, w1, w2 = np.asarray(gravity.spin_rad_s, dtype=float).tolist()
    d0, d1, d2 = (r - gravity.center_m).tolist()
    l0, l1, l2 = w1 * d2 - w2 * d1, w2 * d0 - w0 * d2, w0 * d1 - w1 * d0
    return gravity.acceleration(r) - np.array([w1 * l2 - w2 * l1, w2 * l0 - w0 * l2, w0 * l1 - w1 * l0])


def _spin(sim: HopSimulation) -> NDArray[np.float64]:
    return np.array(sim.gravity.spin_rad_s, dtype=float)
