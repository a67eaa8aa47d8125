"""A study end to end, as ``hop study`` and ``benchmarks/bench_study.py`` both run it: load the
study file, prepare the output folder, run what is not yet finished (``runner.run_study``), read
the rows back, export ``results.csv`` (and ``control.csv`` when a part is a control part), and
write the figures, ``report.md`` and ``summary.json`` (``hop_sim.report.analyze``).

Everything that can be checked is checked before the first run: the study file
(``spec.load_study``), the output folder, what is at the names the study writes and the results
database (``store.prepare_output``). An output file that still cannot be written afterwards is a
``StudyError`` naming it; the finished rows stay in the database.

The run phase ends on SIGTERM as on Ctrl-C, also where SIGINT was inherited as ignored (a study
started in the background of a non-interactive shell): the cluster is shut down, the finished
rows are kept, and ``Interrupted`` says how many there are.
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import signal
import time
from dataclasses import dataclass, field
from typing import Any

from hop_sim.report.analyze import analyze
from hop_sim.study.runner import Outcome, run_study
from hop_sim.study.spec import Study, StudyError, load_study
from hop_sim.study.store import DATABASE, ResultStore, export_control_csv, export_csv, load_rows, prepare_output


class Interrupted(Exception):
    """The run phase ended on Ctrl-C or SIGTERM; ``done`` of the study's runs are in ``results``."""

    def __init__(self, study: Study, results: pathlib.Path, done: int) -> None:
        super().__init__(f"study {study.name} interrupted: {done} of {len(study.runs)} runs are in {results}; "
                         "the same command finishes the rest")
        self.study, self.results, self.done = study, results, done


@dataclass
class StudyReport:
    """What one pass of the pipeline did and wrote; ``phases_s``: the wall time (s) of each phase,
    in order: load, prepare, run, rows, export, analysis."""

    study: Study
    out: pathlib.Path
    outcome: Outcome
    rows: list[dict[str, Any]]
    csv: pathlib.Path
    summary: dict[str, Any]
    phases_s: dict[str, float] = field(default_factory=dict)

    @property
    def results(self) -> pathlib.Path:
        return self.out / DATABASE

    def as_json(self) -> dict[str, Any]:
        """The object ``hop study --json`` prints."""
        o = self.outcome
        return {"study": self.study.name, "out": str(self.out), "runs": o.total, "skipped": o.skipped,
                "finished": o.finished, "failed": o.failed, "lost": o.lost,
                "lost_runs": [{"id": run.id, "part": run.part, "index": run.index, "reason": reason}
                              for run, reason in o.lost_runs], "wall_time_s": o.wall_time_s,
                "takeoffs_per_s": o.takeoffs_per_s, "results": str(self.results), "csv": str(self.csv),
                "report": self.summary["report"], "figures": self.summary["figures"], "parts": self.summary["parts"]}


@contextlib.contextmanager
def _stop_on_signals():
    """SIGTERM and SIGINT raise ``KeyboardInterrupt`` inside; the previous handlers after."""

    def stop(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)
    previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)


def run_and_report(source: Study | str | os.PathLike, out: str | os.PathLike | None = None, *,
                   workers: int | None = None, scheduler: str | None = None,
                   progress: bool = False) -> StudyReport:
    """Run the study ``source`` (a study file, or a loaded ``Study``) into ``out`` (default: the
    study's ``output``) and write its CSV, figures and report. ``StudyError`` for a bad file,
    output folder or scheduler, before any run; ``Interrupted`` on Ctrl-C or SIGTERM."""
    phases: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        phases[name] = now - clock
        clock = now

    study = source if isinstance(source, Study) else load_study(source)
    lap("load")
    out = prepare_output(out if out is not None else study.output)
    lap("prepare")
    try:
        with _stop_on_signals():
            outcome = run_study(study, out, workers=workers, scheduler=scheduler, progress=progress)
    except KeyboardInterrupt:
        with ResultStore(out / DATABASE) as store:
            done = len(store.finished_ids() & {run.id for run in study.runs})
        raise Interrupted(study, out / DATABASE, done) from None
    lap("run")
    rows = load_rows(out, [run.id for run in study.runs])
    lap("rows")
    try:
        csv_path = export_csv(rows, out / "results.csv", study.varied_keys)
        if any("method" in r for r in rows):
            export_control_csv(rows, out / "control.csv")
        lap("export")
        summary = analyze(study, rows, out, outcome)
    except OSError as exc:
        raise StudyError(f"{exc.filename or out}: cannot write ({exc.strerror or exc}); "
                         f"the {len(rows)} finished runs are kept in {out / DATABASE}") from None
    lap("analysis")
    return StudyReport(study, out, outcome, rows, csv_path, summary, phases)
