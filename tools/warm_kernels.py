"""Compile and cache the Numba kernels of hop_sim (contact geometry, model/overlap.py and
model/polygon.py; the rock field's queries and gap, model/separation.py; the contact wrench,
model/contact.py; attitude and equations of motion, model/attitude.py, sim/dynamics.py and
sim/rhs.py; the compiled Dormand-Prince steps, sim/dopri.py; the pivot search of the
placement, sim/placement.py; the closed-form flight's pose and its touchdown search,
sim/flight.py and sim/flight_events.py, which the take-offs below go through on both terrains).

Run by tools/setup.sh when the kernel sources change, so that the first take-off on rocks, in
the tests or a demo, loads machine code instead of compiling it (about 20 s once). It goes
through the paths a take-off uses: settling on a rock field, a contact evaluation (with the
elements' cells, as the simulator node publishes them), the gap, a take-off on flat ground
and on rocks, and a stretch integrated with no events on each (as a dynamic settle is).
"""

from __future__ import annotations

import sys
import time

import numpy as np


def main() -> int:
    start = time.perf_counter()
    from hop_sim import config, scenario
    from hop_sim.model.geometry import ConvexPolyhedron, polyhedron_contact_elements
    from hop_sim.sim.placement import settled_state

    sc = scenario.build(config.load(overrides=["terrain.preset=rocks_11_12cm"]))
    sim = sc.simulation
    rest = settled_state(sim, 0.0, 0.0, 0.0)
    sim.contact_state(rest)
    sim.contact_state(rest, outlined=True)
    sim.gap(rest)
    sim.run(rest, sc.brake, follow="takeoff")
    sim.trajectory(rest, 1e-3)
    flat = scenario.build(config.load())
    flat.simulation.run(flat.start_state(), flat.brake, follow="takeoff")
    flat.simulation.trajectory(flat.start_state(), 1e-3)
    settled_state(flat.simulation, 0.3, -0.2, 0.7)
    flat.simulation.contact_state(flat.start_state(), outlined=True)
    cube = ConvexPolyhedron.cube(0.1)
    polyhedron_contact_elements(cube, cube.transformed(np.eye(3), np.array([0.05, 0.0, 0.0])))
    print(f"hop_sim kernels compiled and cached in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
