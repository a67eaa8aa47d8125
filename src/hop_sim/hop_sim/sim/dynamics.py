"""Rigid-body equations of motion of the rover (paper eqs. 1, 3-5) and their invariants.

State ``y`` (13,), as in ``docs/conventions.md``: ``r`` (0:3) centre of mass in the
asteroid-fixed frame, ``v`` (3:6) its velocity relative to that frame, ``q`` (6:10) the
scalar-last attitude quaternion (``R(q)`` maps body to frame components), ``omega``
(10:13) the shell's *inertial* angular velocity in body components.

- Translation, eq. 1, in the frame spinning at ``Omega`` about ``c`` (``gravity``):
  ``r'' = -2 Omega x r' - Omega x (Omega x (r - c)) + g(r) + F_c / m``.
- Rotation, eq. 4, in the body frame:
  ``I omega' = -omega x (I omega) + M_c - omega x (I_f omega_f) - I_f omega_f'``,
  with the wheel speeds ``omega_f`` relative to the shell from the brake law (eq. 2).
- Attitude, eq. 5 (see ``attitude.py`` for how the paper's matrices relate to ours):
  ``q' = 0.5 q (x) [omega_rel, 0]``, ``omega_rel = omega - R(q)^T Omega``.

The contact wrench comes from ``wrench_fn(t, y) -> (F, M)``: the contact force and its
moment about the centre of mass, both in frame (terrain) components, as the contact code
computes them; ``rhs`` turns ``M`` into body components. Gravity torque is neglected
(paper §1.1).
"""

from __future__ import annotations

from collections.abc import Callable

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hop_sim.model.attitude import _quat_rate, _rotation, rotation_matrix
from hop_sim.model.flywheel import BrakeCommand, BrakePhase
from hop_sim.model.gravity import GravityModel
from hop_sim.model.rover import RoverModel

__all__ = [
    "STATE_SIZE",
    "at_rest",
    "rate_in_frame",
    "BrakeLaw",
    "WrenchFn",
    "angular_momentum_world",
    "energy",
    "jacobi_integral",
    "rhs",
    "wheel_momentum",
]

STATE_SIZE = 13
_ZERO = np.zeros(3)

BrakeLaw = BrakeCommand | BrakePhase
"""The whole brake law, or one smooth piece of it (``BrakeCommand.phase``) for integrating
between breakpoints."""

WrenchFn = Callable[[float, NDArray[np.float64]], tuple[ArrayLike, ArrayLike]]
"""``(t, y) -> (F_c, M_c)``: contact force (N) and moment about the CoM (N m), frame components."""


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    # np.cross costs ~15 us on two 3-vectors (generic broadcasting); this costs ~0.5 us.
    ax, ay, az = a.tolist()
    bx, by, bz = b.tolist()
    return np.array([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])


def wheel_momentum(t: float, model: RoverModel, brake: BrakeLaw | None
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(I_f omega_f, I_f omega_f')`` in body components at time ``t`` (eqs. 2-4).

    ``brake=None`` means every wheel is at rest relative to the shell.
    """
    if brake is None:
        return np.zeros(3), np.zeros(3)
    wheels = model.flywheels
    # Only the braked pair accelerates, both its wheels alike about the pair's axis.
    h_f_dot = np.zeros(3)
    h_f_dot[brake.axis] = 2.0 * wheels.spin_inertia_kg_m2 * brake.pair_accel(t)
    return wheels.momentum_body(brake.relative_speeds(t)), h_f_dot


def rhs(t: float, y: NDArray[np.float64], model: RoverModel, gravity: GravityModel,
        brake: BrakeLaw | None = None, wrench_fn: WrenchFn | None = None
        ) -> NDArray[np.float64]:
    """``dy/dt`` (13,) of eqs. 1, 4 and 5; the signature ``solve_ivp(fun, ..., args=...)`` takes.

    ``brake=None``: wheels at rest relative to the shell; ``wrench_fn=None``: no contact.
    The wheel acceleration jumps at ``brake.breakpoints``: integrate up to each of them
    rather than across, passing ``brake.phase(start of the interval)`` as ``brake``.
    """
    y = np.ascontiguousarray(y, dtype=float)
    if wrench_fn is None:
        force = moment = _ZERO
    else:
        force, moment = (np.ascontiguousarray(x, dtype=float) for x in wrench_fn(t, y))
    h_f, h_f_dot = wheel_momentum(t, model, brake)
    return derivative(y, model.mass_kg, model.inertia, model.inertia_inv, gravity.acceleration(y[0:3]),
                      gravity.spin_rad_s, gravity.center_m, force, moment, h_f, h_f_dot)


@nb.njit(cache=True, nogil=True)
def derivative(y, mass, inertia, inertia_inv, accel_g, spin, center, force, moment, h_f, h_f_dot):
    """Eqs. 1, 4 and 5 (compiled; ``rhs`` and the integrator's hot path call it): ``dy/dt``
    (13,) from the state, the rover's mass (kg), inertia and its inverse (body, kg m^2),
    gravity at ``y[0:3]`` and the frame's spin about ``center``, the contact force and moment
    about the centre of mass (frame components), and the wheels' momentum ``I_f omega_f``
    and its rate (body components)."""
    rot = _rotation(y[6:10])
    v = y[3:6]
    omega = y[10:13]
    dy = np.empty(13)
    dy[0:3] = v
    accel = accel_g + force / mass
    omega_rel = omega.copy()
    if spin[0] != 0.0 or spin[1] != 0.0 or spin[2] != 0.0:
        lever = y[0:3] - center
        accel = accel - 2.0 * _cross3(spin, v) - _cross3(spin, _cross3(spin, lever))
        for i in range(3):
            omega_rel[i] -= spin[0] * rot[0, i] + spin[1] * rot[1, i] + spin[2] * rot[2, i]
    dy[3:6] = accel
    dy[6:10] = _quat_rate(y[6:10], omega_rel)
    h_total = _matvec(inertia, omega) + h_f
    torque = -_cross3(omega, h_total) - h_f_dot
    for i in range(3):
        torque[i] += moment[0] * rot[0, i] + moment[1] * rot[1, i] + moment[2] * rot[2, i]
    dy[10:13] = _matvec(inertia_inv, torque)
    return dy


@nb.njit(cache=True, nogil=True)
def _matvec(m, x):
    out = np.zeros(3)
    for i in range(3):
        for j in range(3):
            out[i] += m[i, j] * x[j]
    return out


@nb.njit(cache=True, nogil=True)
def _cross3(a, b):
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


def at_rest(y: ArrayLike, gravity: GravityModel) -> NDArray[np.float64]:
    """``y`` (13,) at rest in the frame: zero velocity, and the shell turning with the frame,
    ``omega = R(q)^T Omega`` (``omega`` is inertial; zero for a frame that does not spin)."""
    out = np.array(y, dtype=float)
    out[3:6] = 0.0
    out[10:13] = gravity.spin_rad_s @ rotation_matrix(out[6:10])
    return out


def rate_in_frame(y: NDArray[np.float64], gravity: GravityModel) -> NDArray[np.float64]:
    """The shell's angular velocity relative to the frame, ``omega - R(q)^T Omega``, body
    components (rad/s): ``y`` of shape (13,) or (13, N)."""
    y = np.asarray(y, dtype=float)
    spin = gravity.spin_rad_s
    if not spin.any():
        return y[10:13]
    rot = rotation_matrix(np.moveaxis(y[6:10], 0, -1))
    return y[10:13] - np.moveaxis(spin @ rot, -1, 0)


def angular_momentum_world(y: NDArray[np.float64], model: RoverModel, t: float = 0.0,
                           brake: BrakeLaw | None = None) -> NDArray[np.float64]:
    """Angular momentum about the CoM, ``R(q) (I omega + I_f omega_f)``, in frame components.

    Constant in torque-free motion in a non-spinning frame, through braking and lock-up
    (eq. 3 with ``M_c = 0``).
    """
    y = np.asarray(y, dtype=float)
    h_f, _ = wheel_momentum(t, model, brake)
    return rotation_matrix(y[6:10]) @ (model.inertia @ y[10:13] + h_f)


def energy(y: NDArray[np.float64], model: RoverModel, gravity: GravityModel, t: float = 0.0,
           brake: BrakeLaw | None = None) -> float:
    """Mechanical energy (J): translational and rotational kinetic energy plus ``m U(r)``.

    Rotational kinetic energy, wheels included: ``0.5 omega.I omega + omega.(I_f omega_f)
    + 0.5 sum I_f omega_f,i^2`` (``I`` holds the wheels' fixed-wheel inertia). The velocity
    is relative to the frame, so this is an energy only for a non-spinning frame
    (``jacobi_integral`` is the invariant of a spinning one). Conserved in free flight while
    the wheels are still relative to the shell; a brake dissipates it, and a wheel held at a
    non-zero relative speed is driven by its motor whenever the shell's rate along its axis
    changes.
    """
    y = np.asarray(y, dtype=float)
    v = y[3:6]
    omega = y[10:13]
    wheels = model.flywheels
    speeds = np.zeros(6) if brake is None else brake.relative_speeds(t)
    rotational = (0.5 * omega @ model.inertia @ omega + omega @ wheels.momentum_body(speeds)
                  + 0.5 * wheels.spin_inertia_kg_m2 * float(speeds @ speeds))
    return float(model.mass_kg * (0.5 * v @ v + gravity.potential(y[0:3])) + rotational)


def jacobi_integral(y: NDArray[np.float64], gravity: GravityModel) -> float:
    """``0.5 |v|^2 - 0.5 |Omega x (r - c)|^2 + U(r)`` (J/kg), conserved by eq. 1 without contact."""
    y = np.asarray(y, dtype=float)
    v = y[3:6]
    lever = _cross(gravity.spin_rad_s, y[0:3] - gravity.center_m)
    return float(0.5 * v @ v - 0.5 * lever @ lever + gravity.potential(y[0:3]))
