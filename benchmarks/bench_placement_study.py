"""Placing the rover at rest at the paper study's starts (``placement.settled_state``), per start.

Run from the repository root:

    PYTHONPATH=src/hop_sim python benchmarks/bench_placement_study.py [--every 6] [--repeat 3]

The study's runs (``config/studies/paper.yaml``) that differ in their start (runs that differ
only in the brake share one placement, as ``study.tasks`` caches them), every ``--every``-th of
them, placed first on terrains just built (each rock is built when a placement first touches
it, as in a study's workers), then ``--repeat`` times on the same terrains (rocks built): wall
and process CPU time per start, the best and the median. The terrains are built, and the
kernels compiled, before the clock starts.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from hop_sim.sim.placement import settled_state
from hop_sim.study import tasks
from hop_sim.study.spec import load_study


def _starts(every: int) -> list:
    runs = load_study("config/studies/paper.yaml").runs
    by_start = {json.dumps({k: v for k, v in run.config.items() if not k.startswith("brake.")}, sort_keys=True): run
                for run in runs}
    return list(by_start.values())[::every]


def _placements(runs: list) -> list:
    """The (simulation, x, y, yaw, rest) of ``runs`` on terrains built afresh."""
    for cache in (tasks._TERRAINS, tasks._SCENARIOS, tasks._SETTLED):
        cache.clear()
    jobs = []
    for run in runs:
        built = tasks._scenario(run.config)
        cfg = built.config
        jobs.append((built.simulation, cfg["start.x_m"], cfg["start.y_m"], cfg["start.yaw_rad"], cfg["start.rest"]))
    return jobs


def _timed(jobs: list) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    for sim, x, y, yaw, rest in jobs:
        settled_state(sim, x, y, yaw, rest=rest)
    return (time.perf_counter() - wall) / len(jobs), (time.process_time() - cpu) / len(jobs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--every", type=int, default=6)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    runs = _starts(args.every)
    _timed(_placements(runs[:4]))  # compile
    jobs = _placements(runs)
    fresh = _timed(jobs)
    again = np.array([_timed(jobs) for _ in range(args.repeat)])
    print(f"{len(runs)} starts; ms per start, wall / CPU")
    print(f"  rocks built on first touch: {fresh[0] * 1e3:6.2f} / {fresh[1] * 1e3:6.2f}")
    print(f"  rocks built (best, median): {again[:, 0].min() * 1e3:6.2f} / {again[:, 1].min() * 1e3:6.2f}, "
          f"{np.median(again[:, 0]) * 1e3:6.2f} / {np.median(again[:, 1]) * 1e3:6.2f}")


if __name__ == "__main__":
    main()
