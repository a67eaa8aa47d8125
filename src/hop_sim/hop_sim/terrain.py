"""Terrain bodies the rover touches, and the two questions the integrator asks of them.

A terrain answers, for the rover hull placed in the terrain frame:

- ``elements(hull)``: the contact elements (``geometry.ContactElements``) of the polygonal
  contact model with every terrain body it overlaps;
- ``gap(vertices)``: a signed separation, continuous in the pose, negative exactly when the
  rover overlaps a terrain body. Its zero crossings are the integrator's contact start and
  end events.
- ``top_height_near(x, y, radius)``: an upper bound of the terrain height within ``radius``
  of (x, y), used to confirm a take-off early (see ``simulate.py``).

The ground is the half-space ``z <= 0`` of the terrain frame (body id -1); ``FlatTerrain`` is
the ground alone, the validation case of the paper's eq. 21.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .geometry import ContactElements, ConvexPolyhedron, ground_contact_elements

GROUND_ID = -1


@dataclass(frozen=True)
class FlatTerrain:
    """The ground plane z = 0 with nothing on it."""

    name: str = "flat"
    rock_count: int = 0

    def elements(self, hull: ConvexPolyhedron) -> ContactElements:
        return ground_contact_elements(hull, GROUND_ID)

    def gap(self, vertices: NDArray[np.float64]) -> float:
        """Height of the rover's lowest vertex above the ground (m); the lowest point of a
        convex polyhedron over a plane is one of its vertices."""
        return float(vertices[:, 2].min())

    def surface_height(self, x_m: float, y_m: float) -> float:
        return 0.0

    def top_height_near(self, x_m: float, y_m: float, radius_m: float) -> float:
        """Highest terrain point within ``radius_m`` of (x, y), horizontally (m)."""
        return 0.0
