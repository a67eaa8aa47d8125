"""The terrain's surface as a triangle mesh (.stl, .obj, .glb), for RViz, Foxglove or a viewer.

``terrain_mesh`` gives the ground square and every rock's part above it (the rock shapes of
``rockpack.prototypes``, sized, turned and placed as ``terrain.RockTerrain`` drew them, cut to
``z >= 0``) as one ``trimesh.Trimesh``; ``export_terrain_mesh`` writes it, the file's suffix
picking the format (``MESH_FORMATS``).
"""

from __future__ import annotations

import pathlib
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from hop_sim import files
from hop_sim.model.rockpack import prototypes
from hop_sim.model.terrain import FlatTerrain, RockTerrain

if TYPE_CHECKING:
    import trimesh

__all__ = ["MESH_FORMATS", "export_terrain_mesh", "rock_triangles", "terrain_mesh"]

MESH_FORMATS = ("stl", "obj", "glb")


def _triangles_above_ground(tri: NDArray[np.float64]) -> NDArray[np.float64]:
    """Triangles (T, 3, 3) cut to ``z >= 0``, orientation kept: a triangle with one vertex
    below becomes two, with two below one, with all three below none."""
    above = tri[..., 2] >= 0.0
    n_above = above.sum(axis=1)
    mixed = (n_above == 1) | (n_above == 2)
    t, up, n = tri[mixed], above[mixed], n_above[mixed]
    # Roll each triangle so that its odd one out (the vertex alone on its side of z = 0) comes first.
    lone = np.where(n == 1, np.argmax(up, axis=1), np.argmin(up, axis=1))
    t = np.take_along_axis(t, ((lone[:, None] + np.arange(3)) % 3)[..., None], axis=1)
    a, b, c = t[:, 0], t[:, 1], t[:, 2]
    ab = a + (a[:, 2] / (a[:, 2] - b[:, 2]))[:, None] * (b - a)
    ac = a + (a[:, 2] / (a[:, 2] - c[:, 2]))[:, None] * (c - a)
    ab[:, 2] = ac[:, 2] = 0.0       # on the cut exactly (the interpolation leaves ~1e-17)
    one, two = n == 1, n == 2
    return np.concatenate([tri[n_above == 3],
                           np.stack([a, ab, ac], axis=1)[one],
                           np.stack([ab, b, c], axis=1)[two],
                           np.stack([ab, c, ac], axis=1)[two]])


def rock_triangles(terrain: FlatTerrain | RockTerrain) -> list[NDArray[np.float64]]:
    """Every rock's surface above the ground as triangles (T, 3, 3) in the terrain frame (m),
    one array per rock shape (``rockpack.prototypes`` order; empty on flat ground): the shapes
    sized, turned and placed as ``terrain.RockTerrain`` drew them, cut to ``z >= 0``."""
    if not isinstance(terrain, RockTerrain):
        return []
    parts = []
    for kind, proto in enumerate(prototypes()):
        ids = np.flatnonzero(terrain.kinds == kind)
        world = (np.matmul(proto.poly.vertices * terrain.diameters_m[ids, None, None],
                           terrain.rotations[ids].transpose(0, 2, 1)) + terrain.centers_m[ids, None, :])
        parts.append(_triangles_above_ground(world[:, proto.triangles].reshape(-1, 3, 3)))
    return parts


def terrain_mesh(terrain: FlatTerrain | RockTerrain, ground_size_m: float | None = None) -> trimesh.Trimesh:
    """The terrain's surface as one ``trimesh.Trimesh`` (terrain frame, metres): the ground
    square (side ``ground_size_m``, default the rock field's side or 2 m) and every rock's
    part above it (``rock_triangles``). Rocks where they overlap are not merged; the parts are
    separate shells."""
    import trimesh  # only meshes need it, and it is slow to import

    spec = terrain.spec if isinstance(terrain, RockTerrain) else None
    half = 0.5 * (ground_size_m or (spec.size_m if spec is not None else 2.0))
    parts = [np.array([[[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0]],
                       [[-half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]]]), *rock_triangles(terrain)]
    soup = np.concatenate(parts)
    mesh = trimesh.Trimesh(vertices=soup.reshape(-1, 3), faces=np.arange(3 * len(soup)).reshape(-1, 3), process=False)
    mesh.merge_vertices()
    return mesh


def export_terrain_mesh(terrain: FlatTerrain | RockTerrain, path: str | pathlib.Path) -> trimesh.Trimesh:
    """Write ``terrain_mesh(terrain)`` to ``path``; the suffix picks the format (``MESH_FORMATS``).
    Returns the mesh."""
    path = pathlib.Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in MESH_FORMATS:
        raise ValueError(f"{path}: unsupported mesh format {path.suffix!r} (use .stl, .obj or .glb)")
    mesh = terrain_mesh(terrain)
    files.write(path, mesh.export(file_type=fmt))
    return mesh
