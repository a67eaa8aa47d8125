"""Whole hop, paper setup to rest: wall time and right-hand-side evaluations with the flight
in closed form (``flight.py``) and integrated like the contact.

    python benchmarks/bench_hop.py [--runs N] [--set key=value ...]

Runs the hop of ``hop takeoff --full`` N times with the closed-form flight and once with the
integrated one, and prints one row per path: median wall and CPU time (CPU time is the
figure to compare on a shared machine), rhs evaluations, bounces,
first-touchdown and rest distances and times. The integrated flight needs more than the
default 500,000 rhs evaluations (``integrator.max_rhs_evaluations``) to reach rest, so both
paths run with a budget of 5,000,000; the closed-form path uses a few percent of the default.
"""

import argparse
import dataclasses
import statistics
import time

from hop_sim import config, scenario
from hop_sim.sim.hop import HopSimulation

BUDGET = 5_000_000


def _hop(built: scenario.Scenario, analytic: bool):
    s = built.simulation
    sim = HopSimulation(s.model, s.contact, s.terrain, s.gravity,
                        dataclasses.replace(s.integrator, analytic_flight=analytic), s.hop)
    start, cpu = time.perf_counter(), time.process_time()
    result = sim.run(built.start_state(), built.brake, follow="rest")
    return time.perf_counter() - start, time.process_time() - cpu, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="closed-form runs (median); the integrated one runs once")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    built = scenario.build(config.load(None, [f"integrator.max_rhs_evaluations={BUDGET}", *args.set]))
    built.run("takeoff")  # warm-up: imports, caches

    rows = []
    for name, analytic, runs in (("closed form", True, args.runs), ("integrated", False, 1)):
        timed = [_hop(built, analytic) for _ in range(runs)]
        result = timed[-1][2]
        assert result.ok, result.error
        rows.append((name, statistics.median(w for w, _, _ in timed), statistics.median(c for _, c, _ in timed), result))

    print(f"whole hop on {built.config['terrain.preset']} (mu = {built.config['contact.friction_mu']}), "
          f"method {built.config['integrator.method']}, rtol {built.config['integrator.rtol']:g}; "
          f"closed form: median of {args.runs}")
    header = (f"{'flight':12s} {'wall s':>7s} {'cpu s':>7s} {'rhs evals':>10s} {'us/eval':>8s} {'samples':>8s} {'bounces':>7s} "
              f"{'touchdown s':>12s} {'touchdown m':>12s} {'rest s':>9s} {'rest m':>8s}")
    print(header)
    print("-" * len(header))
    for name, wall, cpu, r in rows:
        print(f"{name:12s} {wall:7.2f} {cpu:7.2f} {r.rhs_evaluations:10d} {wall / r.rhs_evaluations * 1e6:8.1f} {len(r.t):8d} "
              f"{r.bounces:7d} {r.touchdown.time_s:12.6f} {r.touchdown.distance_m:12.8f} "
              f"{r.settled.time_s:9.2f} {r.settled.distance_m:8.4f}")
    (_, fast, fast_cpu, exact), (_, slow, slow_cpu, stepped) = rows
    print(f"speed-up {slow / fast:.1f}x wall, {slow_cpu / fast_cpu:.1f}x cpu; first touchdown differs by "
          f"{abs(exact.touchdown.time_s - stepped.touchdown.time_s):.2g} s and "
          f"{abs(exact.touchdown.distance_m - stepped.touchdown.distance_m):.2g} m (the bounces after it "
          f"are chaotic: rest positions differ)")


if __name__ == "__main__":
    main()
