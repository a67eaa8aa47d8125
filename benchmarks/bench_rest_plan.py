"""A rest-aimed plan (``/plan_hop`` with ``method: model``, ``aim: rest``): wall time with the
rest ensemble's hops on one process and on a ``control.pool.MemberPool`` of one worker per core,
as the controller node runs them.

Run from the repository root, in the project's shell:

    python benchmarks/bench_rest_plan.py                          # flat ground and 11-12 cm rocks, 2 m
    python benchmarks/bench_rest_plan.py --preset rocks_5_6cm --target 5 --workers 4

Each terrain: the rover settled at the origin, the trial hop there, then ``strategy.plan_rest``
to the target with 12 members (the node's default ``RestUncertainty``), once with the members
run here one after the other, then twice on a pool: the first plan starts its workers, as a
controller's first rest-aimed plan does, the second finds them running. Printed: the wall
times, the speed-up, and whether the plans are the same (beta and every member's rest, to the
bit).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from hop_sim import config, scenario
from hop_sim.control import strategy
from hop_sim.control.pool import MemberPool
from hop_sim.control.settings import Settings


def measure(preset: str = "flat", target_m: float = 2.0, workers: int | None = None) -> dict:
    overrides = [] if preset == "flat" else [f"terrain.preset={preset}", "contact.friction_mu=0.75"]
    built = scenario.build(config.load(None, overrides))
    sim, state, settings = built.simulation, built.start_state(), Settings()
    uncertainty = strategy.RestUncertainty()
    pair, sign, _ = strategy.direction(0.0, state)
    calibration, _ = strategy.trial(sim, state, pair, sign, settings)
    touchdown = strategy.model_predictor(sim, state, pair, sign, settings, calibration)
    workers = workers or len(os.sched_getaffinity(0))
    pool = MemberPool(built.config, workers)
    plans, walls = [], []
    try:
        for used in (None, pool, pool):   # here; on the pool as the first plan starts it; once it runs
            started = time.perf_counter()
            rest_of = strategy.rest_predictor(sim, state, pair, sign, settings, calibration, uncertainty, pool=used)
            plans.append(strategy.plan_rest(target_m, calibration, touchdown, rest_of, settings))
            walls.append(time.perf_counter() - started)
    finally:
        pool.close()
    return {"preset": preset, "target_m": target_m, "workers": workers, "serial_s": walls[0],
            "first_pool_s": walls[1], "pool_s": walls[2], "speed_up": walls[0] / walls[2],
            "same": plans[0] == plans[1] == plans[2], "median_rest_m": plans[0][1].median_m,
            "beta": plans[0][0].beta_rad_s2}


def quick() -> list[dict]:
    """The figures ``benchmarks/run_all.py`` lists: flat ground and 11-12 cm rocks, 2 m."""
    from run_all import figure

    rows = []
    for preset in ("flat", "rocks_11_12cm"):
        m = measure(preset)
        rows += [figure(f"rest-aimed plan, {preset}, one process", m["serial_s"], "s"),
                 figure(f"  on {m['workers']} workers (MemberPool), the first, starting them", m["first_pool_s"], "s"),
                 figure(f"  on {m['workers']} workers, the next", m["pool_s"], "s"),
                 figure("  the same plan", float(m["same"]), "bool", "= 1", m["same"])]
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", nargs="+", default=["flat", "rocks_11_12cm"])
    parser.add_argument("--target", type=float, default=2.0)
    parser.add_argument("--workers", type=int, help="default: one per core")
    args = parser.parse_args()
    for preset in args.preset:
        m = measure(preset, args.target, args.workers)
        print(f"{preset}, {m['target_m']:g} m: one process {m['serial_s']:.2f} s, {m['workers']} workers "
              f"{m['pool_s']:.2f} s (x{m['speed_up']:.2f}; the first plan, starting them, {m['first_pool_s']:.2f} s); "
              f"the same plan: {m['same']} "
              f"(beta {m['beta']:.4g} rad/s^2, median rest {m['median_rest_m']:.3f} m)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
