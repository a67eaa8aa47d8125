"""Study results on disk: the output folder, one SQLite row per run, committed as it arrives;
CSV export.

``<out>/results.sqlite`` (stdlib ``sqlite3``, WAL journal, so a reader never blocks the writer
and a killed writer leaves every committed row intact):

- table ``runs``: one row per finished run, keyed by the run id (``spec.run_id``). Inputs:
  ``study``, ``part``, ``idx`` (order within the part), ``terrain`` (preset), ``terrain_seed``,
  ``x_m``, ``y_m``, ``yaw_rad`` (start position), ``overrides`` (JSON: the keys the study set) and
  ``config`` (JSON: the full configuration). Outputs: ``ok`` (1 when the rover took off),
  ``error``, ``v_h_m_s``, ``theta_h_rad``, ``takeoff_time_s`` (since the brake started),
  ``micro_contacts``, take-off velocity ``vx_m_s`` ... and position ``takeoff_x_m`` ...,
  ``rhs_evaluations``, ``wall_time_s`` (the whole run), ``settle_wall_time_s`` (its settling),
  ``worker`` (host:pid) and ``finished_utc``.
- table ``control_runs``: one row per run of an ``analysis: control`` part (one target,
  heading and method from one start; ``spec``'s docstring). Inputs: those of ``runs``, and
  ``method``, ``target_m``, ``heading_rad`` (requested). Outputs (``CONTROL_OUTPUT_COLUMNS``):
  ``ok`` (the real hop touched down, and came to rest when followed to rest), ``error``;
  the direction chosen: ``planned_heading_rad``, ``wheel_pair``, ``omega_sign``; the site's
  trial hop at beta_trial: ``trial_v_h_m_s``, ``trial_theta_h_rad``, ``trial_k_m_s``; the
  calibration the plan used: ``k_m_s``, ``theta_cal_rad`` (the trial's for paper and shooting,
  the flat ground's for flat, the first real hop's for repeated), ``g_m_s2`` (eq. 31's); the
  plan: ``beta_rad_s2``, ``predicted_v_h_m_s``, ``predicted_flight_time_s``; for repeated the
  first hop's ``first_beta_rad_s2`` and ``first_touchdown_m``; the real hop: ``v_h_m_s``,
  ``theta_h_rad``, ``real_k_m_s`` (its v_h / beta), take-off position ``takeoff_x_m`` ...,
  ``touchdown_m`` (first touchdown, horizontal from the take-off point, as the simulator's),
  ``touchdown_error_m`` (signed: touchdown - target), ``touchdown_rel_error`` (over the
  target), ``touchdown_x_m``, ``touchdown_y_m``, ``flight_time_s``, ``rest_m``,
  ``rest_error_m``, ``rest_rel_error`` (when followed to rest), ``bounces``,
  ``rhs_evaluations``; wall times: ``trial_wall_time_s``, ``plan_wall_time_s``,
  ``hop_wall_time_s`` (this row's real hop), ``wall_time_s`` (what the method costs: its
  trial, hops and planning), ``settle_wall_time_s``, ``task_wall_time_s`` (the whole task);
  ``worker``, ``finished_utc``.
- table ``studies``: the study file's text each time it was run, with the time.

A run is inserted once (``INSERT OR IGNORE`` on the id): a rerun, or two writers, never repeat it.
"""

from __future__ import annotations

import csv
import datetime
import json
import math
import os
import pathlib
import sqlite3
from collections.abc import Iterable
from typing import Any

from hop_sim.study.spec import StudyError

INPUT_COLUMNS = ("id", "study", "part", "idx", "terrain", "terrain_seed", "x_m", "y_m", "yaw_rad",
                 "overrides", "config")
OUTPUT_COLUMNS = ("ok", "error", "v_h_m_s", "theta_h_rad", "takeoff_time_s", "micro_contacts",
                  "vx_m_s", "vy_m_s", "vz_m_s", "takeoff_x_m", "takeoff_y_m", "takeoff_z_m",
                  "rhs_evaluations", "wall_time_s", "settle_wall_time_s", "worker", "finished_utc")
#: Outputs that depend on where and when a run ran, not on its inputs.
MACHINE_COLUMNS = ("wall_time_s", "settle_wall_time_s", "worker", "finished_utc")
CONTROL_INPUT_COLUMNS = INPUT_COLUMNS + ("method", "target_m", "heading_rad")
CONTROL_OUTPUT_COLUMNS = (
    "ok", "error", "planned_heading_rad", "wheel_pair", "omega_sign",
    "trial_v_h_m_s", "trial_theta_h_rad", "trial_k_m_s", "k_m_s", "theta_cal_rad", "g_m_s2",
    "beta_rad_s2", "predicted_v_h_m_s", "predicted_flight_time_s", "first_beta_rad_s2", "first_touchdown_m",
    "v_h_m_s", "theta_h_rad", "real_k_m_s", "takeoff_x_m", "takeoff_y_m", "takeoff_z_m",
    "touchdown_m", "touchdown_error_m", "touchdown_rel_error", "touchdown_x_m", "touchdown_y_m", "flight_time_s",
    "rest_m", "rest_error_m", "rest_rel_error", "bounces", "rhs_evaluations",
    "trial_wall_time_s", "plan_wall_time_s", "hop_wall_time_s", "wall_time_s", "settle_wall_time_s",
    "task_wall_time_s", "worker", "finished_utc")
_TEXT_COLUMNS = {"id", "study", "part", "terrain", "overrides", "config", "method", "error", "wheel_pair",
                 "worker", "finished_utc"}
_INTEGER_COLUMNS = {"idx", "terrain_seed", "ok", "bounces", "rhs_evaluations"}


def _column(name: str) -> str:
    kind = "TEXT" if name in _TEXT_COLUMNS else "INTEGER" if name in _INTEGER_COLUMNS else "REAL"
    return f"{name} {kind}" + (" PRIMARY KEY" if name == "id" else "")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id TEXT PRIMARY KEY, study TEXT NOT NULL, part TEXT NOT NULL, idx INTEGER NOT NULL,
    terrain TEXT NOT NULL, terrain_seed INTEGER NOT NULL, x_m REAL, y_m REAL, yaw_rad REAL,
    overrides TEXT NOT NULL, config TEXT NOT NULL,
    ok INTEGER NOT NULL, error TEXT, v_h_m_s REAL, theta_h_rad REAL, takeoff_time_s REAL,
    micro_contacts INTEGER, vx_m_s REAL, vy_m_s REAL, vz_m_s REAL,
    takeoff_x_m REAL, takeoff_y_m REAL, takeoff_z_m REAL,
    rhs_evaluations INTEGER, wall_time_s REAL, settle_wall_time_s REAL, worker TEXT, finished_utc TEXT
);
CREATE TABLE IF NOT EXISTS studies (name TEXT NOT NULL, text TEXT NOT NULL, started_utc TEXT NOT NULL);
""" + (f"CREATE TABLE IF NOT EXISTS control_runs ("
       f"{', '.join(_column(c) for c in CONTROL_INPUT_COLUMNS + CONTROL_OUTPUT_COLUMNS)});\n")


def prepare_output(out: str | pathlib.Path) -> pathlib.Path:
    """Create the output folder and prove it writable (a probe file), or ``StudyError``."""
    out = pathlib.Path(out)
    probe = out / f".write-probe-{os.getpid()}"
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise StudyError(f"--out {out}: output folder not writable ({exc.strerror or exc})") from None
    return out


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="milliseconds")


class ResultStore:
    """The results database of one output folder; a context manager."""

    def __init__(self, path: str | pathlib.Path) -> None:
        self.path = pathlib.Path(path)
        self._db = sqlite3.connect(self.path, timeout=30.0)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.executescript(_SCHEMA)
        self._db.commit()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._db.close()

    def record_study(self, study) -> None:
        self._db.execute("INSERT INTO studies VALUES (?, ?, ?)", (study.name, study.text, _now()))
        self._db.commit()

    def finished_ids(self) -> set[str]:
        return {row[0] for table in ("runs", "control_runs") for row in self._db.execute(f"SELECT id FROM {table}")}

    def add(self, study: str, run, outputs: dict[str, Any]) -> None:
        """Insert the row of ``run`` (a ``spec.Run`` of study ``study``) with its ``outputs`` and
        commit it."""
        values = {
            "id": run.id, "study": study, "part": run.part, "idx": run.index, "terrain": run.terrain,
            "terrain_seed": run.terrain_seed, "x_m": run.x_m, "y_m": run.y_m, "yaw_rad": run.yaw_rad,
            "overrides": json.dumps(run.overrides, sort_keys=True), "config": json.dumps(run.config, sort_keys=True),
        }
        if run.control is None:
            table, columns = "runs", INPUT_COLUMNS + OUTPUT_COLUMNS
        else:
            table, columns = "control_runs", CONTROL_INPUT_COLUMNS + CONTROL_OUTPUT_COLUMNS
            values.update(method=run.control["method"], target_m=run.control["target_m"],
                          heading_rad=run.control["heading_rad"])
        values.update({name: outputs.get(name) for name in columns if name not in values})
        values["ok"] = int(bool(outputs.get("ok")))
        values["finished_utc"] = values["finished_utc"] or _now()
        self._db.execute(f"INSERT OR IGNORE INTO {table} ({', '.join(columns)}) VALUES ({', '.join('?' * len(columns))})",
                         [values[c] for c in columns])
        self._db.commit()

    def rows(self, ids: Iterable[str] | None = None) -> list[dict[str, Any]]:
        """Rows as dicts (``overrides`` and ``config`` decoded), ordered by part and index;
        only those of ``ids`` if given."""
        rows = [dict(r) for r in self._db.execute("SELECT * FROM runs ORDER BY part, idx, id")]
        rows += [dict(r) for r in self._db.execute("SELECT * FROM control_runs ORDER BY part, idx, id")]
        if ids is not None:
            wanted = set(ids)
            rows = [r for r in rows if r["id"] in wanted]
        for r in rows:
            r["overrides"] = json.loads(r["overrides"])
            r["config"] = json.loads(r["config"])
            r["ok"] = bool(r["ok"])
        return rows


def export_control_csv(rows: list[dict[str, Any]], path: str | pathlib.Path) -> pathlib.Path:
    """Write the control rows of ``rows`` to ``path``: inputs (less the configuration JSON),
    then ``CONTROL_OUTPUT_COLUMNS``."""
    head = [c for c in CONTROL_INPUT_COLUMNS if c not in ("overrides", "config")]
    with pathlib.Path(path).open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(head + list(CONTROL_OUTPUT_COLUMNS))
        for r in rows:
            if "method" in r:
                writer.writerow([r[c] for c in head] + [int(r[c]) if c == "ok" else r[c] for c in CONTROL_OUTPUT_COLUMNS])
    return pathlib.Path(path)


def export_csv(rows: list[dict[str, Any]], path: str | pathlib.Path, keys: Iterable[str] = ()) -> pathlib.Path:
    """Write the take-off rows of ``rows`` to ``path``: the inputs, one column per config key of
    ``keys`` (the value in each run's configuration), the outputs with ``theta_h_deg`` beside
    ``theta_h_rad``, and the run's overrides as JSON. Control rows: ``export_control_csv``."""
    keys = list(keys)
    rows = [r for r in rows if "method" not in r]
    path = pathlib.Path(path)
    head = [c for c in INPUT_COLUMNS if c not in ("overrides", "config")]
    outputs = list(OUTPUT_COLUMNS)
    outputs.insert(outputs.index("theta_h_rad"), "theta_h_deg")
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(head + keys + outputs + ["overrides"])
        for r in rows:
            theta = r.get("theta_h_rad")
            extra = {"theta_h_deg": None if theta is None else math.degrees(theta)}
            writer.writerow([r[c] for c in head] + [r["config"].get(k) for k in keys]
                            + [extra[c] if c in extra else (int(r[c]) if c == "ok" else r[c]) for c in outputs]
                            + [json.dumps(r["overrides"], sort_keys=True)])
    return path


def load_rows(out: str | pathlib.Path, ids: Iterable[str]) -> list[dict[str, Any]]:
    """The rows of ``ids`` in ``out/results.sqlite`` (``ResultStore.rows``)."""
    with ResultStore(pathlib.Path(out) / "results.sqlite") as store:
        return store.rows(ids)
