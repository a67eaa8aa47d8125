"""Rock terrain costs against the targets of issue 4 (medians, wall time, this machine).

Run from the repository root:

    PYTHONPATH=src/hop_sim python benchmarks/bench_terrain.py

- build: generating the 1-2 cm terrain (17,778 rocks) with its index (target <= 3 s);
- contact: one contact evaluation, for the rover settled at rest (target <= 200 us): as the
  integrator does it (``terrain.wrench``, one compiled call: place the hull, find the rocks
  it may overlap, the elements with them and the ground, the forces of eqs. 8-14), and as
  the nodes and the settling do it, with the elements returned
  (``HopSimulation.contact_state``); and one gap evaluation;
- the same on a terrain of 10x the area at the same rock density (target <= 1.5x): at the
  settled pose, and over 40 poses pressed 0.2 mm into the rocks at random spots, which
  compares the two terrains over the same distribution of contacts;
- one take-off of the paper's setup on each preset, started from the rover settled at
  (0.1, -0.2) m, yaw 0.3 rad (target <= 0.5 s).
"""

from __future__ import annotations

import math
import time
import timeit

import numpy as np

from hop_sim import config, scenario
from hop_sim.model.attitude import quat_from_rotvec
from hop_sim.model.geometry import polyhedron_contact_elements
from hop_sim.model.rockfield import PRESETS
from hop_sim.sim.dynamics import STATE_SIZE
from hop_sim.sim.placement import settled_state

REPEATS = 300
SPOT = (0.1, -0.2, 0.3)
SETTLE_LIMIT_S = 3000.0
TAKEOFF_LIMIT_S = 60.0


def median_us(fn, repeats: int = REPEATS) -> float:
    return float(np.median(timeit.repeat(fn, number=1, repeat=repeats))) * 1e6


def build(*overrides: str) -> tuple[scenario.Scenario, float]:
    start = time.perf_counter()
    sc = scenario.build(config.load(overrides=list(overrides)))
    return sc, time.perf_counter() - start


def pressed_poses(sim, rng, count: int, depth_m: float = 2e-4):
    """The level rover at random spots and yaws, lowered to first contact, pressed ``depth_m``."""
    half = 0.5 * sim.terrain.spec.size_m - sim.hull_radius_m
    for _ in range(count):
        x, y = rng.uniform(-half, half, 2)
        state = np.zeros(STATE_SIZE)
        state[6:10] = quat_from_rotvec([0.0, 0.0, rng.uniform(0.0, 2.0 * math.pi)])
        state[0:3] = (x, y, sim.terrain.top_height_near(x, y, sim.hull_radius_m) + 0.1)
        for _ in range(200):
            gap = sim.gap(state)
            if gap <= 1e-9:
                break
            state[2] -= gap
        state[2] -= depth_m
        yield state


def contact_case(sc: scenario.Scenario) -> dict:
    sim = sc.simulation
    rest = settled_state(sc.simulation, *SPOT)
    elements = sim.contact_state(rest)[0]
    rocks = sorted({int(k) for k in elements.body_id if k >= 0})
    hull = sim.placed_hull(rest)
    geometry = sum(median_us(lambda k=k: polyhedron_contact_elements(hull, sim.terrain.rock(k), k)) for k in rocks)
    poses = list(pressed_poses(sim, np.random.default_rng(1), 40))
    return {
        "wrench_us": median_us(lambda: sim.terrain.wrench(sim.hull, rest, sim.contact)),
        "pressed_wrench_us": float(np.median([median_us(lambda s=s: sim.terrain.wrench(sim.hull, s, sim.contact), 30)
                                              for s in poses])),
        "contact_us": median_us(lambda: sim.contact_state(rest)),
        "gap_us": median_us(lambda: sim.gap(rest)),
        "rocks_touched": len(rocks),
        "geometry_us": geometry,
        "pressed_us": float(np.median([median_us(lambda s=s: sim.contact_state(s), 30) for s in poses])),
    }


def main() -> None:
    rows: list[tuple[str, str, str]] = []
    times = [build("terrain.preset=rocks_1_2cm")[1] for _ in range(3)]
    sc, _ = build("terrain.preset=rocks_1_2cm")
    rows.append(("build 1-2 cm terrain (17,778 rocks)", f"{np.median(times):.2f} s", "<= 3 s"))
    small = contact_case(sc)
    rows += [
        ("contact evaluation at rest, 1-2 cm (terrain.wrench)", f"{small['wrench_us']:.0f} us", "<= 200 us"),
        ("  with the elements (contact_state)", f"{small['contact_us']:.0f} us", ""),
        (f"  its {small['rocks_touched']} rock pairs one by one (polyhedron_contact_elements)", f"{small['geometry_us']:.0f} us", ""),
        ("gap evaluation at rest, 1-2 cm", f"{small['gap_us']:.0f} us", ""),
        ("contact, 40 pressed poses, 1-2 cm (terrain.wrench)", f"{small['pressed_wrench_us']:.0f} us", ""),
        ("  with the elements (contact_state)", f"{small['pressed_us']:.0f} us", ""),
    ]
    big, big_build = build("terrain.preset=rocks_1_2cm", f"terrain.size_m={2.0 * math.sqrt(10.0)}")
    rows.append((f"build 10x area ({big.simulation.terrain.rock_count:,} rocks)", f"{big_build:.2f} s", ""))
    large = contact_case(big)
    rows += [
        ("contact evaluation at rest, 10x area (terrain.wrench)", f"{large['wrench_us']:.0f} us "
         f"({large['wrench_us'] / small['wrench_us']:.2f}x)", "<= 1.5x"),
        ("  with the elements (contact_state)", f"{large['contact_us']:.0f} us "
         f"({large['contact_us'] / small['contact_us']:.2f}x)", ""),
        (f"  its {large['rocks_touched']} rock pairs one by one (polyhedron_contact_elements)", f"{large['geometry_us']:.0f} us", ""),
        ("gap evaluation at rest, 10x area", f"{large['gap_us']:.0f} us ({large['gap_us'] / small['gap_us']:.2f}x)", ""),
        ("contact, 40 pressed poses, 10x area (terrain.wrench)", f"{large['pressed_wrench_us']:.0f} us "
         f"({large['pressed_wrench_us'] / small['pressed_wrench_us']:.2f}x)", "<= 1.5x"),
        ("  with the elements (contact_state)", f"{large['pressed_us']:.0f} us "
         f"({large['pressed_us'] / small['pressed_us']:.2f}x)", ""),
    ]
    takeoffs = []
    for preset in PRESETS:
        # A rover that rolls instead of hopping is given up after a minute of simulated time.
        sc, _ = build(f"terrain.preset={preset}", f"hop.max_time_s={TAKEOFF_LIMIT_S}")
        start = time.perf_counter()
        rest = settled_state(sc.simulation, *SPOT, max_time_s=SETTLE_LIMIT_S)
        settle_s = time.perf_counter() - start
        print(f"  {preset}: settled in {settle_s:.1f} s", flush=True)
        start = time.perf_counter()
        result = sc.simulation.run(rest, sc.brake, follow="takeoff")
        run_s = time.perf_counter() - start
        takeoffs.append(run_s)
        what = (f"v_h {result.takeoff.v_h_m_s:.4f} m/s, theta_h {math.degrees(result.takeoff.theta_h_rad):.1f} deg"
                if result.takeoff else f"failed: {result.error}")
        rows.append((f"take-off on {preset} ({what}; settling {settle_s:.2f} s)",
                     f"{run_s:.2f} s, {result.rhs_evaluations} rhs", "<= 0.5 s"))
        print(f"  {preset}: take-off in {run_s:.2f} s", flush=True)
    rows.append(("take-off, median over the presets", f"{np.median(takeoffs):.2f} s", "<= 0.5 s"))
    width = max(len(r[0]) for r in rows)
    print(f"\n{'case':{width}s}  {'measured':>26s}  target")
    for name, value, target in rows:
        print(f"{name:{width}s}  {value:>26s}  {target}")


if __name__ == "__main__":
    main()
