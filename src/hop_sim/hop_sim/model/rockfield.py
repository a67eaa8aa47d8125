"""The rock field's recipe (paper §2.1, eqs. 15-19; SPEC §4): sizes, count, shapes, presets.

A rock field is the ground and ``x`` convex rocks on the square plane centred on the origin.
``terrain.RockTerrain`` draws one from ``numpy.random.default_rng(seed)`` in this order, so that
a seed gives the same terrain bit for bit:

- sizes ``d`` by the truncated power law, eq. 18: ``d = d_min / (1 - eps gamma)^(1/alpha)``,
  ``eps = 1 - (d_min / d_max)^alpha``, ``gamma ~ U[0, 1)`` (``rock_sizes``: the power law of
  eq. 15 renormalised to the bin; eq. 17 is the case ``d_max -> inf``). A rock's size is its
  circumscribed diameter, the diameter of the sphere through its vertices;
- the count, eq. 19: ``x = 4 / d_m^2`` on the paper's 2 m x 2 m plane, ``d_m`` the middle of
  the bin, i.e. one rock per ``d_m^2`` of plane: ``round(size^2 / d_m^2)`` for other sizes
  (17,778 rocks of 1-2 cm, 302 of 11-12 cm; ``RockFieldSpec.count``);
- centres uniform on the ``size x size`` square centred on the origin;
- shapes uniform over ``SHAPES``: sphere (an icosahedron subdivided once), tetrahedron, cube,
  octahedron, dodecahedron, icosahedron;
- orientations uniform (``Rotation.random``);
- embedding: each rock, once turned, is sunk until ``embed_fraction`` (default 1/4,
  ``DEFAULT_EMBED_FRACTION``) of its height, its vertical extent, is below the ground: bottom
  at ``-f h``, top at ``(1 - f) h``.

``PRESETS`` are the paper's six size bins, and ``flat``, the ground alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hop_sim.config import DEFAULTS, is_number
from hop_sim.errors import ConfigError

__all__ = ["DEFAULT_EMBED_FRACTION", "PRESETS", "SHAPES", "SPHERE_SUBDIVISIONS", "RockFieldSpec", "checked_shapes",
           "rock_sizes"]

#: The paper's rock shapes; ``RockTerrain.kinds`` indexes this tuple.
SHAPES = ("sphere", "tetrahedron", "cube", "octahedron", "dodecahedron", "icosahedron")

#: The tessellated sphere is the icosahedron subdivided once (80 triangles, 42 vertices): a
#: second subdivision quadruples the faces, and with them the cost of every contact with it,
#: for a shape that differs from this one by under 2 % of its radius.
SPHERE_SUBDIVISIONS = 1

#: Fraction of a rock's height (its vertical extent after rotation) below the ground plane.
DEFAULT_EMBED_FRACTION = DEFAULTS["terrain.embed_fraction"]

#: Size bins (d_min_m, d_max_m) of the paper's six terrains; ``flat`` has no rocks.
PRESETS: dict[str, tuple[float, float] | None] = {
    "flat": None,
    "rocks_1_2cm": (0.01, 0.02),
    "rocks_3_4cm": (0.03, 0.04),
    "rocks_5_6cm": (0.05, 0.06),
    "rocks_7_8cm": (0.07, 0.08),
    "rocks_9_10cm": (0.09, 0.10),
    "rocks_11_12cm": (0.11, 0.12),
}

# A field of more rocks than this would need gigabytes: refuse it instead.
_MAX_ROCKS = 5_000_000


@dataclass(frozen=True)
class RockFieldSpec:
    """What a rock field is made of; config keys ``terrain.<field>``, lengths in metres.

    - ``d_min_m < d_max_m``: the size bin of the truncated power law (eq. 18). A rock's size
      ``d`` is its circumscribed diameter: the diameter of the sphere through its vertices.
    - ``alpha``: the power-law exponent (eqs. 15-18), > 0; larger means fewer large rocks.
    - ``size_m``: side of the square plane, centred on the origin (the paper's 2 m).
    - ``embed_fraction``: in [0, 1), the fraction of each rock's height (vertical extent after
      its rotation) below the ground plane.
    - ``shapes``: names from ``SHAPES`` to draw from, uniformly.
    - ``name``: the terrain's name (the preset's).
    """

    d_min_m: float
    d_max_m: float
    alpha: float = DEFAULTS["terrain.alpha"]
    size_m: float = DEFAULTS["terrain.size_m"]
    embed_fraction: float = DEFAULT_EMBED_FRACTION
    shapes: tuple[str, ...] = SHAPES
    name: str = "rocks"

    def __post_init__(self) -> None:
        for key in ("d_min_m", "d_max_m", "alpha", "size_m"):
            value = getattr(self, key)
            if not (is_number(value) and math.isfinite(value) and value > 0):
                raise ConfigError(f"terrain.{key}", value, "must be a finite number > 0")
            object.__setattr__(self, key, float(value))
        if not self.d_min_m < self.d_max_m:
            raise ConfigError("terrain.d_min_m", self.d_min_m,
                              f"must be less than terrain.d_max_m = {self.d_max_m!r}")
        f = self.embed_fraction
        if not (is_number(f) and 0.0 <= f < 1.0):
            raise ConfigError("terrain.embed_fraction", f, "must be a number in [0, 1)")
        object.__setattr__(self, "embed_fraction", float(f))
        object.__setattr__(self, "shapes", checked_shapes(self.shapes))
        per_side = self.size_m / self.d_mid_m
        if not 0.5 <= per_side <= 2.0 * math.sqrt(_MAX_ROCKS) or not 1 <= self.count <= _MAX_ROCKS:
            count = per_side * per_side     # inf rather than OverflowError beyond the float range
            digits = 2.0 * (math.log10(self.size_m) - math.log10(self.d_mid_m))
            shown = f"{count:.4g}" if math.isfinite(count) else f"about 10^{digits:.0f}"
            raise ConfigError("terrain.size_m", self.size_m,
                              f"gives {shown} rocks of {self.d_min_m:g}-{self.d_max_m:g} m (eq. 19); "
                              f"must give 1 to {_MAX_ROCKS}")

    @property
    def d_mid_m(self) -> float:
        """The bin's middle ``d_m`` (eq. 19)."""
        return 0.5 * (self.d_min_m + self.d_max_m)

    @property
    def count(self) -> int:
        """Number of rocks, eq. 19: one per ``d_m^2`` of plane, ``x = 4 / d_m^2`` on 2 m x 2 m."""
        return round(self.size_m**2 / self.d_mid_m**2)


def checked_shapes(shapes) -> tuple[str, ...]:
    """``shapes`` (a name or names of ``SHAPES``) as a tuple; ``ConfigError`` naming
    ``terrain.shapes`` for an unknown name or none."""
    shapes = (shapes,) if isinstance(shapes, str) else tuple(shapes)
    unknown = [s for s in shapes if s not in SHAPES]
    if not shapes or unknown:
        what = f"unknown shape {unknown[0]!r}" if unknown else "no shape given"
        raise ConfigError("terrain.shapes", ",".join(map(str, shapes)), f"{what} (available: {', '.join(SHAPES)})")
    return shapes


def rock_sizes(rng: np.random.Generator, count: int, d_min_m: float, d_max_m: float,
               alpha: float = DEFAULTS["terrain.alpha"]) -> NDArray[np.float64]:
    """``count`` rock sizes (m) from the truncated power law, eq. 18.

    ``d = d_min / (1 - eps gamma)^(1/alpha)``, ``eps = 1 - (d_min / d_max)^alpha``,
    ``gamma ~ U[0, 1)``: the inverse of the CDF ``(1 - (d_min / d)^alpha) / eps`` on
    ``[d_min, d_max]``, eq. 15 renormalised to the bin (eq. 17 is the case ``d_max -> inf``).
    """
    eps = 1.0 - (d_min_m / d_max_m) ** alpha
    d = d_min_m / (1.0 - eps * rng.random(count)) ** (1.0 / alpha)
    # gamma -> 1 reaches d_max only up to rounding, which may land one ulp beyond it.
    return np.minimum(d, d_max_m)
