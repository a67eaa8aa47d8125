"""Every benchmark, quickly, as one table of figures against their goals (``make bench``).

    python benchmarks/run_all.py [--only NAME ...]

Each entry below runs a short version of one benchmark script of this folder (the scripts
themselves run the long versions) and returns figures: name, value, unit, goal, whether it is
met. The table ends with how many goals are met; the exit code is 0 whatever the figures (a
benchmark measures, it does not gate), 1 if an entry failed to run. Wall times are this
machine's, with whatever else it is running.

Entries: ``takeoff`` (bench_takeoff.py), ``placement`` (bench_settle.py), ``contact``
(bench_terrain.py), ``study`` (``hop study`` on the paper's study whole, start to exit, about 30 s, and
the floor its rows imply), ``mujoco`` (bench_mujoco.py; needs ``benchmarks/requirements.txt``),
``cluster`` (bench_cluster.py), ``ensemble`` (bench_ensemble.py: 32 perturbed take-offs on the
11-12 cm rocks, the pool's start included), ``rest_plan`` (bench_rest_plan.py: a rest-aimed plan
in one process and on the controller's worker pool). Not here, because no short version says anything: the soak
(soak_plan_hop.py), the live node (bench_live_node.py), the whole hop (bench_hop.py) and the
rotating bodies (bench_rotating.py).
"""

from __future__ import annotations

import argparse
import importlib
import math
import pathlib
import shutil
import statistics
import sys
import tempfile
import time
import traceback

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))


def figure(name: str, value: float, unit: str, goal: str = "", met: bool | None = None) -> dict:
    return {"name": name, "value": value, "unit": unit, "goal": goal, "met": met}


def takeoff() -> list[dict]:
    """Median wall time of the paper's take-off on flat ground (10 runs) and on 11-12 cm rocks
    at the origin (5 runs), as ``hop takeoff`` runs it."""
    from hop_sim import config, scenario

    out = []
    for preset, runs, goal in (("flat", 10, 0.1), ("rocks_11_12cm", 5, None)):
        built = scenario.build(config.load(None, [f"terrain.preset={preset}"]))
        start = built.start_state()
        built.simulation.run(start, built.brake, follow="takeoff")
        walls, evals = [], []
        for _ in range(runs):
            t0 = time.perf_counter()
            result = built.simulation.run(start, built.brake, follow="takeoff")
            walls.append(time.perf_counter() - t0)
            evals.append(result.rhs_evaluations)
        wall = statistics.median(walls)
        out.append(figure(f"take-off, {preset}", wall * 1e3, "ms", "" if goal is None else f"<= {goal * 1e3:g}",
                          None if goal is None else wall <= goal))
        out.append(figure(f"  wall time per rhs evaluation, {preset}", wall / statistics.median(evals) * 1e6, "us"))
    return out


def placement() -> list[dict]:
    """Placing the rover at rest (``start.rest = coulomb``) at 8 seeded random spots on each rock
    preset: median wall time, and how many spots needed the dynamic settle."""
    from hop_sim import config, scenario
    from hop_sim.model.rockfield import PRESETS
    from hop_sim.sim.placement import settled_state

    times, dynamic, spots = [], 0, 0
    for preset in PRESETS:
        if preset == "flat":
            continue
        sim = scenario.build(config.load(overrides=[f"terrain.preset={preset}"])).simulation
        settle = sim.settle
        called = []
        sim.settle = lambda *a, **k: called.append(1) or settle(*a, **k)
        for x, y, yaw in np.random.default_rng(3).uniform([-0.8, -0.8, 0.0], [0.8, 0.8, 2.0 * math.pi], (8, 3)):
            called.clear()
            t0 = time.perf_counter()
            settled_state(sim, x, y, yaw)
            times.append(time.perf_counter() - t0)
            dynamic += bool(called)
            spots += 1
    return [figure("placement at rest on rocks, median", statistics.median(times) * 1e3, "ms", "<= 100"
                   , statistics.median(times) <= 0.1),
            figure("placement, slowest", max(times) * 1e3, "ms"),
            figure(f"placements that integrated (of {spots})", dynamic, "")]


def contact() -> list[dict]:
    """Building the 1-2 cm terrain and one contact evaluation of the rover at rest on it."""
    import bench_terrain

    built, build_s = bench_terrain.build("terrain.preset=rocks_1_2cm")
    case = bench_terrain.contact_case(built)
    return [figure("build 1-2 cm terrain (17,778 rocks)", build_s, "s", "<= 3", build_s <= 3.0),
            figure("contact evaluation at rest, 1-2 cm", case["wrench_us"], "us", "<= 200", case["wrench_us"] <= 200.0),
            figure("gap evaluation at rest, 1-2 cm", case["gap_us"], "us")]


def study() -> list[dict]:
    """``paper.yaml`` whole, as ``make study`` runs it: ``hop study`` as a command (a fresh
    process, its imports, the local cluster, the runs, figures and report), timed from start to
    exit; and the floor its rows imply: the runs' own work (rhs evaluations times the cost of
    one, plus placement) spread over the workers, with no integrator, scheduler or analysis
    overhead."""
    import subprocess

    from hop_sim.study.runner import default_workers
    from hop_sim.study.store import ResultStore

    out = pathlib.Path(tempfile.mkdtemp(prefix="bench_all_study_"))
    try:
        started = time.perf_counter()
        proc = subprocess.run(["hop", "study", str(ROOT / "config" / "studies" / "paper.yaml"), "--out", str(out / "o"),
                               "--json"], capture_output=True, text=True, timeout=1800)
        wall = time.perf_counter() - started
        if proc.returncode != 0:
            raise RuntimeError(f"hop study failed: {proc.stderr.strip().splitlines()[-1:]}")
        with ResultStore(out / "o" / "results.sqlite") as db:
            rows = db.rows()
    finally:
        shutil.rmtree(out, ignore_errors=True)
    per_eval = _rhs_cost_us()
    floor = sum(r["rhs_evaluations"] * per_eval[r["terrain"]] * 1e-6 + r["settle_wall_time_s"]
                for r in rows if r.get("rhs_evaluations")) / default_workers()
    return [figure(f"paper study, {len(rows)} take-offs: hop study, start to exit", wall, "s", "<= 30", wall <= 30.0),
            figure("  its floor: (rhs x cost + placement) / workers", floor, "s"),
            figure("  runs' mean wall time, seen by the workers", statistics.fmean(r["wall_time_s"] for r in rows) * 1e3,
                   "ms"),
            figure("  of which placement", statistics.fmean(r["settle_wall_time_s"] for r in rows) * 1e3, "ms"),
            figure("  mean rhs evaluations per take-off", statistics.fmean(r["rhs_evaluations"] for r in rows
                                                                           if r.get("rhs_evaluations")), "")]


def _rhs_cost_us() -> dict[str, float]:
    """Median cost of one evaluation of the equations of motion with the contact wrench, as
    the compiled steps make it (``rhs.contact_derivative`` called from compiled code, no
    Python around it), with the rover at rest at the origin of each preset (us)."""
    import numba as nb

    from hop_sim import config, scenario
    from hop_sim.model.rockfield import PRESETS
    from hop_sim.sim import rhs

    @nb.njit(cache=False)
    def repeated(n, t, y, dynamics, wrench):
        total = 0.0
        for _ in range(n):
            total += rhs.contact_derivative(t, y, dynamics, wrench)[3]
        return total

    cost = {}
    for preset in PRESETS:
        built = scenario.build(config.load(overrides=[f"terrain.preset={preset}", "contact.friction_mu=0.75"]))
        y = built.start_state()
        sim = built.simulation
        fun = rhs.right_hand_side(sim.model, sim.gravity, sim.terrain, sim.contact, sim.hull, built.brake.phase(0.01),
                                  rhs.Evaluations(), 10**9, 0.01)
        fun(0.01, y)                                # builds the rocks under the rover
        repeated(1, 0.01, y, fun.compiled, fun.wrench[0])
        times = []
        for _ in range(20):
            t0 = time.perf_counter()
            repeated(50, 0.01, y, fun.compiled, fun.wrench[0])
            times.append((time.perf_counter() - t0) / 50)
        cost[preset] = statistics.median(times) * 1e6
    return cost


def mujoco() -> list[dict]:
    return importlib.import_module("bench_mujoco").quick()


def cluster() -> list[dict]:
    return importlib.import_module("bench_cluster").quick()


def ensemble() -> list[dict]:
    return importlib.import_module("bench_ensemble").quick()


def rest_plan() -> list[dict]:
    return importlib.import_module("bench_rest_plan").quick()


ENTRIES = {"takeoff": takeoff, "placement": placement, "contact": contact, "study": study, "mujoco": mujoco,
           "cluster": cluster, "ensemble": ensemble, "rest_plan": rest_plan}


def _value(v: float) -> str:
    if isinstance(v, int) or float(v).is_integer():
        return f"{int(v):,}"
    return f"{v:.3g}" if abs(v) < 100 else f"{v:,.0f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=list(ENTRIES), help="run these entries only")
    args = parser.parse_args()
    rows, failed = [], []
    for name in args.only or list(ENTRIES):
        t0 = time.perf_counter()
        print(f"[{name}] ...", file=sys.stderr, flush=True)
        try:
            got = ENTRIES[name]()
        except SystemExit as exc:  # a benchmark that cannot run here says why in one line
            failed.append(name)
            rows.append((name, figure(f"not run: {exc}", math.nan, "")))
            continue
        except Exception as exc:  # noqa: BLE001 - one failing benchmark does not hide the others
            traceback.print_exc()
            failed.append(name)
            rows.append((name, figure(f"failed: {type(exc).__name__}: {exc}".splitlines()[0], math.nan, "")))
            continue
        rows += [(name, f) for f in got]
        print(f"[{name}] {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    width = max(len(f["name"]) for _, f in rows)
    print(f"{'benchmark':10s} {'figure':{width}s} {'value':>10s} {'unit':6s} {'goal':10s} met")
    for entry, f in rows:
        met = {True: "yes", False: "NO", None: ""}[f["met"]]
        value = "" if isinstance(f["value"], float) and math.isnan(f["value"]) else _value(f["value"])
        print(f"{entry:10s} {f['name']:{width}s} {value:>10s} {f['unit']:6s} {f['goal']:10s} {met}")
    goals = [f for _, f in rows if f["met"] is not None]
    print(f"\n{sum(f['met'] for f in goals)} of {len(goals)} goals met"
          + (f"; not run or failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
