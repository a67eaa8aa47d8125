"""The rover as a rigid body: hull, mass, inertia, centre of mass, flywheels (paper §1.1).

The model is static and immutable; the changing state is the array described in
``docs/conventions.md``. Modelling choice (stated here and in the docs): ``mass_kg`` and
``inertia_kg_m2`` are those of the *whole* rover with its six wheels held fixed to the shell
(the paper's 20 kg homogeneous cube, ``I = m a^2 / 6``, includes the wheels). The wheels'
spin relative to the shell enters only through ``I_f omega_f`` in eqs. 3-4.

Config keys are ``rover.<field>`` (``rover.flywheels.<field>`` for the wheels); every
validation error names its key and the allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull, QhullError

from hop_sim.config import DEFAULTS
from hop_sim.errors import ConfigError
from hop_sim.model.flywheel import FlywheelSet

__all__ = ["RoverModel", "cube_vertices"]

# Relative slack for checks that exact input meets with equality (a symmetric tensor typed
# with rounded digits, a flat body on the triangle-inequality boundary).
_REL_TOL = 1e-9


def cube_vertices(edge_m: float) -> NDArray[np.float64]:
    """(8, 3) vertices of an axis-aligned cube of edge ``edge_m`` centred on the origin."""
    h = 0.5 * edge_m
    return np.array([[sx, sy, sz] for sx in (-h, h) for sy in (-h, h) for sz in (-h, h)])


def _array(key: str, value: object, shape: tuple[int | None, ...],
           what: str) -> NDArray[np.float64]:
    """``value`` as a finite float array whose shape matches ``shape`` (``None``: any length)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(key, value, f"must be {what}") from None
    ok = arr.ndim == len(shape) and all(n is None or n == m for n, m in zip(shape, arr.shape))
    if not ok or not np.all(np.isfinite(arr)):
        raise ConfigError(key, value, f"must be {what}")
    return arr


@dataclass(frozen=True, eq=False)
class RoverModel:
    """Rigid rover with six flywheels.

    Parameters (units in the names):

    - ``mass_kg``: total mass including the wheels, finite, greater than the six wheels'
      mass (default 20 kg).
    - ``edge_m``: edge of the default cube hull, used when ``vertices_m`` is not given
      (default 0.20 m).
    - ``vertices_m``: (N >= 4, 3) hull vertices in the shell's frame, whose axes are the
      body axes; the hull is their convex hull (``geometry.py`` builds the polyhedron).
    - ``com_offset_m``: centre of mass in that frame (default: its origin); it must lie
      inside the hull.
    - ``inertia_kg_m2``: 3x3 inertia tensor about the centre of mass in body axes. Default:
      the homogeneous cube's ``mass_kg * edge_m^2 / 6 * I``, available only for the default
      cube with no offset; any other hull or offset needs an explicit tensor.
    - ``flywheels``: the six wheels (``FlywheelSet``).

    Derived, read-only arrays: ``hull_vertices`` (N, 3) about the centre of mass (the body
    frame ``base_link``), ``inertia`` (3, 3) and ``inertia_inv``.
    """

    mass_kg: float = DEFAULTS["rover.mass_kg"]
    edge_m: float = DEFAULTS["rover.edge_m"]
    vertices_m: ArrayLike | None = None
    com_offset_m: ArrayLike = tuple(DEFAULTS["rover.com_offset_m"])
    inertia_kg_m2: ArrayLike | None = None
    flywheels: FlywheelSet = field(default_factory=FlywheelSet)
    hull_vertices: NDArray[np.float64] = field(init=False, repr=False)
    inertia: NDArray[np.float64] = field(init=False, repr=False)
    inertia_inv: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        mass = self._mass()
        vertices = self._vertices()
        offset = _array("rover.com_offset_m", self.com_offset_m, (3,), "3 finite numbers (m)")
        hull_vertices = vertices - offset
        self._check_com_inside(hull_vertices, offset)
        self._check_wheels_fit(hull_vertices)
        inertia = self._inertia(mass, hull_vertices, offset)
        for name, arr in (("hull_vertices", hull_vertices), ("inertia", inertia),
                          ("inertia_inv", np.linalg.inv(inertia))):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "mass_kg", mass)

    def _mass(self) -> float:
        try:
            mass = float(self.mass_kg)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            mass = math.nan
        wheels = self.flywheels.total_mass_kg
        if not (math.isfinite(mass) and mass > wheels):
            raise ConfigError("rover.mass_kg", self.mass_kg,
                              f"must be a finite number > {wheels:g} kg (it includes the six "
                              "flywheels of rover.flywheels.mass_kg each)")
        return mass

    def _vertices(self) -> NDArray[np.float64]:
        if self.vertices_m is None:
            try:
                edge = float(self.edge_m)
            except (TypeError, ValueError):
                edge = math.nan
            if not (math.isfinite(edge) and edge > 0.0):
                raise ConfigError("rover.edge_m", self.edge_m, "must be a finite number > 0 (m)")
            object.__setattr__(self, "edge_m", edge)
            return cube_vertices(edge)
        return _array("rover.vertices_m", self.vertices_m, (None, 3),
                      "an (N, 3) array of finite vertex coordinates (m), N >= 4")

    def _check_com_inside(self, hull_vertices: NDArray[np.float64],
                          offset: NDArray[np.float64]) -> None:
        # Every mass distribution has its centre of mass inside its convex hull.
        try:
            hull = ConvexHull(hull_vertices)
        except (QhullError, ValueError):
            raise ConfigError("rover.vertices_m", self.vertices_m,
                              "must span a solid: at least 4 points not all in one plane") from None
        inside = np.setdiff1d(np.arange(len(hull_vertices)), hull.vertices)
        if len(inside):
            # The contact model needs the rover's own surface; a listed point that is not a
            # corner of its convex hull means the intended shape was not convex.
            raise ConfigError("rover.vertices_m", hull_vertices[inside[0]].tolist(),
                              f"vertex {inside[0]} is not a corner of the convex hull: the rover "
                              "must be convex, list only its corners")
        size = np.ptp(hull_vertices, axis=0).max()
        if np.any(hull.equations[:, 3] > _REL_TOL * size):
            raise ConfigError("rover.com_offset_m", offset.tolist(),
                              "must lie inside the hull of rover.vertices_m")

    def _check_wheels_fit(self, hull_vertices: NDArray[np.float64]) -> None:
        # Each wheel's disc lies in the plane of two body axes: it fits in the hull's box only
        # if its diameter is at most the hull's narrowest width along the body axes.
        narrowest = float(np.ptp(hull_vertices, axis=0).min())
        if self.flywheels.diameter_m > narrowest * (1.0 + _REL_TOL):
            raise ConfigError("rover.flywheels.diameter_m", self.flywheels.diameter_m,
                              f"must fit in the hull: at most its narrowest width, {narrowest:g} m")

    def _inertia(self, mass: float, hull_vertices: NDArray[np.float64],
                 offset: NDArray[np.float64]) -> NDArray[np.float64]:
        key = "rover.inertia_kg_m2"
        if self.inertia_kg_m2 is None:
            if self.vertices_m is not None or np.any(offset != 0.0):
                raise ConfigError(key, None, "must be given when rover.vertices_m or "
                                  "rover.com_offset_m is (the default m a^2/6 I is the "
                                  "homogeneous centred cube's)")
            return np.eye(3) * (mass * self.edge_m**2 / 6.0)
        inertia = _array(key, self.inertia_kg_m2, (3, 3), "a 3x3 array of finite numbers (kg m^2)")
        scale = np.abs(inertia).max()
        if np.abs(inertia - inertia.T).max() > _REL_TOL * scale:
            raise ConfigError(key, inertia.tolist(), "must be symmetric")
        inertia = 0.5 * (inertia + inertia.T)
        moments, axes = np.linalg.eigh(inertia)
        if moments[0] <= 0.0:
            raise ConfigError(key, inertia.tolist(),
                              f"must be positive definite (principal moments {moments.tolist()})")
        # Each principal moment is a sum of m (d_j^2 + d_k^2) terms, so none can exceed the
        # sum of the other two (equality: a flat body).
        if moments[2] > (moments[0] + moments[1]) * (1.0 + _REL_TOL):
            raise ConfigError(key, inertia.tolist(),
                              f"principal moments {moments.tolist()} must satisfy the triangle "
                              "inequality I3 <= I1 + I2")
        # Distance^2 from an axis is convex in position, so over the hull it peaks at a
        # vertex: no mass inside the hull gives a moment above m * (that peak).
        for moment, axis in zip(moments, axes.T):
            along = hull_vertices @ axis
            reach2 = (np.einsum("ij,ij->i", hull_vertices, hull_vertices) - along**2).max()
            if moment > mass * reach2 * (1.0 + _REL_TOL):
                raise ConfigError(key, inertia.tolist(),
                                  f"principal moment {moment:g} kg m^2 exceeds "
                                  f"rover.mass_kg * {reach2:g} m^2, the most any mass inside "
                                  "the hull can give about that axis (check the units)")
        return inertia
