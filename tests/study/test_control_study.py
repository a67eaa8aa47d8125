"""The control study (issue 7): the trial-hop strategy played on the simulation, its study
rows, resuming, and the study file's validation."""

import math
import pathlib
import sqlite3

import pytest

from hop_sim import cli, config, scenario
from hop_sim.control import strategy
from hop_sim.study import runner, store, tasks
from hop_sim.study.spec import StudyError, load_study

ROOT = pathlib.Path(__file__).resolve().parents[2]
STUDIES = ROOT / "config" / "studies"
TAKEOFF_YAML = ROOT / "config" / "takeoff.yaml"


def _flat_play(targets, methods=("paper", "repeated")):
    """The strategy on flat ground in the paper's uniform gravity, hopping along +x."""
    built = scenario.build(config.load(TAKEOFF_YAML, []))
    settings = strategy.Settings(g_m_s2=1.0e-4, omega_f0_rad_s=built.config["brake.omega_f0_rad_s"],
                                 t_c_s=built.config["brake.t_c_s"])
    trial, outcomes = strategy.play(built.simulation, built.start_state(), 0.0, targets, methods, settings)
    return trial, {(o.target_m, o.method): o for o in outcomes}


def _error(outcome) -> float:
    return (outcome.hop.result.touchdown.distance_m - outcome.target_m) / outcome.target_m


def test_paper_strategy_lands_a_2m_hop_on_flat_ground_within_6_percent_short():
    trial, by = _flat_play([2.0], ("paper",))
    paper = by[(2.0, "paper")]
    # The trial at 20 rad/s^2 calibrates k = 3.243e-4 m s, theta_h = 65.77 deg; eq. 31 asks for
    # beta = 50.41 rad/s^2, and the first touchdown is 1.907 m away: -4.6%. Short because v_h
    # grows less than beta (k 2% lower at 50 rad/s^2) and the cube's corner touches down while
    # its centre of mass is still above its take-off height.
    assert trial.result.takeoff.v_h_m_s / 20.0 == pytest.approx(3.243e-4, rel=1e-3)
    assert paper.plan.beta_rad_s2 == pytest.approx(50.41, rel=1e-3)
    assert -0.06 < _error(paper) < -0.03
    assert paper.hop.result.takeoff.theta_h_rad == pytest.approx(trial.result.takeoff.theta_h_rad, abs=math.radians(0.05))


def test_repeated_calibration_lands_closer_than_the_single_one_on_flat_ground():
    _, by = _flat_play([0.5, 2.0, 5.0])
    # Measured: paper -4.7 / -4.6 / -7.3%, repeated -3.8 / -0.4 / -0.5%: the second hop's k is
    # measured at nearly its own beta; what is left is the touchdown geometry.
    for target in (0.5, 2.0, 5.0):
        paper, repeated = by[(target, "paper")], by[(target, "repeated")]
        assert repeated.first is paper.hop   # the refinement uses the paper's real hop itself
        assert repeated.calibration.k_m_s == pytest.approx(paper.hop.result.takeoff.v_h_m_s / paper.plan.beta_rad_s2)
        assert abs(_error(repeated)) < abs(_error(paper)), target
    assert abs(_error(by[(2.0, "repeated")])) < 0.02


def _control_task(tmp_path, part: str):
    """The runs of a one-part control study (``part``: the part's lines after its analysis)
    and the rows the study worker gives them, in order."""
    path = tmp_path / "rock.yaml"
    path.write_text(f"name: rock\nconfig: {TAKEOFF_YAML}\nparts:\n  - name: r\n    analysis: control\n{part}")
    runs = list(load_study(path).runs)
    return runs, tasks.execute_task(runs)


def test_a_rock_start_hops_to_first_touchdown_through_the_study_worker(tmp_path):
    # One task on the 1-2 cm rocks: settle, trial, paper hop to first touchdown (the flight
    # search asks the rock gap far below the ground at the end of its window).
    _runs, (row,) = _control_task(tmp_path, "    terrains: [rocks_1_2cm]\n    positions: [[0.3, -0.4]]\n"
                                  "    control: {targets_m: [1.0], methods: [paper], headings_rad: [0.0]}\n")
    assert row["ok"], row["error"]
    assert 0.7 < row["touchdown_m"] < 1.3 and row["touchdown_rel_error"] == pytest.approx(row["touchdown_m"] - 1.0)
    assert row["trial_k_m_s"] == pytest.approx(row["k_m_s"]) and row["bounces"] == 1


def test_the_flat_baseline_calibrates_on_flat_ground_by_the_pair_that_hops_there(tmp_path):
    # At this 11-12 cm start the rover rests on a face whose pair for the heading is z: on flat
    # ground, upright, the z axis is vertical and braking it only turns the rover (the trial
    # stalled at t = 198 s and took every method's runs with it). The flat-ground trial brakes
    # the pair that hops along the heading there; by the cube's symmetry each gives the k of
    # the +x hop (3.243e-4 m s, the test above).
    runs, rows = _control_task(
        tmp_path, "    terrains: [rocks_11_12cm]\n    seeds: [1]\n    positions: [[0.04369648111293312, -0.5058649636379237]]\n"
        "    control: {targets_m: [1.0], methods: [flat, paper], headings_rad: [1.6604033926692399]}\n")
    assert [row["ok"] for row in rows] == [True, True], [row["error"] for row in rows]
    flat_row = next(row for run, row in zip(runs, rows) if run.control["method"] == "flat")
    assert flat_row["wheel_pair"] == "z"
    assert flat_row["k_m_s"] == pytest.approx(3.243e-4, rel=1e-3)
    settings = strategy.Settings(g_m_s2=1.0e-4)
    cfg = config.load(TAKEOFF_YAML, [])
    ks = [tasks._flat_calibration(cfg, heading, settings).k_m_s for heading in (0.0, 0.5 * math.pi, math.pi, -2.0)]
    assert ks == pytest.approx([ks[0]] * 4, rel=1e-9)


def test_on_ryugus_equator_the_shooting_planner_lands_closer_than_eq_31_in_the_full_simulation(tmp_path):
    # The same settled start and trial hop, two real rigid-body hops east (take-off, integrated
    # flight in Ryugu's spinning point-mass field, touchdown): eq. 31 overshoots (centrifugal
    # lift and Coriolis; measured +9.52%), the shooting planner is left with the take-off
    # model's shortfall (measured -5.49%; docs/control.md).
    text = (f"name: ryugu\nconfig: {TAKEOFF_YAML}\nparts:\n  - name: r\n    analysis: control\n"
            "    terrains: [flat]\n"
            "    set: {gravity.model: point_mass, gravity.body: ryugu, gravity.latitude_deg: 0.0}\n"
            "    control: {targets_m: [2.0], methods: [paper, shooting], headings_rad: [0.0], follow: touchdown}\n")
    path = tmp_path / "ryugu.yaml"
    path.write_text(text)
    rows = {r.control["method"]: row for r, row in zip(load_study(path).runs,
                                                        tasks.execute_task(list(load_study(path).runs)))}
    assert all(row["ok"] for row in rows.values()), [row["error"] for row in rows.values()]
    paper, shooting = rows["paper"]["touchdown_rel_error"], rows["shooting"]["touchdown_rel_error"]
    print(f"Ryugu equator, 2 m east: eq. 31 {paper:+.2%}, shooting {shooting:+.2%}")
    assert paper > 0.08 and abs(shooting) < abs(paper)


def _write(tmp_path: pathlib.Path, control: str, extra: str = "") -> pathlib.Path:
    path = tmp_path / "c.yaml"
    path.write_text(f"name: c\nconfig: {TAKEOFF_YAML}\nparts:\n  - name: p\n    analysis: control\n"
                    f"    terrains: [flat]\n{extra}    control: {control}\n")
    return path


def test_control_study_rows_have_the_stated_columns_and_a_rerun_skips_them(tmp_path):
    path = _write(tmp_path, "{targets_m: [1.0, 2.0], methods: [flat, paper, repeated], headings_rad: [0.0]}")
    spec = load_study(path)
    assert len(spec.runs) == 6 and len({r.task for r in spec.runs}) == 1
    out = store.prepare_output(tmp_path / "out")
    first = runner.run_study(spec, out, workers=1)
    assert (first.total, first.finished, first.failed, first.lost) == (6, 6, 0, 0)
    with sqlite3.connect(out / "results.sqlite") as con:
        columns = [c[1] for c in con.execute("PRAGMA table_info(control_runs)")]
    assert tuple(columns) == store.CONTROL_INPUT_COLUMNS + store.CONTROL_OUTPUT_COLUMNS
    with store.ResultStore(out / "results.sqlite") as db:
        rows = db.rows()
    assert sorted(r["id"] for r in rows) == sorted(r.id for r in spec.runs)
    for r in rows:
        assert r["ok"] and r["error"] is None
        for key in ("target_m", "heading_rad", "method", "touchdown_m", "touchdown_error_m", "touchdown_rel_error",
                    "beta_rad_s2", "k_m_s", "trial_theta_h_rad", "theta_h_rad", "trial_v_h_m_s", "v_h_m_s",
                    "wall_time_s", "hop_wall_time_s"):
            assert r[key] is not None, key
        assert r["touchdown_error_m"] == pytest.approx(r["touchdown_m"] - r["target_m"])
        assert r["rest_m"] is None   # followed to first touchdown only
    # On flat ground the flat-ground calibration is the trial's: the same beta, the same hop.
    by = {(r["target_m"], r["method"]): r for r in rows}
    assert by[(2.0, "flat")]["beta_rad_s2"] == by[(2.0, "paper")]["beta_rad_s2"]
    again = runner.run_study(spec, out, workers=1)
    assert (again.skipped, again.finished) == (6, 0)


@pytest.mark.parametrize("control, extra, words", [
    ("{targets_m: [1.0], colour: red}", "", "unknown key 'colour'"),
    ("{targets_m: []}", "", "targets_m: must be a non-empty list"),
    ("{targets_m: [1.0, -2.0]}", "", "must be distinct distances > 0"),
    ("{targets_m: [1.0], methods: [paper, oracle]}", "", "unknown method 'oracle'"),
    ("{targets_m: [1.0], follow: apex}", "", "follow = 'apex'"),
    ("{targets_m: [1.0], headings_rad: north}", "", "headings_rad = 'north'"),
    ("{targets_m: [1.0], beta_trial_rad_s2: 0}", "", "beta_trial_rad_s2 = 0.0: must be > 0"),
    ("{targets_m: [1.0]}", "    grid: {brake.beta_rad_s2: [20.0, 40.0]}\n", "chosen by the controller"),
    ("{targets_m: [1.0], methods: [model_rest]}", "", "model_rest aims at the rest point, so it needs follow: rest"),
    ("{targets_m: [1.0], traverse: {tolerance_m: 0}}", "", "traverse.tolerance_m = 0.0: must be > 0"),
    ("{targets_m: [1.0], traverse: {max_hops: 2.5}}", "", "traverse.max_hops = 2.5: must be an integer >= 1"),
    ("{targets_m: [1.0], traverse: {hops: 3}}", "", "unknown key 'hops'"),
    ("{targets_m: [1.0], methods: [repeated], traverse: {}}", "", "method 'repeated' does not traverse"),
])
def test_bad_control_block_is_a_one_line_error_before_any_run(tmp_path, capsys, control, extra, words):
    out = tmp_path / "out"
    assert cli.main(["study", str(_write(tmp_path, control, extra)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hop: ") and words in err, err
    assert not out.exists()


def test_control_block_and_analysis_come_together(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("name: c\nparts:\n  - name: p\n    analysis: control\n    terrains: [flat]\n")
    with pytest.raises(StudyError, match="needs a control block"):
        load_study(path)
    path.write_text("name: c\nparts:\n  - name: p\n    analysis: positions\n    terrains: [flat]\n"
                    "    positions: {random: 2}\n    control: {targets_m: [1.0]}\n")
    with pytest.raises(StudyError, match="only for analysis: control"):
        load_study(path)


@pytest.mark.parametrize("name, methods", [("control", {"flat", "paper", "repeated", "shooting", "model"}),
                                           ("control_full", {"flat", "paper", "repeated", "shooting"})])
def test_shipped_control_studies_are_valid(name, methods):
    s = load_study(STUDIES / f"{name}.yaml")
    assert s.name == name and all(p.analysis == "control" for p in s.parts)
    targets = {r.control["target_m"] for r in s.runs}
    assert min(targets) == 0.5 and max(targets) == 10.0
    assert {r.control["method"] for r in s.runs} == methods
    assert {"flat", "rocks_1_2cm", "rocks_11_12cm"} <= {r.terrain for r in s.runs}
    assert all(r.control["beta_trial_rad_s2"] == 20.0 for r in s.runs)


def test_a_traverse_part_runs_one_traverse_per_run_and_reports_it(tmp_path):
    # Flat ground, goals 2 m and 3 m along +x, within 0.5 m, at most 6 hops, paper and model:
    # each run is one traverse (its own task); its row says where it ended and in how many hops.
    path = _write(tmp_path, "{targets_m: [2.0, 3.0], methods: [paper, model], headings_rad: [0.0], "
                            "traverse: {tolerance_m: 0.5, max_hops: 6}}")
    spec = load_study(path)
    assert len(spec.runs) == 4 and len({r.task for r in spec.runs}) == 4
    assert all(r.control["follow"] == "rest" and r.control["max_hops"] == 6 for r in spec.runs)
    out = store.prepare_output(tmp_path / "out")
    outcome = runner.run_study(spec, out, workers=1)
    assert (outcome.finished, outcome.failed) == (4, 0)
    with store.ResultStore(out / "results.sqlite") as db:
        rows = db.rows()
    for r in rows:
        assert r["ok"] and r["goal_x_m"] == pytest.approx(r["target_m"]) and abs(r["goal_y_m"]) < 1e-12
        assert 1 <= r["trial_hops"] < r["hops"] <= 6
        assert r["final_distance_m"] == pytest.approx(math.hypot(r["final_x_m"] - r["goal_x_m"], r["final_y_m"]))
        assert (r["final_distance_m"] <= 0.5) == (r["error"] is None), r["error"]
    from hop_sim.report import control as control_report
    report = control_report.control(spec.parts[0], rows, tmp_path / "figures")
    cells = report.numbers["traverse"]["all"]
    assert {m: cells[m]["traverses"] for m in cells} == {"paper": 2, "model": 2}
    assert all(cells[m]["reached"] == sum(r["final_distance_m"] <= 0.5 for r in rows if r["method"] == m)
               for m in cells)
    assert any("| all | model | 2 |" in line for line in report.lines)


def test_a_results_file_of_an_earlier_version_gets_the_new_columns(tmp_path):
    # A control_runs table that ends before today's last columns (as an older file has it) is
    # opened: the columns are added at its end, the rows it held are kept.
    path = tmp_path / "results.sqlite"
    with store.ResultStore(path):
        pass
    with sqlite3.connect(path) as con:
        con.execute("INSERT INTO studies (name, text, started_utc) VALUES ('old', 'x', 'then')")
        for name in reversed(store.CONTROL_OUTPUT_COLUMNS[-10:]):
            con.execute(f"ALTER TABLE control_runs DROP COLUMN {name}")
    with store.ResultStore(path) as db:
        assert db is not None
    with sqlite3.connect(path) as con:
        columns = tuple(c[1] for c in con.execute("PRAGMA table_info(control_runs)"))
        assert con.execute("SELECT COUNT(*) FROM studies").fetchone()[0] == 1
    assert columns == store.CONTROL_INPUT_COLUMNS + store.CONTROL_OUTPUT_COLUMNS


def test_shipped_traverse_and_rest_studies_are_valid():
    traverse, rest = load_study(STUDIES / "traverse.yaml"), load_study(STUDIES / "rest.yaml")
    assert len(traverse.runs) == 126 and all(p.control.traverse == (0.5, 10) for p in traverse.parts)
    assert {r.control["target_m"] for r in traverse.runs} == {2.0, 5.0, 10.0}
    assert len({r.terrain for r in traverse.runs}) == 7
    assert len(rest.runs) == 72 and all(r.control["follow"] == "rest" for r in rest.runs)
    assert {r.control["method"] for r in rest.runs} == {"paper", "model", "model_rest"}
