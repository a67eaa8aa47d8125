"""Running a study: a Dask cluster (local on 127.0.0.1, or a scheduler by address), the
progress bar, and ``run_study``, which stores each run's row as it arrives (``store``).

Execution: a ``distributed.LocalCluster`` of worker processes on 127.0.0.1 (one thread each,
no dashboard, forked from a server process that has imported what a task needs), or an existing Dask scheduler by address; the workers there must import
``hop_sim`` (the same environment), which ``check_workers`` asks of each before the first run.
A task is one ``tasks.execute_task`` call on the runs of one ``Run.task``.

A worker that dies (killed, out of memory, its machine lost) loses no run: the scheduler
computes again what it was running and what it held, on the other workers or on one that
joins. A task whose worker dies every time it runs (``distributed.scheduler.allowed-failures``
+ 1 times, 4 by default) is given up: its runs are *lost*, without a row, each with the reason
(``Outcome.lost_runs``), and a rerun tries them again.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import logging
import math
import os
import pathlib
import sys
import time
from collections import Counter
from dataclasses import dataclass, field

from hop_sim.study import forkserver, tasks
from hop_sim.study.spec import Run, Study, StudyError
from hop_sim.study.store import DATABASE, ResultStore

#: Scheduler options for a LocalCluster: no dashboard, its HTTP routes on a free loopback port.
LOOPBACK_HTTP = {"dashboard": False, "dashboard_address": "127.0.0.1:0"}
#: How long to try to reach a scheduler given by address before giving up (s).
SCHEDULER_TIMEOUT_S = 10.0
#: How long a study on a scheduler without workers waits for the first one (s).
WORKER_TIMEOUT_S = 120.0


class Progress:
    """Count, rate and ETA on a stream: redrawn in place on a terminal (at most 5 times a
    second), else one line per 10 % or 30 s, so that logs stay short."""

    def __init__(self, total: int, stream=None, enabled: bool = True) -> None:
        self.total, self.done, self.errors, self.lost = total, 0, 0, 0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and total > 0
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = self.last = time.monotonic()
        self.last_decile = 0

    def restart(self) -> None:
        """Count time from now (the workers are up): the rate and ETA are those of the runs."""
        self.start = self.last = time.monotonic()

    def line(self) -> str:
        elapsed = time.monotonic() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        width = 30
        bar = "#" * round(width * self.done / self.total)
        return (f"[{bar:<{width}}] {self.done}/{self.total} ({100 * self.done / self.total:.0f}%) "
                f"{rate:.2f} runs/s, ETA {_duration(eta)}" + (f", {self.errors} failed" if self.errors else "")
                + (f", {self.lost} lost" if self.lost else ""))

    def update(self, ok: bool, lost: bool = False) -> None:
        """One more run done: stored (``ok``: it took off), or ``lost`` without a row."""
        self.done += 1
        self.lost += lost
        self.errors += not (ok or lost)
        if not self.enabled:
            return
        now = time.monotonic()
        decile = 10 * self.done // self.total
        final = self.done == self.total
        if self.tty and (final or now - self.last >= 0.2):
            self.stream.write("\r" + self.line() + ("\n" if final else ""))
        elif not self.tty and (final or decile > self.last_decile or now - self.last >= 30.0):
            self.stream.write(self.line() + "\n")
        else:
            return
        self.stream.flush()
        self.last, self.last_decile = now, decile


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--"
    seconds = int(round(seconds))
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m" if seconds >= 3600 else f"{seconds // 60}m{seconds % 60:02d}s"


def default_workers() -> int:
    return len(os.sched_getaffinity(0))


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None):
    """A ``distributed.Client``: on ``scheduler`` (an address such as tcp://127.0.0.1:8786), or on
    a LocalCluster of ``workers`` processes (default: one per core) that listens on 127.0.0.1
    only, without a dashboard, and is shut down on leaving."""
    import dask
    from distributed import Client, LocalCluster
    from distributed.utils import silence_logging_cmgr

    if scheduler is not None:
        # The client's log lines (a result rescheduled, a reconnection given up, the tracebacks of
        # its closing) would break the one-line messages: run_study says what was lost and why.
        with silence_logging_cmgr(logging.CRITICAL):
            try:
                client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError) as exc:
                raise StudyError(f"--scheduler {scheduler}: cannot reach a Dask scheduler "
                                 f"({str(exc).splitlines()[0]})") from None
            with client:
                check_workers(client, scheduler)
                yield client
        return
    # The scheduler serves its health and metrics routes over HTTP even without a dashboard, by
    # default on port 8787: on 127.0.0.1 and a free port instead, so that two studies never clash.
    # Workers log only what is critical: when the cluster closes at the end of a long study, a
    # worker's heartbeat can find the scheduler gone and log its traceback (seen after 2,520 runs
    # on a loaded machine); a worker that is lost mid-study is reported by run_study itself.
    with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
        _preload_forkserver()
        with LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                          host="127.0.0.1", dashboard_address=None, silence_logs=logging.CRITICAL,
                          scheduler_kwargs=LOOPBACK_HTTP) as cluster, Client(cluster) as client:
            yield client


def _preload_forkserver() -> None:
    """Have the local workers forked from a server process that imported ``tasks`` (and with
    it hop_sim, numpy, scipy, numba) and ``distributed`` once, instead of each worker importing
    them after it is spawned: two workers importing at once on two cores took 3-4 s of a study,
    cluster start and shutdown 3.5 s more; forked, the three take about 3 s (the server's
    imports), and the server has loaded the compiled kernels too (``forkserver.STUDY_PRELOAD``).
    The server is the process's one fork server: a later study, or an ensemble (``ensemble.py``),
    reuses it with the modules it was started with."""
    from distributed.utils import get_mp_context

    get_mp_context()  # Dask sets its own list once, on first use: ours replaces it.
    forkserver.set_preload()


def _ready() -> bool:
    """Run on each worker by ``check_workers``: unpickling it there imports this module, and so
    ``tasks`` and every module a task needs."""
    return True


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else ""


def check_workers(client, scheduler: str) -> None:
    """Wait up to ``WORKER_TIMEOUT_S`` for a worker on ``scheduler``, then ask every worker there
    to import ``hop_sim`` and the modules a task needs; ``StudyError`` naming the first that
    cannot. A worker that joins later and cannot run a task ends when it is given one (Dask
    closes it), and the scheduler gives the task to another."""
    import importlib.util

    if not client.scheduler_info(n_workers=1)["workers"]:
        print(f"no worker on {scheduler} yet: waiting up to {WORKER_TIMEOUT_S:g} s for one", file=sys.stderr)
    try:
        client.wait_for_workers(1, timeout=WORKER_TIMEOUT_S)
    except TimeoutError:
        raise StudyError(f"--scheduler {scheduler}: no worker joined the scheduler in {WORKER_TIMEOUT_S:g} s; "
                         f"start some (dask worker {scheduler}) in the environment of hop_sim") from None
    # find_spec imports hop_sim and hop_sim.study alone (their own ModuleNotFoundError where they
    # are missing); _ready needs every module of a task (numpy, numba, scipy, ...), reported as
    # the text of the error.
    for probe, args in ((importlib.util.find_spec, ("hop_sim.study.tasks",)), (_ready, ())):
        replies = client.run(probe, *args, on_error="return")
        bad = sorted((address, reply) for address, reply in replies.items() if isinstance(reply, BaseException))
        if bad:
            address, exc = bad[0]
            reason = _first_line(exc) if type(exc) is Exception else f"{type(exc).__name__}: {_first_line(exc)}"
            raise StudyError(f"--scheduler {scheduler}: worker {address} cannot import hop_sim ({reason}); start "
                             "the workers in the environment of hop_sim (e.g. after source ros2_ws/install/setup.bash)")


def lost_reason(exc: BaseException) -> str:
    """Why a task's future gave no rows: ``exc``, what ``Future.result`` raised, in a phrase."""
    from distributed import KilledWorker
    from distributed.comm.core import CommClosedError

    if isinstance(exc, KilledWorker):
        return (f"its worker died each of the {exc.allowed_failures + 1} times it ran "
                f"(Dask's distributed.scheduler.allowed-failures = {exc.allowed_failures})")
    # A scheduler that goes away cancels the futures it held; one whose result was being
    # fetched at that moment fails on the closed connection instead. Either way it is lost so.
    if isinstance(exc, CommClosedError) or (isinstance(exc, concurrent.futures.CancelledError)
                                            and getattr(exc, "reason", None) == "scheduler-connection-lost"):
        return "the connection to the scheduler was lost"
    if isinstance(exc, concurrent.futures.CancelledError):
        return "cancelled on the scheduler"
    return f"{type(exc).__name__}: {_first_line(exc)}" if _first_line(exc) else type(exc).__name__


@dataclass
class Outcome:
    """What ``run_study`` did: runs in the study, already finished before, finished now, failed
    (rows with ok = 0, this time), lost (no row: the task was given up, see the module
    docstring), each lost run with its reason, and wall time."""

    total: int
    skipped: int
    finished: int = 0
    failed: int = 0
    lost: int = 0
    wall_time_s: float = 0.0
    lost_runs: list[tuple[Run, str]] = field(default_factory=list)

    @property
    def takeoffs_per_s(self) -> float:
        return self.finished / self.wall_time_s if self.wall_time_s > 0 else 0.0

    def lost_summary(self) -> str:
        """One line: how many runs were lost, the first with its reason, the others' reasons."""
        if not self.lost_runs:
            return "no run lost"
        first, reason = self.lost_runs[0]
        n = len(self.lost_runs)
        text = (f"{n} run{'s' * (n > 1)} lost, no row stored: run {first.id} (part {first.part}, "
                f"index {first.index}): {reason}")
        others = Counter(r for _, r in self.lost_runs[1:])
        if set(others) == {reason}:
            text += f" (and {n - 1} more, the same)"
        elif others:
            text += f" (and {n - 1} more: " + "; ".join(f"{count} {r}" for r, count in others.most_common()) + ")"
        return text + f"; the same command runs {'them' if n > 1 else 'it'} again"


#: Take-off runs per Dask task, at most: one at a time, the scheduler's, the client's and the
#: nannies' work per task in this process took 3.3 s of CPU beside the workers' 44 s in the
#: paper study on 2 cores; a task of a few runs (0.3 s) still balances the workers' loads.
TAKEOFFS_PER_TASK = 4


def tasks_of(runs: list[Run]) -> dict[str, list[Run]]:
    """The Dask tasks of ``runs``, by key: the runs of one control task (``Run.task``) together;
    take-off runs in chunks of up to ``TAKEOFFS_PER_TASK`` consecutive runs of one part and
    terrain (so a worker's terrain serves the chunk); a traverse alone. A chunk's key names its
    first and last run, so that a scheduler shared by two copies of a study computes each once."""
    groups: dict[str, list[Run]] = {}
    chunk: list[Run] = []

    def close() -> None:
        if chunk:
            groups[f"hop-runs-{chunk[0].id}-{chunk[-1].id}"] = chunk.copy()
            chunk.clear()

    for run in runs:
        if run.control is not None:
            close()
            groups.setdefault(f"hop-run-{run.task}", []).append(run)
            continue
        if chunk and (len(chunk) == TAKEOFFS_PER_TASK or (chunk[0].part, chunk[0].terrain) != (run.part, run.terrain)):
            close()
        chunk.append(run)
    close()
    return groups


def run_study(study: Study, out: pathlib.Path, *, workers: int | None = None, scheduler: str | None = None,
              progress: bool = False) -> Outcome:
    """Run every run of ``study`` not yet in ``out/results.sqlite``, storing each as it arrives;
    with ``progress``, a progress bar on stderr."""
    from distributed import as_completed

    started = time.monotonic()
    with ResultStore(out / DATABASE) as store:
        store.record_study(study)
        done = store.finished_ids()
        todo = [run for run in study.runs if run.id not in done]
        outcome = Outcome(total=len(study.runs), skipped=len(study.runs) - len(todo))
        bar = Progress(len(todo), enabled=progress)
        if todo:
            by_key = tasks_of(todo)
            with dask_client(workers, scheduler) as client:
                bar.restart()
                futures = client.map(tasks.execute_task, list(by_key.values()), key=list(by_key), pure=False)
                for future in as_completed(futures):
                    runs = by_key[future.key]
                    try:
                        rows = future.result()
                    except Exception as exc:  # noqa: BLE001 - a task given up loses its runs, not the study
                        reason = lost_reason(exc)
                        outcome.lost += len(runs)
                        outcome.lost_runs += [(run, reason) for run in runs]
                        for _ in runs:
                            bar.update(False, lost=True)
                        continue
                    for run, row in zip(runs, rows):
                        store.add(study.name, run, row)
                        outcome.finished += 1
                        outcome.failed += not row["ok"]
                        bar.update(bool(row["ok"]))
    order = {run.id: i for i, run in enumerate(study.runs)}
    outcome.lost_runs.sort(key=lambda lost: order[lost[0].id])
    outcome.wall_time_s = time.monotonic() - started
    return outcome
