"""Gravity models and the frame they are expressed in (the -grad U_g and Omega of paper eq. 1).

Each model gives the gravitational acceleration ``acceleration(r) = -grad U(r)`` and the
potential ``potential(r)`` per unit mass at centre-of-mass positions ``r`` (shape ``(3,)`` or
``(..., 3)``, m) in the asteroid-fixed frame, together with that frame's spin: the vector
``spin_rad_s`` (Omega, frame components) and the point ``center_m`` it spins about (the
asteroid's centre of mass). ``dynamics.py`` adds the Coriolis and centrifugal terms of eq. 1
from these.

- ``UniformGravity``: the paper's take-off study, a constant field (1.0e-4 m/s^2 along -z of
  the terrain frame), no spin; gravity torque is neglected (paper §1.1).
- ``PointMassGravity``: ``U = -GM / |r - c|`` in a frame spinning at ``Omega`` about ``c``,
  for whole hops. Ryugu, for example: ``GM = 30 m^3/s^2``, radius about 450 m, spin period
  7.63 h (``|Omega| = 2.29e-4 rad/s``).

Config keys are ``gravity.<field>``; errors name the key and the allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["GravityError", "GravityModel", "PointMassGravity", "UniformGravity"]


class GravityError(ValueError):
    """A gravity parameter out of range; ``key`` is the config key."""

    def __init__(self, key: str, value: object, allowed: str) -> None:
        # Arrays print as nested lists: one line, and the way they are written in YAML.
        shown = value.tolist() if isinstance(value, np.ndarray) else value
        super().__init__(f"{key} = {shown!r}: {allowed}")
        self.key = key


class GravityModel(Protocol):
    """What the dynamics needs from a gravity model."""

    spin_rad_s: NDArray[np.float64]
    center_m: NDArray[np.float64]

    def acceleration(self, r: ArrayLike) -> NDArray[np.float64]: ...

    def potential(self, r: ArrayLike) -> NDArray[np.float64] | float: ...


def _number(key: str, value: object, allowed: str, ok) -> float:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        number = math.nan
    if not (math.isfinite(number) and ok(number)):
        raise GravityError(key, value, allowed)
    return number


def _vector(key: str, value: object) -> NDArray[np.float64]:
    try:
        vec = np.array(value, dtype=float)
    except (TypeError, ValueError):
        vec = np.full(1, np.nan)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise GravityError(key, value, "must be 3 finite numbers")
    vec.setflags(write=False)
    return vec


_ZERO = np.zeros(3)
_ZERO.setflags(write=False)


@dataclass(frozen=True, eq=False)
class UniformGravity:
    """Constant gravity ``g_m_s2`` (>= 0) along the unit vector ``direction`` (default -z).

    ``potential(r) = -g . r`` (zero at the origin). The frame does not spin: ``spin_rad_s``
    and ``center_m`` are zero.
    """

    g_m_s2: float = 1.0e-4
    direction: ArrayLike = (0.0, 0.0, -1.0)
    spin_rad_s: NDArray[np.float64] = field(init=False, repr=False)
    center_m: NDArray[np.float64] = field(init=False, repr=False)
    vector_m_s2: NDArray[np.float64] = field(init=False, repr=False)
    """The field ``g * direction``."""

    def __post_init__(self) -> None:
        g = _number("gravity.g_m_s2", self.g_m_s2, "must be a finite number >= 0 (m/s^2)",
                    lambda x: x >= 0.0)
        direction = _vector("gravity.direction", self.direction)
        norm = float(np.linalg.norm(direction))
        if norm == 0.0:
            raise GravityError("gravity.direction", self.direction, "must be a non-zero vector")
        unit = direction / norm
        vector = g * unit
        unit.setflags(write=False)
        vector.setflags(write=False)
        object.__setattr__(self, "g_m_s2", g)
        object.__setattr__(self, "direction", unit)
        object.__setattr__(self, "vector_m_s2", vector)
        object.__setattr__(self, "spin_rad_s", _ZERO)
        object.__setattr__(self, "center_m", _ZERO)

    def acceleration(self, r: ArrayLike) -> NDArray[np.float64]:
        """``g`` broadcast to the shape of ``r`` (read-only)."""
        shape = np.shape(r)
        if shape == (3,):
            # The dynamics' hot path: the stored read-only vector, no allocation.
            return self.vector_m_s2
        return np.broadcast_to(self.vector_m_s2, shape)

    def potential(self, r: ArrayLike) -> NDArray[np.float64] | float:
        """``-g . r`` (J/kg)."""
        return -(np.asarray(r, dtype=float) @ self.vector_m_s2)


@dataclass(frozen=True, eq=False)
class PointMassGravity:
    """Point mass ``gm_m3_s2`` (> 0) at ``center_m``, in a frame spinning at ``spin_rad_s``.

    The frame is fixed to the asteroid and turns with it about its centre of mass
    ``center_m``, so ``center_m`` also is the point of the spin axis the centrifugal term is
    measured from. ``potential(r) = -GM / |r - c|``.
    """

    gm_m3_s2: float
    center_m: ArrayLike = (0.0, 0.0, 0.0)
    spin_rad_s: ArrayLike = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        gm = _number("gravity.gm_m3_s2", self.gm_m3_s2, "must be a finite number > 0 (m^3/s^2)",
                     lambda x: x > 0.0)
        object.__setattr__(self, "gm_m3_s2", gm)
        object.__setattr__(self, "center_m", _vector("gravity.center_m", self.center_m))
        object.__setattr__(self, "spin_rad_s", _vector("gravity.spin_rad_s", self.spin_rad_s))

    def acceleration(self, r: ArrayLike) -> NDArray[np.float64]:
        """``-GM (r - c) / |r - c|^3`` (m/s^2)."""
        d = np.asarray(r, dtype=float) - self.center_m
        if d.ndim == 1:
            # The dynamics' hot path: float arithmetic beats numpy reductions on 3 numbers.
            dx, dy, dz = d.tolist()
            k = -self.gm_m3_s2 / (dx * dx + dy * dy + dz * dz) ** 1.5
            return np.array([k * dx, k * dy, k * dz])
        dist = np.linalg.norm(d, axis=-1, keepdims=True)
        return (-self.gm_m3_s2) * d / (dist * dist * dist)

    def potential(self, r: ArrayLike) -> NDArray[np.float64] | float:
        """``-GM / |r - c|`` (J/kg)."""
        d = np.asarray(r, dtype=float) - self.center_m
        return -self.gm_m3_s2 / np.linalg.norm(d, axis=-1)
