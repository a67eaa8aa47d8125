"""A study on a Dask cluster started apart from it: take-offs per second on one worker and on
two, each worker's peak memory, and a worker SIGKILLed mid-run that loses and repeats no run.

Run from the repository root, in the project's shell:

    python benchmarks/bench_cluster.py                  # config/studies/scale.yaml: 10,020 take-offs
    python benchmarks/bench_cluster.py --quick          # what benchmarks/run_all.py runs (quick())
    python benchmarks/bench_cluster.py --write-study    # write config/studies/scale.yaml again

It starts ``dask scheduler`` (127.0.0.1, a free port, no dashboard; its address from the
scheduler file) and ``dask worker`` processes (a nanny and one single-thread worker each, on
127.0.0.1) as a user would, each in a session of its own, and runs the study three times into
fresh folders with ``hop_sim.study.runner.run_study(..., scheduler=ADDRESS)``, what
``hop study --scheduler`` runs but the report: on 1 worker; on 2; on 2 of which one (nanny and
worker) is SIGKILLed once a third of the rows are stored. The first two on fresh workers, warmed
up by one flat-ground take-off each (imports and compiled kernels loaded) before the clock
starts; the third on the workers of the second.

Printed: per run, take-offs per second (the runs over the run phase's wall time, the client's
connection and its check of the workers included), how busy the workers were (the rows' wall
times over workers x wall time), each worker's peak resident memory (VmHWM of
``/proc/PID/status``, read before it ends), the rows against the runs (each run once, none
lost) and whether the three runs stored the same numbers (v_h, theta_h); and the time to load
and check the study file (once, apart).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import resource
import signal
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field

from hop_sim.study import runner, tasks
from hop_sim.study.spec import Study, load_study
from hop_sim.study.store import DATABASE

ROOT = pathlib.Path(__file__).resolve().parents[1]
DASK = pathlib.Path(sys.executable).with_name("dask")
SCALE = ROOT / "config" / "studies" / "scale.yaml"
START_S = 60.0
#: The killed run: the worker is SIGKILLed once this fraction of the runs is stored.
KILL_AT = 1 / 3


def study_text(betas: int = 4, mus: int = 50, yaws: int = 50, rocks: int = 20) -> str:
    """The scale study: on flat ground ``betas`` brake rates x ``mus`` friction coefficients x
    ``yaws`` start yaws over the cube's quarter turn; ``rocks`` random starts on 5-6 cm rocks."""
    beta_values = [round(52.36 + 26.18 * i, 2) for i in range(betas)]
    mu_values = [f"{0.15 + 0.02 * i:.2f}" for i in range(mus)]
    points = [f"[0, 0, {round(i * math.pi / (2 * yaws), 4):g}]" for i in range(yaws)]
    n = betas * mus * yaws + rocks
    lines = ["# The cluster benchmark's study (benchmarks/bench_cluster.py; written by its --write-study):",
             f"# {n:,} take-offs. {betas * mus * yaws:,} cheap ones on flat ground (some 20-30 ms each): {betas} brake",
             f"# rates x {mus} friction coefficients x {yaws} start yaws over the cube's quarter turn [0, pi/2);",
             f"# and {rocks} random starts on the 5-6 cm rocks, a rock field each worker builds once.",
             "name: scale", "description: >",
             f"  Scale test: take-off against friction at {betas} brake rates and {yaws} start yaws on flat",
             f"  ground, and from {rocks} random starts on the 5-6 cm rock terrain.",
             "config: ../takeoff.yaml", "parts:"]
    mu_rows = (",\n" + " " * 29).join(", ".join(mu_values[i:i + 10]) for i in range(0, mus, 10))
    yaw_rows = (",\n" + " " * 17).join(", ".join(points[i:i + 6]) for i in range(0, yaws, 6))
    for beta in beta_values:
        lines += [f"  - name: beta_{beta:g}".replace(".", "_"), "    analysis: friction", "    terrains: [flat]",
                  f"    set: {{brake.beta_rad_s2: {beta:g}}}", "    grid:",
                  f"      contact.friction_mu: [{mu_rows}]", f"    positions: [{yaw_rows}]"]
    if rocks:
        lines += ["  - name: rocks", "    analysis: positions", "    terrains: [rocks_5_6cm]",
                  f"    positions: {{random: {rocks}, seed: 3}}"]
    return "\n".join(lines) + "\n"


def peak_rss_mb(pid: int) -> float:
    """The peak resident memory of process ``pid`` so far (VmHWM), in MiB."""
    for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise ValueError(f"/proc/{pid}/status: no VmHWM")


class Cluster:
    """``dask scheduler`` and ``dask worker`` processes, each in a session of its own, output to
    files of ``folder``; a ``distributed.Client`` of this process to see the workers."""

    def __init__(self, folder: pathlib.Path) -> None:
        self.folder, self.procs, self.address, self.client, self.started = folder, {}, "", None, 0

    def _start(self, name: str, args: list[str]) -> subprocess.Popen:
        with open(self.folder / f"{name}.log", "w") as log:
            self.procs[name] = subprocess.Popen([str(DASK), *args], stdout=log, stderr=subprocess.STDOUT,
                                                cwd=self.folder, start_new_session=True)
        return self.procs[name]

    def start(self) -> None:
        from distributed import Client

        path = self.folder / "scheduler.json"
        proc = self._start("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                         "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(path)])
        deadline = time.monotonic() + START_S
        while not path.exists() or not path.read_text().strip():
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"dask scheduler did not start; see {self.folder / 'scheduler.log'}")
            time.sleep(0.1)
        self.address = json.loads(path.read_text())["address"]
        self.client = Client(self.address, timeout=START_S)

    def workers(self, n: int, warm_up, fresh: bool = True) -> dict[str, int]:
        """With ``fresh``, end the running workers and start ``n`` new ones, warmed up by
        ``warm_up`` (a list of runs) each; the worker processes' pids by the name of their
        ``dask worker`` process."""
        names = [k for k in self.procs if k != "scheduler"]
        if fresh or len(names) != n:
            for name in names:
                self.stop(name)
            names = [f"worker-{self.started + i}" for i in range(n)]
            self.started += n
            self._start_workers(names, warm_up)
        nannies, pids = self.client.run(os.getppid), self.client.run(os.getpid)
        return {name: next(pids[a] for a, p in nannies.items() if p == self.procs[name].pid) for name in names}

    def _start_workers(self, names: list[str], warm_up) -> None:
        for name in names:
            self._start(name, ["worker", self.address, "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                               "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                               "--local-directory", str(self.folder / name)])
        deadline = time.monotonic() + START_S
        while len(self.client.scheduler_info(n_workers=-1)["workers"]) != len(names):
            if time.monotonic() > deadline:
                raise RuntimeError(f"not {len(names)} workers on {self.address}; see {self.folder}/*.log")
            time.sleep(0.1)
        self.client.run(tasks.execute_task, warm_up)

    def stop(self, name: str) -> None:
        proc = self.procs.pop(name)
        for sig, wait_s in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
            if proc.poll() is None:
                os.killpg(proc.pid, sig)
                try:
                    proc.wait(timeout=wait_s)
                except subprocess.TimeoutExpired:
                    pass

    def kill(self, name: str) -> None:
        """SIGKILL the ``dask worker`` process ``name`` and its worker: a machine lost."""
        os.killpg(self.procs[name].pid, signal.SIGKILL)
        self.procs.pop(name).wait()

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        for name in reversed(list(self.procs)):
            self.stop(name)


@dataclass
class Pass:
    """One run of the study on the cluster and what it measured."""

    label: str
    workers: int
    runs: int
    stored: int = 0
    distinct: int = 0
    ok: int = 0
    lost: int = 0
    wall_s: float = 0.0
    takeoffs_per_s: float = 0.0
    busy: float = 0.0
    peak_rss_mb: dict[str, float] = field(default_factory=dict)
    killed_at: int | None = None
    numbers: dict[str, tuple] = field(default_factory=dict, repr=False)


def _count(db: pathlib.Path) -> int:
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5.0) as con:
            return con.execute("SELECT count(*) FROM runs").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def run_pass(cluster: Cluster, study: Study, workers: int, label: str, kill: bool, progress: bool) -> Pass:
    """Run ``study`` on ``workers`` workers into a fresh folder: fresh workers, or with ``kill``
    those of the pass before, the last of which is SIGKILLed once ``KILL_AT`` of the runs are
    stored."""
    pids = cluster.workers(workers, [study.runs[0]], fresh=not kill)
    result = Pass(label, workers, len(study.runs))
    out = pathlib.Path(tempfile.mkdtemp(prefix=f"bench_cluster_{label}_", dir=cluster.folder))
    victim = list(pids)[-1]

    def kill_when_a_third_is_stored() -> None:
        while _count(out / DATABASE) < KILL_AT * len(study.runs):
            time.sleep(0.05)
        result.peak_rss_mb[victim] = peak_rss_mb(pids[victim])
        result.killed_at = _count(out / DATABASE)
        cluster.kill(victim)

    killer = threading.Thread(target=kill_when_a_third_is_stored, daemon=True) if kill else None
    if killer is not None:
        killer.start()
    outcome = runner.run_study(study, out, scheduler=cluster.address, progress=progress)
    if killer is not None:
        killer.join(timeout=START_S)
    for name, pid in pids.items():
        if name in cluster.procs:
            result.peak_rss_mb[name] = peak_rss_mb(pid)
    with sqlite3.connect(out / DATABASE) as con:
        rows = con.execute("SELECT id, ok, v_h_m_s, theta_h_rad, wall_time_s FROM runs").fetchall()
    result.stored, result.distinct = len(rows), len({r[0] for r in rows})
    result.ok, result.lost = sum(r[1] for r in rows), outcome.lost
    result.wall_s, result.takeoffs_per_s = outcome.wall_time_s, outcome.takeoffs_per_s
    result.busy = sum(r[4] for r in rows) / (workers * outcome.wall_time_s)
    result.numbers = {r[0]: (r[2], r[3]) for r in rows}
    return result


def measure(study: Study, progress: bool = False) -> list[Pass]:
    """The three passes (1 worker, 2 workers, 2 workers with one killed) on one scheduler."""
    with tempfile.TemporaryDirectory(prefix="bench_cluster_") as folder:
        cluster = Cluster(pathlib.Path(folder))
        try:
            cluster.start()
            return [run_pass(cluster, study, 1, "1 worker", False, progress),
                    run_pass(cluster, study, 2, "2 workers", False, progress),
                    run_pass(cluster, study, 2, "2 workers, 1 killed", True, progress)]
        finally:
            cluster.close()


def table(passes: list[Pass]) -> str:
    lines = [f"{'run':<22} {'take-offs':>9} {'stored':>7} {'distinct':>8} {'ok':>6} {'lost':>4} {'wall s':>8} "
             f"{'take-offs/s':>11} {'busy':>5}  peak RSS per worker (MiB)"]
    for p in passes:
        rss = ", ".join(f"{v:.0f}" for v in p.peak_rss_mb.values())
        lines.append(f"{p.label:<22} {p.runs:>9} {p.stored:>7} {p.distinct:>8} {p.ok:>6} {p.lost:>4} {p.wall_s:>8.1f} "
                     f"{p.takeoffs_per_s:>11.1f} {p.busy:>5.0%}  {rss}"
                     + (f"  (killed at {p.killed_at} rows)" if p.killed_at is not None else ""))
    return "\n".join(lines)


def figures(passes: list[Pass]) -> list[dict]:
    """The figures ``benchmarks/run_all.py`` tabulates: name, value, unit, goal, met."""
    one, two, killed = passes
    survived = killed.stored == killed.distinct == killed.runs and killed.lost == 0
    same = one.numbers == two.numbers == killed.numbers
    return [
        {"name": "take-offs/s on 1 worker", "value": one.takeoffs_per_s, "unit": "take-offs/s", "goal": "", "met": None},
        {"name": "take-offs/s on 2 workers", "value": two.takeoffs_per_s, "unit": "take-offs/s", "goal": "", "met": None},
        {"name": "speed-up, 2 workers over 1", "value": two.takeoffs_per_s / one.takeoffs_per_s, "unit": "x",
         "goal": "", "met": None},
        {"name": "peak RSS per worker (largest)", "value": max(v for p in passes for v in p.peak_rss_mb.values()),
         "unit": "MiB", "goal": "", "met": None},
        {"name": "runs stored once, a worker SIGKILLed mid-run", "value": float(killed.distinct),
         "unit": f"of {killed.runs}", "goal": f"= {killed.runs}, none lost", "met": survived},
        {"name": "same v_h, theta_h on 1, 2 and 2-1 workers", "value": float(same), "unit": "bool",
         "goal": "= 1", "met": same},
    ]


def quick_passes() -> list[Pass]:
    """The three passes on a small study (2 x 12 x 12 flat take-offs and 4 on rocks, 292 runs)."""
    with tempfile.TemporaryDirectory(prefix="bench_cluster_study_") as folder:
        path = pathlib.Path(folder) / "scale_quick.yaml"
        path.write_text(study_text(betas=2, mus=12, yaws=12, rocks=4).replace("../takeoff.yaml",
                                                                              str(ROOT / "config" / "takeoff.yaml")))
        study = load_study(path)
    return measure(study)


def quick() -> list[dict]:
    """``figures`` of ``quick_passes``."""
    return figures(quick_passes())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=pathlib.Path, default=SCALE, help="the study file (default: scale.yaml)")
    parser.add_argument("--quick", action="store_true", help="quick(): a 292-run study, its figures as JSON")
    parser.add_argument("--write-study", action="store_true", help=f"write {SCALE.relative_to(ROOT)} and stop")
    args = parser.parse_args()
    if args.write_study:
        SCALE.write_text(study_text())
        print(f"{SCALE}: {len(load_study(SCALE).runs)} runs")
        return 0
    if args.quick:
        started = time.monotonic()
        passes = quick_passes()
        print(table(passes))
        print(json.dumps(figures(passes), indent=1))
        print(f"quick(): {time.monotonic() - started:.1f} s")
        return 0
    started = time.monotonic()
    study = load_study(args.study)
    load_s = time.monotonic() - started
    print(f"{args.study}: {len(study.runs)} runs, loaded and checked in {load_s:.1f} s", flush=True)
    passes = measure(study, progress=True)
    print(table(passes))
    for f in figures(passes):
        met = "" if f["met"] is None else ("  met" if f["met"] else "  NOT met")
        print(f"{f['name']}: {f['value']:.3g} {f['unit']}" + (f" (goal {f['goal']})" if f["goal"] else "") + met)
    self_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"this process (client, rows into SQLite): peak RSS {self_mb:.0f} MiB; "
          f"whole benchmark {time.monotonic() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
