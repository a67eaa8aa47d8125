"""Take-offs of the paper study on the rock fields: wall time per take-off and what it is spent on.

Run from the repository root, in the project's shell:

    python benchmarks/bench_takeoff_rocks.py                 # 10 spots of each preset and flat ground
    python benchmarks/bench_takeoff_rocks.py --runs 4 --presets rocks_5_6cm,rocks_1_2cm

For each preset: the first ``--runs`` random positions of ``config/studies/paper.yaml``'s
``monte_carlo`` part (mu = 0.75), each settled at rest first (not timed, as a study worker
caches it), then its take-off (``follow = takeoff``) timed ``--repeat`` times, the fastest
kept. Printed per preset: the median and mean wall time per take-off, the right-hand-side
evaluations per take-off, and the cost of one evaluation of the integrator's right-hand side
(``rhs.right_hand_side``: one compiled call) and of the gap's sign test at a step's end
(``HopSimulation.gap_sign``), each timed over the states of the preset's first take-off.
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import time

import numpy as np

from hop_sim import config, scenario
from hop_sim.sim import rhs
from hop_sim.study import tasks
from hop_sim.study.spec import load_study

ROOT = pathlib.Path(__file__).resolve().parents[1]
PRESETS = ("rocks_1_2cm", "rocks_3_4cm", "rocks_5_6cm", "rocks_7_8cm", "rocks_9_10cm", "rocks_11_12cm", "flat")


def _takeoffs(preset: str, runs: int):
    """``(simulation, start, brake)`` of the preset's first ``runs`` spots (flat: the paper's start)."""
    if preset == "flat":
        built = scenario.build(config.load(None, ["contact.friction_mu=0.75"]))
        return [(built.simulation, built.start_state(), built.brake)]
    study = load_study(str(ROOT / "config" / "studies" / "paper.yaml"))
    chosen = [r for r in study.runs if r.part == "monte_carlo" and r.config["terrain.preset"] == preset][:runs]
    out = []
    for run in chosen:
        built = tasks._scenario(run.config)
        out.append((built.simulation, tasks._start(built), built.brake))
    return out


def _per_call_us(fn, args_list, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        for args in args_list:
            fn(*args)
        best = min(best, time.perf_counter() - start)
    return best / len(args_list) * 1e6


def _evaluation_costs(sim, start, brake) -> tuple[float, float]:
    """Microseconds per right-hand-side evaluation and per gap sign, over one take-off's states."""
    result = sim.run(start, brake, follow="takeoff")
    states = [y for y in result.y.T if sim.gap(y) < 0.0] or list(result.y.T)
    fun = rhs.right_hand_side(sim.model, sim.gravity, sim.terrain, sim.contact, sim.hull, brake.phase(0.1),
                              rhs.Evaluations(), 10**9, 0.1)
    return (_per_call_us(fun, [(0.1, y) for y in states]),
            _per_call_us(sim.gap_sign, [(y,) for y in states]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--presets", default=",".join(PRESETS))
    args = parser.parse_args()
    print(f"{'preset':14s} {'runs':>4s} {'median ms':>10s} {'mean ms':>8s} {'rhs evals':>9s} "
          f"{'us/eval':>8s} {'us/gap sign':>11s}")
    for preset in args.presets.split(","):
        cases = _takeoffs(preset, args.runs)
        walls, evaluations = [], []
        for sim, start, brake in cases:
            sim.run(start, brake, follow="takeoff")  # warm-up: rocks built, kernels loaded
            best = np.inf
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                result = sim.run(start, brake, follow="takeoff")
                best = min(best, time.perf_counter() - t0)
            assert result.ok, result.error
            walls.append(best)
            evaluations.append(result.rhs_evaluations)
        per_eval, per_gap = _evaluation_costs(*cases[0])
        print(f"{preset:14s} {len(cases):4d} {statistics.median(walls) * 1e3:10.1f} "
              f"{statistics.mean(walls) * 1e3:8.1f} {statistics.median(evaluations):9.0f} {per_eval:8.1f} "
              f"{per_gap:11.1f}")


if __name__ == "__main__":
    main()
