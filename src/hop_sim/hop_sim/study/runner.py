"""Running a study: a Dask cluster (local on 127.0.0.1, or a scheduler by address), the
progress bar, and ``run_study``, which stores each run's row as it arrives (``store``).

Execution: a ``distributed.LocalCluster`` of worker processes on 127.0.0.1 (one thread each,
no dashboard), or an existing Dask scheduler by address; the workers there must import
``hop_sim`` (the same environment). A task is one ``tasks.execute_task`` call on the runs of one
``Run.task``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import pathlib
import sys
import time
from dataclasses import dataclass

from hop_sim.study import tasks
from hop_sim.study.spec import Run, Study, StudyError
from hop_sim.study.store import DATABASE, ResultStore

#: Scheduler options for a LocalCluster: no dashboard, its HTTP routes on a free loopback port.
LOOPBACK_HTTP = {"dashboard": False, "dashboard_address": "127.0.0.1:0"}
#: How long to try to reach a scheduler given by address before giving up (s).
SCHEDULER_TIMEOUT_S = 10.0


class Progress:
    """Count, rate and ETA on a stream: redrawn in place on a terminal (at most 5 times a
    second), else one line per 10 % or 30 s, so that logs stay short."""

    def __init__(self, total: int, stream=None, enabled: bool = True) -> None:
        self.total, self.done, self.errors = total, 0, 0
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
                f"{rate:.2f} runs/s, ETA {_duration(eta)}" + (f", {self.errors} failed" if self.errors else ""))

    def update(self, ok: bool) -> None:
        self.done += 1
        self.errors += not ok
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
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise StudyError(f"--scheduler {scheduler}: cannot reach a Dask scheduler ({str(exc).splitlines()[0]})") from None
        with client:
            yield client
        return
    # The scheduler serves its health and metrics routes over HTTP even without a dashboard, by
    # default on port 8787: on 127.0.0.1 and a free port instead, so that two studies never clash.
    with LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                      host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR,
                      scheduler_kwargs=LOOPBACK_HTTP) as cluster, Client(cluster) as client:
        yield client


@dataclass
class Outcome:
    """What ``run_study`` did: runs in the study, already finished before, finished now, failed
    (rows with ok = 0, this time), lost (no row: the worker died), and wall time."""

    total: int
    skipped: int
    finished: int = 0
    failed: int = 0
    lost: int = 0
    wall_time_s: float = 0.0

    @property
    def takeoffs_per_s(self) -> float:
        return self.finished / self.wall_time_s if self.wall_time_s > 0 else 0.0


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
            # Keys by task (a take-off's is its run id): a scheduler shared by two copies of a
            # study computes each task once.
            by_key: dict[str, list[Run]] = {}
            for run in todo:
                by_key.setdefault(f"hop-run-{run.task}", []).append(run)
            with dask_client(workers, scheduler) as client:
                bar.restart()
                futures = client.map(tasks.execute_task, list(by_key.values()), key=list(by_key), pure=False)
                for future in as_completed(futures):
                    runs = by_key[future.key]
                    try:
                        rows = future.result()
                    except Exception:  # noqa: BLE001 - a dead worker loses this task, not the study
                        outcome.lost += len(runs)
                        for _ in runs:
                            bar.update(False)
                        continue
                    for run, row in zip(runs, rows):
                        store.add(study.name, run, row)
                        outcome.finished += 1
                        outcome.failed += not row["ok"]
                        bar.update(bool(row["ok"]))
    outcome.wall_time_s = time.monotonic() - started
    return outcome
