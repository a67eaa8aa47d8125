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
  for whole hops. ``PointMassGravity.on_surface`` places the terrain frame on the surface of
  a spherical body at a latitude (see there), and ``BODIES`` holds the published numbers of
  three bodies (``gravity.body``).

Config keys are ``gravity.<field>``; errors name the key and the allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hop_sim.config import DEFAULTS
from hop_sim.errors import ConfigError

__all__ = ["BODIES", "Body", "GravityModel", "PointMassGravity", "UniformGravity"]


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
        raise ConfigError(key, value, allowed)
    return number


def _vector(key: str, value: object) -> NDArray[np.float64]:
    try:
        vec = np.array(value, dtype=float)
    except (TypeError, ValueError):
        vec = np.full(1, np.nan)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise ConfigError(key, value, "must be 3 finite numbers")
    vec.setflags(write=False)
    return vec


_ZERO = np.zeros(3)
_ZERO.setflags(write=False)

GRAVITATIONAL_CONSTANT = 6.67430e-11
"""G (m^3 kg^-1 s^-2), CODATA 2018."""


@dataclass(frozen=True)
class Body:
    """A body preset for ``gravity.body``: a sphere of mean radius ``radius_m`` with the
    whole body's ``gm_m3_s2`` at its centre, spinning once per sidereal ``spin_period_s``."""

    gm_m3_s2: float
    radius_m: float
    spin_period_s: float
    source: str


# Kamo'oalewa's mass has never been measured and its size is known only from its brightness:
# the diameter is the 41 m that H = 24.3 gives with an assumed S-type albedo of 0.20 (within
# the 40-100 m usually quoted), and the density an assumed 2500 kg/m^3 (stony, lunar-like
# silicates). Its spin is fast: Omega^2 R is 20 times GM / R^2 whatever the radius, so at any
# latitude below about 77 deg the centrifugal acceleration exceeds gravity and only cohesion
# holds the surface. Keep the rover near the pole there.
_KAMOOALEWA_RADIUS_M = 20.5
_KAMOOALEWA_DENSITY_KG_M3 = 2500.0

BODIES: dict[str, Body] = {
    "kamooalewa": Body(
        gm_m3_s2=GRAVITATIONAL_CONSTANT * _KAMOOALEWA_DENSITY_KG_M3 * 4.0 / 3.0 * math.pi
        * _KAMOOALEWA_RADIUS_M ** 3,
        radius_m=_KAMOOALEWA_RADIUS_M, spin_period_s=28.3 * 60.0,
        source="469219 Kamo'oalewa (2016 HO3): period 28.3 min (Sharkey et al. 2021, Commun. Earth "
               "Environ. 2, 231); diameter 41 m (H = 24.3, albedo 0.20 assumed) and density "
               "2500 kg/m^3 assumed, so GM = 6.0e-3 m^3/s^2"),
    "ryugu": Body(
        gm_m3_s2=30.0, radius_m=448.0, spin_period_s=7.63262 * 3600.0,
        source="162173 Ryugu: GM = 30.0 m^3/s^2, mean radius 448 m, period 7.63262 h "
               "(Watanabe et al. 2019, Science 364, 268)"),
    "bennu": Body(
        gm_m3_s2=4.892, radius_m=245.03, spin_period_s=4.296057 * 3600.0,
        source="101955 Bennu: GM = 4.892 m^3/s^2 (Scheeres et al. 2019, Nat. Astron. 3, 352), "
               "mean radius 245.03 m, period 4.296057 h (Lauretta et al. 2019, Nature 568, 55)"),
}
"""Published numbers of the bodies ``gravity.body`` names."""


@dataclass(frozen=True, eq=False)
class UniformGravity:
    """Constant gravity ``g_m_s2`` (>= 0) along the unit vector ``direction`` (default -z).

    ``potential(r) = -g . r`` (zero at the origin). The frame does not spin: ``spin_rad_s``
    and ``center_m`` are zero.
    """

    g_m_s2: float = DEFAULTS["gravity.g_m_s2"]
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
            raise ConfigError("gravity.direction", self.direction, "must be a non-zero vector")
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

    @classmethod
    def on_surface(cls, gm_m3_s2: float, radius_m: float,
                   spin_period_s: float = DEFAULTS["gravity.spin_period_s"],
                   latitude_deg: float = DEFAULTS["gravity.latitude_deg"]) -> PointMassGravity:
        """The field in a terrain frame on the surface of a spherical body.

        The frame's origin is ``radius_m`` above the body's centre of mass, which sits at
        ``(0, 0, -radius_m)``: z is the local radial up, x points east and y north (ENU,
        REP-103). The body spins about its north axis once per ``spin_period_s`` (0: no spin),
        which in these components is ``Omega = (2 pi / P) (0, cos lat, sin lat)``: along +z at
        the north pole (``latitude_deg = 90``, the default, where x and y are any horizontal
        pair), along +y at the equator. At the equator the centrifugal acceleration
        ``Omega^2 R`` is radial and largest, and the Coriolis acceleration of an east-west
        hop has a vertical part; at the poles both are horizontal.
        """
        radius = _number("gravity.radius_m", radius_m, "must be > 0 for gravity.model = point_mass",
                         lambda x: x > 0.0)
        period = _number("gravity.spin_period_s", spin_period_s, "must be >= 0 (0: no spin)",
                         lambda x: x >= 0.0)
        latitude = _number("gravity.latitude_deg", latitude_deg,
                           "must be in [-90, 90] (deg; 90: the north pole)", lambda x: -90.0 <= x <= 90.0)
        rate = 2.0 * math.pi / period if period > 0 else 0.0
        # Exact components at the poles and the equator, where cos / sin of the radians are not.
        lat = math.radians(latitude)
        cos_lat = 0.0 if abs(latitude) == 90.0 else math.cos(lat)
        sin_lat = math.copysign(1.0, latitude) if abs(latitude) == 90.0 else math.sin(lat)
        return cls(gm_m3_s2=gm_m3_s2, center_m=(0.0, 0.0, -radius),
                   spin_rad_s=(0.0, rate * cos_lat, rate * sin_lat))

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
