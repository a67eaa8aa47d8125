"""An ensemble take-off (``hop_sim.study.ensemble``, issue 18): wall time of 32 members on the
11-12 cm rocks at mu = 0.75, the pool's start included.

Run from the repository root, in the project's shell:

    python benchmarks/bench_ensemble.py                       # 32 members, one worker per core
    python benchmarks/bench_ensemble.py --members 64 --preset rocks_5_6cm --workers 1

Printed: the wall time of ``run_ensemble`` in this process (its first call: the fork server
started and the workers' compiled kernels loaded from numba's cache; the central take-off
run here while they start), the same run on this process alone, warm by then (kernels loaded,
rock field built: what the pool's start costs against), the wall time of
``hop takeoff --ensemble N`` as a user runs it (a fresh interpreter, its imports included),
and the band. Goal (issue 18): 32 members on a rock preset in <= 5 s on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import shutil
import subprocess
import sys
import time

from hop_sim import config
from hop_sim.study.ensemble import run_ensemble

ROOT = pathlib.Path(__file__).resolve().parents[1]
GOAL_S = 5.0


def measure(members: int = 32, preset: str = "rocks_11_12cm", mu: float = 0.75, workers: int | None = None,
            serial: bool = True) -> dict:
    """Wall times (s) of the ensemble in this process on ``workers`` (default one per core),
    on one process, and through ``hop takeoff``; the band's relative widths."""
    overrides = [f"terrain.preset={preset}", f"contact.friction_mu={mu}"]
    cfg = config.load(ROOT / "config" / "takeoff.yaml", overrides)
    workers = workers or len(os.sched_getaffinity(0))
    t0 = time.perf_counter()
    result = run_ensemble(cfg, members, seed=0, workers=workers)
    out = {"members": members, "preset": preset, "mu": mu, "workers": workers,
           "pool_s": time.perf_counter() - t0, "took_off": len(result.took_off)}
    if serial:
        t0 = time.perf_counter()
        again = run_ensemble(cfg, members, seed=0, workers=1)
        out["serial_s"] = time.perf_counter() - t0
        out["same_as_pool"] = [m.takeoff for m in again.members] == [m.takeoff for m in result.members]
    hop = shutil.which("hop")
    cli = [*([hop] if hop else [sys.executable, "-m", "hop_sim.cli"]), "takeoff", "--ensemble", str(members), "--json",
           *(a for kv in overrides for a in ("--set", kv))]
    t0 = time.perf_counter()
    shown = json.loads(subprocess.run(cli, check=True, capture_output=True, text=True).stdout)
    out["cli_s"] = time.perf_counter() - t0
    central = result.central.takeoff
    for name, label in (("v_h_m_s", "v_h"), ("time_s", "t")):
        band, c = result.bands[name], getattr(central, name)
        out[f"{label}_band_pct"] = [100 * (band.low / c - 1), 100 * (band.high / c - 1)]
    theta = result.bands["theta_h_rad"]
    out["theta_h_band_deg"] = [math.degrees(theta.low - central.theta_h_rad),
                               math.degrees(theta.high - central.theta_h_rad)]
    out["cli_same_band"] = shown["ensemble"]["band"]["v_h_m_s"]["q05"] == result.bands["v_h_m_s"].low
    return out


def quick() -> list[dict]:
    """The goal's figure and the others, as ``benchmarks/run_all.py`` lists them."""
    from run_all import figure

    m = measure()
    return [figure(f"ensemble of {m['members']}, {m['preset']}, mu {m['mu']:g}, {m['workers']} workers",
                   m["pool_s"], "s", f"<= {GOAL_S:g}", m["pool_s"] <= GOAL_S),
            figure("  the same on this process alone, warm", m["serial_s"], "s"),
            figure("  hop takeoff --ensemble, imports included", m["cli_s"], "s"),
            figure("  v_h 5-95 % band, width", m["v_h_band_pct"][1] - m["v_h_band_pct"][0], "%")]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=32)
    parser.add_argument("--preset", default="rocks_11_12cm")
    parser.add_argument("--mu", type=float, default=0.75)
    parser.add_argument("--workers", type=int, help="default: one per core")
    args = parser.parse_args()
    m = measure(args.members, args.preset, args.mu, args.workers)
    print(f"ensemble of {m['members']} on {m['preset']} (mu = {m['mu']:g}), {m['took_off']} took off")
    print(f"  run_ensemble on {m['workers']} workers, pool start included: {m['pool_s']:.2f} s "
          f"(goal <= {GOAL_S:g} s: {'met' if m['pool_s'] <= GOAL_S else 'NOT met'})")
    print(f"  on this process alone, warm (kernels loaded, terrain built): {m['serial_s']:.2f} s; "
          f"the same take-offs: {m['same_as_pool']}")
    print(f"  hop takeoff --ensemble {m['members']}, a fresh interpreter: {m['cli_s']:.2f} s")
    print(f"  band 5-95 %: v_h {m['v_h_band_pct'][0]:+.2f} % .. {m['v_h_band_pct'][1]:+.2f} %, theta_h "
          f"{m['theta_h_band_deg'][0]:+.3f} .. {m['theta_h_band_deg'][1]:+.3f} deg, t {m['t_band_pct'][0]:+.2f} % .. "
          f"{m['t_band_pct'][1]:+.2f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
