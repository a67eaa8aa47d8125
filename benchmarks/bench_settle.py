"""Placing the rover at rest on each rock preset (``placement.settled_state``), medians, wall time.

Run from the repository root:

    PYTHONPATH=src/hop_sim python benchmarks/bench_settle.py [--spots 20] [--rest coulomb|settle|both]

For each preset, ``--spots`` random (x, y, yaw) (seeded), the time of one placement, and how
many placements the quasi-static path handed to the dynamic settle (``HopSimulation.settle``),
with the rest test ``start.rest`` given (``placement.REST_TESTS``; ``both`` runs each in turn).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from hop_sim import config, scenario
from hop_sim.model.rockfield import PRESETS
from hop_sim.sim.placement import REST_TESTS, settled_state


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spots", type=int, default=20)
    parser.add_argument("--rest", choices=[*REST_TESTS, "both"], default="coulomb")
    args = parser.parse_args()
    for rest in REST_TESTS if args.rest == "both" else (args.rest,):
        _placements(rest, args.spots)


def _placements(rest: str, spots: int) -> None:
    print(f"start.rest = {rest}")
    print(f"{'preset':16s} {'median':>9s} {'max':>9s}  dynamic")
    for preset in PRESETS:
        if preset == "flat":
            continue
        sc = scenario.build(config.load(overrides=[f"terrain.preset={preset}"]))
        sim = sc.simulation
        dynamic_runs = 0
        settle = sim.settle

        def counted(*a, **k):
            nonlocal dynamic_runs
            dynamic_runs += 1
            return settle(*a, **k)

        sim.settle = counted
        rng = np.random.default_rng(3)
        times = []
        for x, y, yaw in rng.uniform([-0.8, -0.8, 0.0], [0.8, 0.8, 2.0 * math.pi], (spots, 3)):
            start = time.perf_counter()
            settled_state(sim, x, y, yaw, rest=rest)
            times.append(time.perf_counter() - start)
        print(f"{preset:16s} {np.median(times) * 1e3:7.0f} ms {max(times):7.2f} s  {dynamic_runs}/{spots}",
              flush=True)


if __name__ == "__main__":
    main()
