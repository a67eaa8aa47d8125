"""Paper take-off on flat ground: wall time per take-off and right-hand-side evaluations.

    python benchmarks/bench_takeoff.py [--runs N] [--set key=value ...]

Prints the median, min and max wall time of N take-offs (integration from brake start to the
confirmed take-off, as `hop takeoff` runs it), the right-hand-side evaluations per take-off and
the cost of one evaluation. Target (issue 3): at most 0.1 s per take-off on 2 cores.
"""

import argparse
import statistics
import time

from hop_sim import config, scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    built = scenario.build(config.load(None, args.set))
    built.run("takeoff")  # warm-up: imports, caches
    walls, evals = [], []
    for _ in range(args.runs):
        start = time.perf_counter()
        result = built.run("takeoff")
        walls.append(time.perf_counter() - start)
        evals.append(result.rhs_evaluations)
        assert result.ok, result.error
    median = statistics.median(walls)
    print(f"take-off on {built.config['terrain.preset']} (mu = {built.config['contact.friction_mu']}), "
          f"{args.runs} runs, method {built.config['integrator.method']}, rtol {built.config['integrator.rtol']:g}")
    print(f"  wall per take-off   median {median * 1e3:7.1f} ms   min {min(walls) * 1e3:7.1f} ms   "
          f"max {max(walls) * 1e3:7.1f} ms")
    print(f"  rhs evaluations     {statistics.median(evals):7.0f} per take-off   "
          f"{median / statistics.median(evals) * 1e6:5.1f} us per evaluation (all included)")
    print(f"  v_h = {result.takeoff.v_h_m_s:.6f} m/s, theta_h = {result.takeoff.theta_h_rad * 57.29577951:.3f} deg, "
          f"t = {result.takeoff.time_s:.5f} s, micro-contacts = {result.takeoff.micro_contacts}")


if __name__ == "__main__":
    main()
