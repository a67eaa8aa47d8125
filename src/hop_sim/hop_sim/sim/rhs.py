"""The integrator's right-hand side (``hop.py``): the equations of motion (``dynamics``, eqs. 1,
4, 5) with the terrain's contact wrench (eqs. 8-14), in one compiled call per evaluation.

``contact_derivative`` places the hull, sums the contact wrench (``contact.terrain_wrench``,
with the arguments the terrain gives: ``Terrain.wrench_arguments``), evaluates gravity and the
wheels' momentum, and returns ``dynamics.derivative``: the same operations, in the same order,
as ``Terrain.wrench`` followed by ``dynamics.derivative`` from Python, so the numbers are the
same bit for bit. Where it cannot answer (a candidate rock not built yet, a non-finite
derivative) it returns an empty array and the evaluation takes the Python route, which builds
the rock or names the failure. Gravity models other than uniform and point-mass gravity, and
terrains without ``wrench_arguments``, take the Python route throughout.

Every evaluation counts against ``integrator.max_rhs_evaluations`` (``Evaluations``); a run's
``interrupted`` callback is asked every ``Evaluations.CHECK_EVERY`` of them.
"""

from __future__ import annotations

from collections.abc import Callable

import numba as nb
import numpy as np
from numpy.typing import NDArray

from hop_sim.errors import SimulationError
from hop_sim.model.contact import ContactParams, terrain_wrench
from hop_sim.model.geometry import ConvexPolyhedron
from hop_sim.model.gravity import GravityModel, PointMassGravity, UniformGravity
from hop_sim.model.rover import RoverModel
from hop_sim.model.terrain import Terrain
from hop_sim.sim.dynamics import BrakeLaw, derivative, wheel_momentum

__all__ = ["Evaluations", "Interrupted", "contact_derivative", "right_hand_side"]


class Interrupted(Exception):
    """A run's ``interrupted`` callback answered true: the segment being integrated was dropped."""


class Evaluations:
    """Right-hand-side evaluations of one integration (a ``run``, ``settle`` or ``trajectory``),
    held to ``integrator.max_rhs_evaluations``; ``run`` reports them in its ``HopResult``.
    ``interrupted`` (or ``None``) is asked every ``CHECK_EVERY`` evaluations."""

    CHECK_EVERY = 32
    __slots__ = ("count", "interrupted")

    def __init__(self, interrupted: Callable[[], bool] | None = None) -> None:
        self.count = 0
        self.interrupted = interrupted


@nb.njit(cache=True, nogil=True)
def contact_derivative(t, y, dynamics, wrench):
    """``dy/dt`` (13,) at ``t`` for the state ``y``: ``dynamics.derivative`` with the contact
    force and moment of ``contact.terrain_wrench(y, spin, *wrench)``. ``dynamics`` holds the
    rover's mass, inertia and its inverse, the gravity (``gm`` > 0: a point mass at ``center``;
    else the uniform field ``accel``), the frame's spin, and the wheels' momentum ``h_ref`` at
    ``t_ref`` with its rate. Empty where a candidate rock is not built yet or the derivative is
    not finite."""
    mass, inertia, inertia_inv, gm, center, accel, spin, t_ref, h_ref, h_rate = dynamics
    force, moment, missing = terrain_wrench(y, spin, *wrench)
    if missing.shape[0] > 0:
        return np.empty(0)
    if gm > 0.0:
        # gravity.PointMassGravity.acceleration, term for term.
        dx, dy, dz = y[0] - center[0], y[1] - center[1], y[2] - center[2]
        k = -gm / (dx * dx + dy * dy + dz * dz) ** 1.5
        accel = np.array([k * dx, k * dy, k * dz])
    out = derivative(y, mass, inertia, inertia_inv, accel, spin, center, force, moment, h_ref + (t - t_ref) * h_rate,
                     h_rate)
    for i in range(out.shape[0]):
        if not np.isfinite(out[i]):
            return np.empty(0)
    return out


def _gravity_terms(gravity: GravityModel) -> tuple[float, NDArray[np.float64], NDArray[np.float64]] | None:
    """``(gm, center, accel)`` of ``contact_derivative`` for ``gravity``; ``None`` for a model it
    does not evaluate."""
    if isinstance(gravity, UniformGravity):
        return 0.0, np.array(gravity.center_m, dtype=float), np.array(gravity.vector_m_s2, dtype=float)
    if isinstance(gravity, PointMassGravity):
        return float(gravity.gm_m3_s2), np.array(gravity.center_m, dtype=float), np.zeros(3)
    return None


def right_hand_side(model: RoverModel, gravity: GravityModel, terrain: Terrain, contact: ContactParams,
                    hull: ConvexPolyhedron, brake: BrakeLaw | None, evaluations: Evaluations, budget: int,
                    t_ref: float = 0.0) -> Callable[[float, NDArray[np.float64]], NDArray[np.float64]]:
    """The integrator's ``fun(t, y)``: eqs. 1, 4 and 5 with the contact wrench of
    ``terrain.wrench``, for wheels in one smooth piece of the brake law (a ``BrakePhase`` or
    ``None``), whose momentum is linear in time: taken at ``t_ref`` with its rate. Each call
    counts in ``evaluations``; past ``budget`` of them it raises ``SimulationError``, as it does
    for a non-finite derivative."""
    mass, inertia, inertia_inv = model.mass_kg, model.inertia, model.inertia_inv
    spin, center = gravity.spin_rad_s, gravity.center_m
    h_ref, h_rate = wheel_momentum(t_ref, model, brake)
    terms = _gravity_terms(gravity)
    arguments = getattr(terrain, "wrench_arguments", None)
    compiled = None
    if terms is not None and arguments is not None:
        compiled = (mass, np.ascontiguousarray(inertia), np.ascontiguousarray(inertia_inv), *terms,
                    np.array(spin, dtype=float), float(t_ref), h_ref, h_rate)
    wrench = [arguments(hull, contact)] if compiled is not None else None

    def python_route(t, y):
        force, moment = terrain.wrench(hull, y, contact, spin)
        dy = derivative(y, mass, inertia, inertia_inv, gravity.acceleration(y[0:3]), spin, center, force, moment,
                        h_ref + (t - t_ref) * h_rate, h_rate)
        if not np.isfinite(dy).all():
            raise SimulationError(f"non-finite state derivative at t = {t:.6g} s (diverged)")
        if compiled is not None:
            wrench[0] = arguments(hull, contact)   # the rocks it has just built
        return dy

    def fun(t, y):
        evaluations.count += 1
        if (evaluations.interrupted is not None and evaluations.count % Evaluations.CHECK_EVERY == 0
                and evaluations.interrupted()):
            raise Interrupted(f"interrupted at t = {t:.6g} s")
        if evaluations.count > budget:
            raise _stalled(budget, t)
        if compiled is None:
            return python_route(t, y)
        dy = contact_derivative(t, y, compiled, wrench[0])
        return dy if dy.shape[0] else python_route(t, y)

    def account(used: int, t: float) -> None:
        """Count ``used`` evaluations made by compiled code up to ``t``: ``Interrupted`` when the
        run is, ``SimulationError`` past the budget."""
        evaluations.count += used
        if evaluations.interrupted is not None and evaluations.interrupted():
            raise Interrupted(f"interrupted at t = {t:.6g} s")
        if evaluations.count > budget:
            raise _stalled(budget, t)

    # For a caller that evaluates ``contact_derivative(t, y, fun.compiled, fun.wrench[0])`` in
    # its own compiled code (``dopri``): the Python route for what that cannot answer (it builds
    # the rocks and refreshes ``fun.wrench``), and the evaluations' count and budget.
    fun.compiled, fun.wrench, fun.python_route = compiled, wrench, python_route
    fun.account, fun.evaluations, fun.budget = account, evaluations, budget
    return fun


def _stalled(budget: int, t: float) -> SimulationError:
    return SimulationError(f"more than integrator.max_rhs_evaluations = {budget} "
                           f"right-hand-side evaluations by t = {t:.6g} s (stalled)")
