"""The paper's study end to end against the target of issue 6: ``paper.yaml`` (678 take-offs) in
at most 120 s on this 2-core machine, figures and report included.

Run from the repository root, in the project's shell:

    python benchmarks/bench_study.py                       # the whole paper.yaml
    python benchmarks/bench_study.py --sample 4            # 4 evenly spaced runs per part, extrapolated
    python benchmarks/bench_study.py --study config/studies/beta.yaml --workers 2

It runs what ``hop study`` runs (``hop_sim.study.pipeline.run_and_report``: a fresh output
folder, a local Dask cluster, SQLite rows, CSV, figures, report) and prints the wall time of each phase, take-offs per second, the median
per-run cost seen by the workers (settling at rest and the take-off), and with ``--sample``
the time the whole study would take at the measured rate.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import shutil
import statistics
import sys
import tempfile

from hop_sim.study.pipeline import run_and_report
from hop_sim.study.runner import default_workers
from hop_sim.study.spec import Run, Study, load_study

ROOT = pathlib.Path(__file__).resolve().parents[1]
TARGET_S = 120.0


def sample_runs(spec: Study, per_part: int) -> tuple[Run, ...]:
    """``per_part`` runs of each part, evenly spaced in the part's order (terrains, positions, grid)."""
    picked = []
    for part in spec.parts:
        runs = [r for r in spec.runs if r.part == part.name]
        step = max(1, len(runs) // per_part)
        picked += runs[::step][:per_part]
    return tuple(picked)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=pathlib.Path, default=ROOT / "config" / "studies" / "paper.yaml")
    parser.add_argument("--workers", type=int, default=None, help="local workers (default: one per core)")
    parser.add_argument("--sample", type=int, default=0, metavar="N",
                        help="run only N runs per part and extrapolate to the whole study")
    parser.add_argument("--out", type=pathlib.Path, help="keep the output here (default: a temporary folder)")
    args = parser.parse_args()

    spec = load_study(args.study)
    full = len(spec.runs)
    if args.sample:
        spec = dataclasses.replace(spec, runs=sample_runs(spec, args.sample))
    out = args.out or pathlib.Path(tempfile.mkdtemp(prefix="bench_study_"))
    if (out / "results.sqlite").exists():
        sys.exit(f"{out}: holds results already; the benchmark needs a fresh folder")
    try:
        report = run_and_report(spec, out, workers=args.workers, progress=True)
    finally:
        if args.out is None:
            shutil.rmtree(out, ignore_errors=True)

    phases, outcome, rows = report.phases_s, report.outcome, report.rows
    runs_s = phases["run"]
    analysis_s = phases["rows"] + phases["export"] + phases["analysis"]
    wall = runs_s + analysis_s
    ok = [r for r in rows if r["ok"]]
    result = {
        "study": spec.name, "runs": len(spec.runs), "workers": args.workers or default_workers(),
        "failed": outcome.failed, "lost": outcome.lost, "wall_s": wall, "runs_s": runs_s,
        "analysis_s": analysis_s, "takeoffs_per_s": len(spec.runs) / wall,
        "median_run_wall_s": statistics.median(r["wall_time_s"] for r in rows) if rows else None,
        "median_settle_wall_s": statistics.median(r["settle_wall_time_s"] for r in rows) if rows else None,
        "figures": len(report.summary["figures"]) // 2, "ok": len(ok),
        "phases_s": phases,
    }
    if args.sample:
        result["full_runs"] = full
        result["full_wall_s_estimate"] = runs_s * full / len(spec.runs) + analysis_s
    print(json.dumps(result, indent=1))
    final = result.get("full_wall_s_estimate", wall)
    verdict = "within" if final <= TARGET_S else "over"
    print(f"{spec.name}: {len(spec.runs)} take-offs in {wall:.1f} s ({result['takeoffs_per_s']:.2f} take-offs/s, "
          f"analysis {analysis_s:.1f} s)" + (f"; the whole {full}-run study: ~{final:.0f} s" if args.sample else "")
          + f"; {verdict} the {TARGET_S:.0f} s target")
    return 0


if __name__ == "__main__":
    sys.exit(main())
