"""Studies on a Dask cluster started apart from the study (SPEC §5): a ``dask scheduler`` and
``dask worker`` processes of their own (nanny + one single-thread worker each, on 127.0.0.1, no
dashboard), and ``hop study --scheduler`` as a user runs it: the same rows as the local pool, a
rock field built once per worker, a worker SIGKILLed mid-run, a task that kills every worker it
runs on, a worker that cannot import hop_sim, a scheduler without workers, a scheduler
SIGKILLed mid-run.

The module's workers preload ``worker_preload.py``: it logs every rock field a worker builds
and makes the runs of a ``worker_killer`` part end their worker, so that a test sees from
outside how often a worker built a terrain and what a task that kills its workers leaves. The
scheduler allows one worker death per task (``distributed.scheduler.allowed-failures`` = 1),
so that such a task is given up after two deaths, not four. Every process writes its output to
a file of a temporary folder; the failing assertions show their tails.
"""

import json
import os
import pathlib
import signal
import socket
import sqlite3
import subprocess
import time
from collections import Counter

import pytest

from hop_sim import cli
from hop_sim.study import runner, store
from hop_sim.study.spec import load_study

ROOT = pathlib.Path(__file__).resolve().parents[2]
HOP = ROOT / "ros2_ws" / "install" / "hop_sim" / "lib" / "hop_sim" / "hop"
DASK = ROOT / ".venv" / "bin" / "dask"
PRELOAD = pathlib.Path(__file__).with_name("worker_preload.py")
TAKEOFF_YAML = ROOT / "config" / "takeoff.yaml"
MACHINE = set(store.MACHINE_COLUMNS)
ROCKS = ("rocks_5_6cm", 7)   # preset and seed that only this module's cluster study builds
START_S = 60.0               # for a process to come up, or a study of this module to finish


class Cluster:
    """A scheduler and its workers, each process in a session of its own, started and ended
    here; ``logs`` gives the tail of every process's output."""

    def __init__(self, folder: pathlib.Path) -> None:
        self.folder = folder
        self.procs: dict[str, subprocess.Popen] = {}
        self.terrain_log = folder / "terrains.log"
        self.address = ""

    def _start(self, name: str, args: list[str], env: dict[str, str]) -> subprocess.Popen:
        with open(self.folder / f"{name}.log", "w") as log:
            proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=self.folder,
                                    start_new_session=True)
        self.procs[name] = proc
        return proc

    def start_scheduler(self) -> None:
        path = self.folder / "scheduler.json"
        env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"}
        proc = self._start("scheduler", [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                         "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(path)], env)
        deadline = time.monotonic() + START_S
        while not self.address:
            assert proc.poll() is None and time.monotonic() < deadline, f"no scheduler file\n{self.logs()}"
            try:
                self.address = json.loads(path.read_text())["address"]
            except (FileNotFoundError, json.JSONDecodeError, KeyError):
                time.sleep(0.1)

    def start_worker(self, name: str, env: dict[str, str] | None = None, preload: bool = True) -> None:
        """``dask worker`` on the scheduler; ``env`` default: this environment (hop_sim importable)."""
        env = env if env is not None else {**os.environ, "HOP_TERRAIN_LOG": str(self.terrain_log)}
        self._start(name, [str(DASK), "worker", self.address, "--nthreads", "1", "--nworkers", "1",
                           "--host", "127.0.0.1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                           "--local-directory", str(self.folder / name)]
                    + (["--preload", str(PRELOAD)] if preload else []), env)

    def workers(self) -> list[str]:
        """The names of the worker processes started here and still alive."""
        return [n for n, p in self.procs.items() if n != "scheduler" and p.poll() is None]

    def send(self, name: str, sig: int) -> None:
        os.killpg(self.procs[name].pid, sig)

    def stop(self, name: str, sig: int = signal.SIGTERM) -> None:
        proc = self.procs[name]
        for s, wait_s in ((sig, 10.0), (signal.SIGKILL, 5.0)):
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, s)
                except ProcessLookupError:
                    pass
                try:
                    proc.wait(timeout=wait_s)
                except subprocess.TimeoutExpired:
                    pass

    def close(self) -> None:
        for name in reversed(list(self.procs)):
            self.stop(name)

    def logs(self, lines: int = 25) -> str:
        parts = []
        for name in self.procs:
            text = (self.folder / f"{name}.log").read_text(errors="replace").splitlines()
            parts.append(f"--- {name} (last {lines} lines) ---\n" + "\n".join(text[-lines:]))
        return "\n".join(parts)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("cluster"))
    try:
        c.start_scheduler()
        c.start_worker("worker-a")
        c.start_worker("worker-b")
        yield c
    finally:
        c.close()


@pytest.fixture(scope="module")
def client(cluster):
    """The test's own connection to the scheduler, to see its workers and what they hold."""
    from distributed import Client

    with Client(cluster.address, timeout=START_S) as c:
        c.wait_for_workers(2, timeout=START_S)
        yield c


def _at_least(cluster, client, n: int) -> None:
    """Start workers until ``n`` run, and wait until the scheduler has that many."""
    for i in range(n - len(cluster.workers())):
        cluster.start_worker(f"worker-{len(cluster.procs)}-{i}")
    deadline = time.monotonic() + START_S
    while len(client.scheduler_info(n_workers=-1)["workers"]) < n:
        assert time.monotonic() < deadline, f"fewer than {n} workers\n{cluster.logs()}"
        time.sleep(0.1)


def _study(folder: pathlib.Path, name: str, *, mus: int, yaws: int = 1, rocks: bool = False,
           killer: bool = False) -> pathlib.Path:
    """A study file of flat-ground take-offs (``mus`` x ``yaws``), with ``rocks`` four on
    ``ROCKS`` (two starts x two brakes) and with ``killer`` one run of the part that kills
    its worker, last."""
    mu_list = ", ".join(f"{0.3 + 0.01 * i:.2f}" for i in range(mus))
    yaw_list = ", ".join(f"[0, 0, {0.1 * i:.1f}]" for i in range(yaws))
    text = (f"name: {name}\nconfig: {TAKEOFF_YAML}\nparts:\n"
            f"  - name: flat\n    analysis: friction\n    terrains: [flat]\n"
            f"    grid: {{contact.friction_mu: [{mu_list}]}}\n    positions: [{yaw_list}]\n")
    if rocks:
        text += (f"  - name: rocks\n    terrains: [{ROCKS[0]}]\n    seeds: [{ROCKS[1]}]\n"
                 f"    grid: {{brake.beta_rad_s2: [80, 104.72]}}\n    positions: [[0, 0], [0.3, -0.2]]\n")
    if killer:
        text += "  - name: worker_killer\n    terrains: [flat]\n    grid: {contact.friction_mu: [0.5]}\n"
    path = folder / f"{name}.yaml"
    path.write_text(text)
    return path


def _hop(*args: str) -> subprocess.Popen:
    return subprocess.Popen([str(HOP), "study", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ), start_new_session=True)


def _finish(proc: subprocess.Popen, cluster: Cluster) -> tuple[int, str, str]:
    """The exit code, stdout and stderr of ``proc``; ends its session if it outlives ``START_S``."""
    try:
        out, err = proc.communicate(timeout=START_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        raise AssertionError(f"hop study did not end in {START_S:g} s\n{err}\n{cluster.logs()}") from None
    return proc.returncode, out, err


def _count(db: pathlib.Path, what: str = "*") -> int:
    """``count(what)`` of the rows in ``db`` so far, read-only (0 before the table exists)."""
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5.0) as con:
            return con.execute(f"SELECT count({what}) FROM runs").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def _rows(out: pathlib.Path) -> list[dict]:
    with store.ResultStore(out / store.DATABASE) as db:
        return db.rows()


def _inputs_and_outputs(rows: list[dict]) -> dict[str, dict]:
    return {r["id"]: {k: v for k, v in r.items() if k not in MACHINE} for r in rows}


@pytest.fixture(scope="module")
def study_file(tmp_path_factory):
    """A few dozen flat-ground take-offs and four on rocks (``_study``)."""
    return _study(tmp_path_factory.mktemp("study"), "cluster", mus=6, yaws=4, rocks=True)


@pytest.fixture(scope="module")
def local_pool(study_file, tmp_path_factory):
    """``hop study --workers 2`` of ``study_file`` (a LocalCluster), started at once so that it
    runs while the cluster starts; its output folder and process."""
    out = tmp_path_factory.mktemp("local") / "out"
    proc = _hop(str(study_file), "--out", str(out), "--workers", "2", "--json")
    try:
        yield out, proc
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()


@pytest.fixture(scope="module")
def on_cluster(study_file, local_pool, cluster, client):
    """``study_file`` run by ``hop study --scheduler`` on the fresh cluster: its output folder
    and JSON summary."""
    out = study_file.parent / "out"
    code, stdout, err = _finish(_hop(str(study_file), "--out", str(out), "--scheduler", cluster.address, "--json"),
                                cluster)
    assert code == 0, f"{err}\n{cluster.logs()}"
    return out, json.loads(stdout)


def test_study_on_a_separate_cluster_equals_the_local_pool_row_for_row(study_file, on_cluster, local_pool, cluster):
    out, summary = on_cluster
    assert (summary["runs"], summary["finished"], summary["failed"], summary["lost"]) == (28, 28, 0, 0)
    local, proc = local_pool
    code, _, err = _finish(proc, cluster)
    assert code == 0, err
    ours, theirs = _inputs_and_outputs(_rows(out)), _inputs_and_outputs(_rows(local))
    assert sorted(ours) == sorted(theirs) == sorted(r.id for r in load_study(study_file).runs)
    assert all(row["ok"] for row in ours.values())
    for run_id, row in ours.items():   # the physics is deterministic: the same numbers to the bit
        assert row == theirs[run_id], run_id
    assert {r["worker"] for r in _rows(out)}.isdisjoint(r["worker"] for r in _rows(local))


def test_each_worker_builds_each_rock_field_once(on_cluster, cluster):
    out, _ = on_cluster
    rows = [r for r in _rows(out) if r["part"] == "rocks"]
    ran = Counter(r["worker"] for r in rows)
    builds = Counter()
    for line in cluster.terrain_log.read_text().splitlines():
        worker, preset, seed = line.split("\t")
        if (preset, int(seed)) == ROCKS:
            builds[worker] += 1
    assert len(rows) == 4 and sum(ran.values()) == 4
    # Every worker that ran take-offs on the field built it exactly once, whatever their number.
    assert builds == {worker: 1 for worker in ran}, (builds, ran)


def test_a_worker_killed_mid_run_loses_no_run_and_repeats_none(cluster, client, tmp_path):
    _at_least(cluster, client, 2)
    total = 60
    path, out = _study(tmp_path, "kill", mus=15, yaws=4), tmp_path / "out"
    proc = _hop(str(path), "--out", str(out), "--scheduler", cluster.address, "--json")
    deadline = time.monotonic() + START_S
    while _count(out / store.DATABASE, "DISTINCT worker") < 2 or _count(out / store.DATABASE) < 10:
        assert proc.poll() is None and time.monotonic() < deadline, f"no rows (exit {proc.poll()})\n{cluster.logs()}"
        time.sleep(0.02)
    # Frozen first, so that what the scheduler says the worker holds cannot finish there.
    nannies, pids = client.run(os.getppid), client.run(os.getpid)
    held: list[str] = []
    while not held:
        assert proc.poll() is None and time.monotonic() < deadline, "the study ended before a worker was killed"
        for victim in cluster.workers():
            address = next(a for a, pid in nannies.items() if pid == cluster.procs[victim].pid)
            cluster.send(victim, signal.SIGSTOP)
            held = list(client.processing(workers=[address])[address])
            if held:
                break
            cluster.send(victim, signal.SIGCONT)
    cluster.send(victim, signal.SIGKILL)
    code, stdout, err = _finish(proc, cluster)
    assert code == 0, f"{err}\n{cluster.logs()}"
    assert "Traceback" not in err, err
    summary = json.loads(stdout)
    assert (summary["finished"], summary["failed"], summary["lost"]) == (total, 0, 0)
    rows = _rows(out)
    assert len(rows) == total == len({r["id"] for r in rows})
    assert {r["id"] for r in rows} == {r.id for r in load_study(path).runs}
    assert all(r["ok"] for r in rows)
    worker_of = {r["id"]: r["worker"] for r in rows}
    by_key = {key: {worker_of[run.id] for run in runs} for key, runs in runner.tasks_of(list(load_study(path).runs)).items()}
    killed = f"{socket.gethostname()}:{pids[address]}"
    assert killed in worker_of.values(), "the killed worker had stored nothing"
    # What the killed worker held was computed again by another.
    assert all(killed not in by_key[key] for key in held), (held, killed)


def test_a_task_that_kills_every_worker_it_runs_on_is_lost_with_a_one_line_reason(cluster, client, tmp_path):
    _at_least(cluster, client, 1)
    path, out = _study(tmp_path, "killer", mus=5, killer=True), tmp_path / "out"
    killer = next(r for r in load_study(path).runs if r.part == "worker_killer")
    code, stdout, err = _finish(_hop(str(path), "--out", str(out), "--scheduler", cluster.address, "--json"), cluster)
    assert code == 1, f"{err}\n{cluster.logs()}"
    summary = json.loads(stdout)
    assert (summary["runs"], summary["finished"], summary["lost"]) == (6, 5, 1)
    assert summary["lost_runs"] == [{"id": killer.id, "part": "worker_killer", "index": 0,
                                     "reason": "its worker died each of the 2 times it ran "
                                               "(Dask's distributed.scheduler.allowed-failures = 1)"}]
    lines = [line for line in err.splitlines() if line.startswith("hop: ")]
    assert lines == [f"hop: study killer: 1 run lost, no row stored: run {killer.id} (part worker_killer, "
                     "index 0): its worker died each of the 2 times it ran (Dask's "
                     "distributed.scheduler.allowed-failures = 1); the same command runs it again"], err
    assert "Traceback" not in err, err
    rows = _rows(out)
    assert len(rows) == 5 and killer.id not in {r["id"] for r in rows} and all(r["ok"] for r in rows)


def test_a_worker_that_cannot_import_hop_sim_is_a_one_line_error_before_any_run(cluster, client, tmp_path):
    bare = {"HOME": os.environ["HOME"], "PATH": "/usr/bin:/bin", "PYTHONUNBUFFERED": "1"}
    cluster.start_worker("bare", env=bare, preload=False)
    try:
        deadline = time.monotonic() + START_S
        address = None
        while address is None:   # os.getppid unpickles without hop_sim: the bare worker answers too
            assert time.monotonic() < deadline, f"the bare worker did not join\n{cluster.logs()}"
            time.sleep(0.1)
            address = next((a for a, pid in client.run(os.getppid).items() if pid == cluster.procs["bare"].pid), None)
        path, out = _study(tmp_path, "bare", mus=3), tmp_path / "out"
        code, stdout, err = _finish(_hop(str(path), "--out", str(out), "--scheduler", cluster.address), cluster)
    finally:
        cluster.stop("bare")
    assert code == 2 and stdout == "", f"{err}\n{cluster.logs()}"
    assert err == (f"hop: --scheduler {cluster.address}: worker {address} cannot import hop_sim "
                   "(ModuleNotFoundError: No module named 'hop_sim'); start the workers in the environment "
                   "of hop_sim (e.g. after source ros2_ws/install/setup.bash)\n")
    assert _count(out / store.DATABASE) == 0


@pytest.mark.timeout(60)
def test_a_scheduler_without_workers_is_a_one_line_error_after_the_wait(tmp_path, capsys, monkeypatch):
    (tmp_path / "empty").mkdir()
    empty = Cluster(tmp_path / "empty")
    monkeypatch.setattr(runner, "WORKER_TIMEOUT_S", 1.0)
    try:
        empty.start_scheduler()
        path, out = _study(tmp_path, "empty", mus=3), tmp_path / "out"
        code = cli.main(["study", str(path), "--out", str(out), "--scheduler", empty.address])
    finally:
        empty.close()
    err = capsys.readouterr().err
    assert code == 2 and err == (f"no worker on {empty.address} yet: waiting up to 1 s for one\n"
                                 f"hop: --scheduler {empty.address}: no worker joined the scheduler in 1 s; "
                                 f"start some (dask worker {empty.address}) in the environment of hop_sim\n"), err
    assert _count(out / store.DATABASE) == 0


def test_lost_summary_names_the_first_lost_run_and_counts_the_others_by_reason():
    runs = load_study(ROOT / "config" / "studies" / "smoke.yaml").runs
    outcome = runner.Outcome(total=7, skipped=0, lost=4, lost_runs=[
        (runs[0], "cancelled on the scheduler"), (runs[1], "cancelled on the scheduler"),
        (runs[2], "ValueError: bad"), (runs[3], "cancelled on the scheduler")])
    assert outcome.lost_summary() == (f"4 runs lost, no row stored: run {runs[0].id} (part friction, index 0): "
                                      "cancelled on the scheduler (and 3 more: 2 cancelled on the scheduler; "
                                      "1 ValueError: bad); the same command runs them again")
    outcome.lost_runs[2] = (runs[2], "cancelled on the scheduler")
    assert "(and 3 more, the same); the same command runs them again" in outcome.lost_summary()


def test_a_scheduler_lost_mid_run_loses_the_runs_not_stored_with_one_line_and_no_traceback(tmp_path):
    (tmp_path / "gone").mkdir()
    gone = Cluster(tmp_path / "gone")
    path, out = _study(tmp_path, "gone", mus=20, yaws=3), tmp_path / "out"
    study = load_study(path)
    try:
        gone.start_scheduler()
        gone.start_worker("worker", preload=False)
        proc = _hop(str(path), "--out", str(out), "--scheduler", gone.address, "--json")
        deadline = time.monotonic() + START_S
        while _count(out / store.DATABASE) < 5:
            assert proc.poll() is None and time.monotonic() < deadline, f"no rows\n{gone.logs()}"
            time.sleep(0.02)
        gone.send("scheduler", signal.SIGKILL)
        code, stdout, err = _finish(proc, gone)
    finally:
        gone.close()
    stored = {r["id"] for r in _rows(out)}
    summary = json.loads(stdout)
    assert code == 1 and 5 <= len(stored) < 60 and summary["finished"] == len(stored), f"{err}\n{gone.logs()}"
    assert summary["lost"] == 60 - len(stored)
    assert {r["id"] for r in summary["lost_runs"]} == {r.id for r in study.runs} - stored
    first = summary["lost_runs"][0]
    assert err.splitlines()[-1] == (
        f"hop: study gone: {summary['lost']} runs lost, no row stored: run {first['id']} (part flat, index "
        f"{first['index']}): the connection to the scheduler was lost (and {summary['lost'] - 1} more, "
        "the same); the same command runs them again")
    assert "Traceback" not in err and "distributed" not in err, err
