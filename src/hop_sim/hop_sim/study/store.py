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
  ``worker`` (host:pid) and ``finished_utc``. A run of an ``analysis: sensitivity`` part (or of
  a friction sweep with model draws) adds its ``perturbation`` (``spot``, ``pose``, ``model``, 0 for the configured one, and the ground's
  ``tilt_x_rad``, ``tilt_y_rad``) and what holds the rover at its start (``sim.support``):
  ``support_rocks``, ``support_ground`` (1 on the ground plane), ``support_kind``,
  ``support_tilt_deg``, ``support_depth_m``; other runs leave these empty.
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
  ``worker``, ``finished_utc``; for ``model_rest`` the rest ensemble's ``predicted_rest_m``
  (median) and its 5-95 % band ``predicted_rest_low_m``, ``predicted_rest_high_m``; for a
  traverse (then ``ok``: it ran; ``error``: why it ended short of the goal) ``goal_x_m``,
  ``goal_y_m``, ``hops`` (trial hops included), ``trial_hops``, ``final_distance_m`` (from the
  goal), ``final_x_m``, ``final_y_m``. A file of an earlier version gets the columns added at
  its table's end when opened.
- table ``studies``: the study file's text each time it was run, with the time.

A run is inserted once (``INSERT OR IGNORE`` on the id): a rerun, or two writers, never repeat it.

An existing ``results.sqlite`` is used only if it is a regular file (not a link, a folder or a
pipe; nor are its ``-wal``, ``-shm`` and ``-journal`` files), SQLite reads it, it holds no table
but these three, each with the columns above, and (``check_results``, before a study's runs) its
pages pass SQLite's ``quick_check``; else ``StudyError`` names the file and what is wrong with
it, and the file is left as it was. The other outputs (``results.csv``, ``control.csv``,
``report.md``, ``summary.json``, ``figures/``) are written by ``hop_sim.files``: whole or not at
all, replacing a link at their name rather than writing through it.
"""

from __future__ import annotations

import contextlib
import csv
import datetime
import functools
import json
import math
import os
import pathlib
import sqlite3
import stat
from collections.abc import Iterable
from typing import Any

from hop_sim import files
from hop_sim.study.spec import StudyError

INPUT_COLUMNS = ("id", "study", "part", "idx", "terrain", "terrain_seed", "x_m", "y_m", "yaw_rad",
                 "overrides", "config")
OUTPUT_COLUMNS = ("ok", "error", "v_h_m_s", "theta_h_rad", "takeoff_time_s", "micro_contacts",
                  "vx_m_s", "vy_m_s", "vz_m_s", "takeoff_x_m", "takeoff_y_m", "takeoff_z_m",
                  "rhs_evaluations", "wall_time_s", "settle_wall_time_s", "worker", "finished_utc",
                  "spot", "pose", "model", "tilt_x_rad", "tilt_y_rad",
                  "support_rocks", "support_ground", "support_kind", "support_tilt_deg", "support_depth_m")
#: The inputs of a sensitivity run (``spec.Run.perturbation``), stored among the outputs.
PERTURBATION_COLUMNS = ("spot", "pose", "model", "tilt_x_rad", "tilt_y_rad")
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
    "task_wall_time_s", "worker", "finished_utc",
    "predicted_rest_m", "predicted_rest_low_m", "predicted_rest_high_m",
    "goal_x_m", "goal_y_m", "hops", "trial_hops", "final_distance_m", "final_x_m", "final_y_m")
_TEXT_COLUMNS = {"id", "study", "part", "terrain", "overrides", "config", "method", "error", "wheel_pair",
                 "worker", "finished_utc", "support_kind"}
_INTEGER_COLUMNS = {"idx", "terrain_seed", "ok", "bounces", "rhs_evaluations", "hops", "trial_hops", "micro_contacts",
                    "spot", "pose", "model", "support_rocks", "support_ground"}
_NOT_NULL = {"study", "part", "idx", "terrain", "terrain_seed", "overrides", "config", "ok"}


def _column(name: str, table: str = "control_runs") -> str:
    kind = "TEXT" if name in _TEXT_COLUMNS else "INTEGER" if name in _INTEGER_COLUMNS else "REAL"
    constraint = " PRIMARY KEY" if name == "id" else " NOT NULL" if table == "runs" and name in _NOT_NULL else ""
    return f"{name} {kind}{constraint}"


_SCHEMA = (f"CREATE TABLE IF NOT EXISTS runs ({', '.join(_column(c, 'runs') for c in INPUT_COLUMNS + OUTPUT_COLUMNS)});\n"
           "CREATE TABLE IF NOT EXISTS studies (name TEXT NOT NULL, text TEXT NOT NULL, started_utc TEXT NOT NULL);\n"
           f"CREATE TABLE IF NOT EXISTS control_runs ("
           f"{', '.join(_column(c) for c in CONTROL_INPUT_COLUMNS + CONTROL_OUTPUT_COLUMNS)});\n")
_TABLES = ("runs", "studies", "control_runs")


#: The files a study writes beside its database: each may be absent, a file or a link (replaced).
OUTPUT_FILES = ("results.csv", "control.csv", "report.md", "summary.json")
FIGURES = "figures"
DATABASE = "results.sqlite"
#: SQLite's companions of the database, written through whatever is at their names.
_COMPANIONS = ("-wal", "-shm", "-journal")
#: How many column names a message lists before "and N more".
_LISTED = 5


def prepare_output(out: str | os.PathLike) -> pathlib.Path:
    """Create the output folder, prove it writable (a temporary file), check what is already
    at the names the study writes and check its results database (``check_results``); the
    folder, or ``StudyError``. Nothing in the folder is changed but a new database."""
    if os.fspath(out) == "":
        raise StudyError("--out '': an empty path; give the output folder")
    out = pathlib.Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        files.probe_folder(out)
    except FileExistsError:
        raise StudyError(f"--out {out}: exists and is not a folder") from None
    except (OSError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise StudyError(f"--out {out}: output folder not writable ({reason})") from None
    for name in OUTPUT_FILES:
        mode = _mode(out / name)
        if mode is not None and stat.S_ISDIR(mode):
            raise StudyError(f"{out / name}: is a folder; the study writes a file there")
    mode = _mode(out / FIGURES)
    if mode is not None and stat.S_ISLNK(mode):
        raise StudyError(f"{out / FIGURES}: is a symbolic link; the study writes its figures into a real folder there")
    if mode is not None and not stat.S_ISDIR(mode):
        raise StudyError(f"{out / FIGURES}: is not a folder; the study writes its figures into a folder there")
    check_results(out / DATABASE)
    return out


def _mode(path: pathlib.Path) -> int | None:
    """``path``'s own mode (a link's, not its target's), None when nothing is there."""
    try:
        return path.lstat().st_mode
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise StudyError(f"{path}: cannot be read ({exc.strerror})") from None


def _check_file(path: pathlib.Path) -> None:
    """The database and its companions are regular files, where they exist."""
    for name in (path, *(path.with_name(path.name + suffix) for suffix in _COMPANIONS)):
        mode = _mode(name)
        if mode is None or stat.S_ISREG(mode):
            continue
        if stat.S_ISLNK(mode):
            raise StudyError(f"{name}: is a symbolic link; the results database must be a regular file "
                             "in the output folder")
        if stat.S_ISDIR(mode):
            raise StudyError(f"{name}: is a folder, not a results database")
        raise StudyError(f"{name}: not a regular file; the results database must be one")


def _listed(names: list[str]) -> str:
    more = f" and {len(names) - _LISTED} more" if len(names) > _LISTED else ""
    return ", ".join(names[:_LISTED]) + more


@functools.cache
def _expected_columns() -> dict[str, list[tuple[str, str, int]]]:
    """(name, type, primary key) of each table's columns, as ``_SCHEMA`` makes them."""
    with contextlib.closing(sqlite3.connect(":memory:")) as db:
        db.executescript(_SCHEMA)
        return {table: _columns(db, table) for table in _TABLES}


def _columns(db: sqlite3.Connection, table: str) -> list[tuple[str, str, int]]:
    return [(row[1], row[2].upper(), row[5]) for row in db.execute(f"PRAGMA table_info({table})")]


def _check_schema(db: sqlite3.Connection, path: pathlib.Path) -> None:
    """No object of another program; our tables (those there) with our columns."""
    objects = db.execute("SELECT type, name FROM sqlite_master WHERE name NOT LIKE 'sqlite_%'").fetchall()
    foreign = sorted(name for kind, name in objects if not (kind == "table" and name in _TABLES))
    if foreign:
        raise StudyError(f"{path}: holds tables of another program ({_listed(foreign)}), not a study's results")
    expected = _expected_columns()
    for _kind, table in objects:
        have = _columns(db, table)
        if have == expected[table]:
            continue
        if have == expected[table][:len(have)]:
            # A file of an earlier version, whose table ends where today's adds columns: add them.
            for name, kind, _key in expected[table][len(have):]:
                db.execute(f"ALTER TABLE {table} ADD COLUMN {name} {kind}")
            continue
        names, wanted = [c[0] for c in have], [c[0] for c in expected[table]]
        missing = [n for n in wanted if n not in names]
        extra = [n for n in names if n not in wanted]
        what = "; ".join(part for part in (missing and f"missing: {_listed(missing)}",
                                           extra and f"unexpected: {_listed(extra)}") if part)
        raise StudyError(f"{path}: table {table} has other columns than a study's "
                         f"({what or 'other types or keys'})")


def check_results(path: str | os.PathLike) -> None:
    """Open (or create) the results database ``path`` as a study would, with SQLite's
    ``quick_check`` of every page too: ``StudyError`` if it cannot be used (module docstring)."""
    ResultStore(path, verify=True).close()


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="milliseconds")


class ResultStore:
    """The results database of one output folder; a context manager."""

    def __init__(self, path: str | os.PathLike, *, verify: bool = False) -> None:
        """Open ``path`` (created if absent), its kind and schema checked, and with ``verify``
        its pages; ``StudyError`` if it cannot be used, the file left as it was."""
        self.path = pathlib.Path(path)
        _check_file(self.path)
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0)
        except sqlite3.Error as exc:
            raise StudyError(f"{self.path}: cannot open the results database ({exc})") from None
        try:
            self._open(verify)
        except sqlite3.OperationalError as exc:
            self._db.close()
            raise StudyError(f"{self.path}: cannot use the results database ({exc})") from None
        except sqlite3.DatabaseError as exc:
            self._db.close()
            raise StudyError(f"{self.path}: not a readable SQLite database ({exc})") from None
        except BaseException:
            self._db.close()
            raise

    def _open(self, verify: bool) -> None:
        self._db.row_factory = sqlite3.Row
        _check_schema(self._db, self.path)
        if verify:
            problem = self._db.execute("PRAGMA quick_check(1)").fetchone()[0]
            if problem != "ok":
                # SQLite's report: a "*** in database main ***" heading, then a line per problem.
                first = next((line for line in problem.splitlines() if not line.startswith("***")), problem)
                raise StudyError(f"{self.path}: not a readable SQLite database (damaged: {first.strip()})")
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
            values.update(run.perturbation or {})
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
    with files.replacing(path, newline="") as handle:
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
    with files.replacing(path, newline="") as handle:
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
    with ResultStore(pathlib.Path(out) / DATABASE) as store:
        return store.rows(ids)
