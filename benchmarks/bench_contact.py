"""Median wall time of one contact evaluation: elements (geometry) + wrench (eqs. 8-14).

Run from the repository root:

    PYTHONPATH=src/hop_sim python benchmarks/bench_contact.py

Each case times the whole per-step work the integrator does for one contact pair: move the
rover's hull to its pose, decompose the overlap into elements, sum the forces and moments.
The 0.2 m cube is pressed 1 mm into the ground or a rock (the brake phase of a take-off
presses it far less; depth changes the number of elements little).
"""

from __future__ import annotations

import timeit

import numpy as np
from scipy.spatial.transform import Rotation

from hop_sim.model.contact import ContactParams, contact_wrench
from hop_sim.model.geometry import ConvexPolyhedron, ground_contact_elements, polyhedron_contact_elements

REPEATS = 2000
DEPTH_M = 1e-3


def _ground_case(rover: ConvexPolyhedron, R: np.ndarray):
    t = np.array([0.0, 0.0, -(rover.vertices @ R.T)[:, 2].min() - DEPTH_M])
    return lambda: ground_contact_elements(rover.transformed(R, t)), t


def _rock_case(rover: ConvexPolyhedron, rock: ConvexPolyhedron, R: np.ndarray):
    """The rover's lowest feature (level face centre, level edge midpoint or corner) pressed
    into the rock's top vertex."""
    top = rock.vertices[np.argmax(rock.vertices[:, 2])]
    body = rover.vertices @ R.T
    feature = body[body[:, 2] <= body[:, 2].min() + 1e-9].mean(axis=0)
    t = top - feature - [0.0, 0.0, DEPTH_M]
    return lambda: polyhedron_contact_elements(rover.transformed(R, t), rock, 1), t


def main() -> None:
    params = ContactParams()
    cube = ConvexPolyhedron.cube(0.2)
    tilt = Rotation.from_euler("xyz", [0.3, 0.2, 0.1]).as_matrix()
    edge_down = Rotation.from_rotvec([np.pi / 4, 0.0, 0.0]).as_matrix()
    corner_down = Rotation.align_vectors([[0.0, 0.0, -1.0]], [[1.0, 1.0, 1.0]])[0].as_matrix()
    icosahedron = ConvexPolyhedron.icosahedron(0.10).transformed(tilt, np.zeros(3))
    cases = {
        "ground, face (flat)": _ground_case(cube, np.eye(3)),
        "ground, edge": _ground_case(cube, Rotation.from_rotvec([0.5, 0.0, 0.0]).as_matrix()),
        "ground, corner": _ground_case(cube, Rotation.from_euler("xy", [0.6, 0.5]).as_matrix()),
        "icosahedron d=0.1, face": _rock_case(cube, icosahedron, np.eye(3)),
        "icosahedron d=0.1, edge": _rock_case(cube, icosahedron, edge_down),
        "icosahedron d=0.1, corner": _rock_case(cube, icosahedron, corner_down),
        "cube rock d=0.1, face": _rock_case(
            cube, ConvexPolyhedron.cube(0.10 / np.sqrt(3)).transformed(tilt, np.zeros(3)), np.eye(3)
        ),
        "geodesic(2) d=0.1, face": _rock_case(
            cube,
            ConvexPolyhedron.geodesic_sphere(0.10, 2).transformed(tilt, np.zeros(3)),
            np.eye(3),
        ),
    }
    v = np.array([0.01, 0.0, -0.002])
    w = np.array([0.0, 0.3, 0.0])
    print(f"{'case':28s} {'elements':>8s} {'geometry us':>12s} {'wrench us':>10s} {'total us':>9s}")
    for name, (make, r) in cases.items():
        el = make()
        t_geo = np.median(timeit.repeat(make, number=1, repeat=REPEATS)) * 1e6
        t_wr = (
            np.median(
                timeit.repeat(lambda: contact_wrench(el, v, w, r, params), number=1, repeat=REPEATS)
            )
            * 1e6
        )
        total = (
            np.median(
                timeit.repeat(
                    lambda: contact_wrench(make(), v, w, r, params), number=1, repeat=REPEATS
                )
            )
            * 1e6
        )
        print(f"{name:28s} {len(el):8d} {t_geo:12.1f} {t_wr:10.1f} {total:9.1f}")


if __name__ == "__main__":
    main()
