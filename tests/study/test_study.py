"""Studies (SPEC §5): the paper's statistics, study files, the runner on Dask, resuming, reports."""

import dataclasses
import io
import json
import math
import os
import pathlib
import signal
import socket
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest
from scipy import stats

from hop_sim import cli, config, scenario
from hop_sim.report.analyze import analyze
from hop_sim.report.paper import PAPER_TABLE2
from hop_sim.report.part import rock_size_cm, terrain_label
from hop_sim.report.stats import (
    anova_from_summary,
    group_stats,
    one_way_anova,
    proportional_fit,
    spearman,
    strictly_monotonic,
    tukey_fences,
)
from hop_sim.study import runner, store, tasks
from hop_sim.study.spec import Study, load_study

ROOT = pathlib.Path(__file__).resolve().parents[2]
STUDIES = ROOT / "config" / "studies"
HOP = ROOT / "ros2_ws" / "install" / "hop_sim" / "lib" / "hop_sim" / "hop"
TAKEOFF_YAML = ROOT / "config" / "takeoff.yaml"
# Row fields that depend on where and when a run ran, not on its inputs.
MACHINE = set(store.MACHINE_COLUMNS)


def _hop_study(processes, *args: str) -> subprocess.Popen:
    return processes.start([str(HOP), "study", *args], env=dict(os.environ))


def _finish(proc: subprocess.Popen, timeout: float = 120.0) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def _rows(out: pathlib.Path) -> list[dict]:
    with store.ResultStore(out / "results.sqlite") as db:
        return db.rows()


def _count(db: pathlib.Path) -> int:
    try:
        with sqlite3.connect(db, timeout=5.0) as con:
            return con.execute("SELECT count(*) FROM runs").fetchone()[0]
    except sqlite3.OperationalError:  # not created yet
        return 0


# --- statistics against hand-computed and scipy references -----------------------------------

def test_range_without_outliers_uses_tukey_fences_at_1_5_iqr():
    values = [1, 2, 3, 4, 5, 6, 7, 8, 9, 100]
    # numpy's linear quartiles: Q1 = 3.25, Q3 = 7.75, IQR = 4.5 -> fences -3.5 and 14.5.
    assert tukey_fences(values) == pytest.approx((-3.5, 14.5))
    g = group_stats("g", values)
    assert (g.n, g.outliers) == (10, 1)
    assert g.range_without_outliers == pytest.approx(8.0)
    assert g.mean == pytest.approx(14.5)


def test_group_standard_deviation_is_the_sample_one():
    # sum of squared deviations from the mean 5 is 32; the sample variance is 32 / 7.
    g = group_stats("g", [2, 4, 4, 4, 5, 5, 7, 9])
    assert g.std == pytest.approx(math.sqrt(32 / 7), rel=1e-12)
    # Q1 = 4, Q3 = 5.5: fences 1.75 and 7.75 leave out 9, so the range is 7 - 2.
    assert (g.range_without_outliers, g.outliers) == (pytest.approx(5.0), 1)


def test_one_way_anova_matches_hand_computed_sums_and_scipy():
    groups = [[1, 2, 3], [4, 5, 6], [7, 8, 9]]
    # Means 2, 5, 8; grand mean 5: SS_b = 3 (9 + 0 + 9) = 54, SS_w = 3 x 2 = 6, F = (54/2) / (6/6) = 27.
    a = one_way_anova(groups)
    assert (a.ss_b, a.ss_w, a.df_b, a.df_w) == (pytest.approx(54.0), pytest.approx(6.0), 2, 6)
    assert a.f == pytest.approx(27.0)
    assert a.eta2 == pytest.approx(0.9)
    ref = stats.f_oneway(*groups)
    assert a.f == pytest.approx(ref.statistic, rel=1e-12)
    assert a.p == pytest.approx(ref.pvalue, rel=1e-12)
    assert a.p == pytest.approx(stats.f.sf(27.0, 2, 6), rel=1e-12)


def test_anova_from_summary_statistics_equals_anova_of_the_data():
    rng = np.random.default_rng(3)
    groups = [rng.normal(m, s, n) for m, s, n in ((1.0, 0.5, 30), (1.3, 0.7, 45), (0.8, 0.4, 25), (1.1, 0.6, 60))]
    raw = one_way_anova(groups)
    summary = anova_from_summary([g.mean() for g in groups], [g.std(ddof=1) for g in groups],
                                          [len(g) for g in groups])
    for name in ("ss_b", "ss_w", "f", "p", "eta2", "grand_mean"):
        assert getattr(summary, name) == pytest.approx(getattr(raw, name), rel=1e-10), name
    assert (summary.df_b, summary.df_w) == (3, 156)


def test_anova_from_the_papers_table2_reproduces_its_f_p_and_eta2():
    t = PAPER_TABLE2
    a = anova_from_summary([v[0] for v in t.values()], [v[1] for v in t.values()], [100] * 6)
    assert (a.groups, a.n_total, a.df_b, a.df_w) == (6, 600, 5, 594)
    assert a.grand_mean == pytest.approx(0.0147, abs=5e-5)
    assert a.ss_b == pytest.approx(0.0115, rel=0.01)
    assert a.ss_w == pytest.approx(0.0437, rel=0.01)
    assert a.ms_b == pytest.approx(2.29e-3, rel=0.01)
    assert a.ms_w == pytest.approx(7.36e-5, rel=0.01)
    assert a.f == pytest.approx(31.10, rel=0.01)
    assert a.eta2 == pytest.approx(0.208, abs=0.005)
    assert -28.0 < math.log10(a.p) < -27.0
    assert a.p == pytest.approx(3.51e-28, rel=0.1)


def test_proportional_fit_gives_k_and_r2_by_hand():
    k, r2 = proportional_fit([1, 2, 3], [2, 4, 7])
    # k = sum x y / sum x^2 = 31/14; residuals -3/14, -6/14, 5/14; SS_tot about the mean 13/3 = 38/3.
    assert k == pytest.approx(31 / 14)
    assert r2 == pytest.approx(1 - (70 / 196) / (38 / 3))
    assert proportional_fit([1, 2, 4], [3, 6, 12]) == pytest.approx((3.0, 1.0))


def test_monotonic_and_spearman_helpers():
    assert strictly_monotonic([1, 2, 5]) and strictly_monotonic([3, 1, 0])
    assert not strictly_monotonic([1, 3, 2])
    assert spearman([1, 2, 3, 4], [1, 3, 2, 4]) == pytest.approx(0.8)
    assert math.isnan(spearman([1, 2, 3], [5, 5, 5]))


# --- study files --------------------------------------------------------------------------

def test_paper_study_is_spec_5_exactly():
    paper = load_study(STUDIES / "paper.yaml")
    rocks = ["rocks_1_2cm", "rocks_3_4cm", "rocks_5_6cm", "rocks_7_8cm", "rocks_9_10cm", "rocks_11_12cm"]
    mus = [round(0.15 + 0.1 * i, 2) for i in range(13)]
    assert len(paper.runs) == 678 and len({r.id for r in paper.runs}) == 678
    sweep = [r for r in paper.runs if r.part == "friction_sweep"]
    mc = [r for r in paper.runs if r.part == "monte_carlo"]
    assert sorted({r.terrain for r in sweep}) == sorted(rocks) == sorted({r.terrain for r in mc})
    assert sorted({r.config["contact.friction_mu"] for r in sweep}) == mus
    assert all((r.x_m, r.y_m) == (0.0, 0.0) for r in sweep)
    assert len(mc) == 600 and {r.config["contact.friction_mu"] for r in mc} == {0.75}
    for preset in rocks:
        xy = {(r.x_m, r.y_m) for r in mc if r.terrain == preset}
        assert len(xy) == 100
        assert max(max(abs(x), abs(y)) for x, y in xy) <= 1.0 - 0.25
    first = {(r.x_m, r.y_m) for r in mc if r.terrain == rocks[0]}
    assert first.isdisjoint({(r.x_m, r.y_m) for r in mc if r.terrain == rocks[1]})
    cfg = mc[0].config
    assert (cfg["brake.pair"], cfg["brake.beta_rad_s2"], cfg["brake.t_c_s"], cfg["gravity.g_m_s2"]) == ("y", 104.72, 0.05, 1e-4)
    assert cfg["brake.omega_f0_rad_s"] == pytest.approx(5000 * 2 * math.pi / 60)
    assert [r.id for r in load_study(STUDIES / "paper.yaml").runs] == [r.id for r in paper.runs]


@pytest.mark.parametrize("name", ["brake_duration", "beta", "youngs_modulus", "friction", "smoke"])
def test_shipped_study_files_are_valid(name):
    s = load_study(STUDIES / f"{name}.yaml")
    assert s.name == name and 0 < len(s.runs) <= 30


def _write(tmp_path: pathlib.Path, text: str) -> pathlib.Path:
    path = tmp_path / "s.yaml"
    path.write_text(text.replace("TAKEOFF", str(TAKEOFF_YAML)))
    return path


GOOD_PART = "  - name: p\n    terrains: [flat]\n    grid: {contact.friction_mu: [0.5]}\n"


@pytest.mark.parametrize("text, words", [
    ("name: s\ncolour: red\nparts:\n" + GOOD_PART, "unknown key 'colour'"),
    ("name: s\nparts:\n  - name: p\n    terrains: [flat]\n    grids: {contact.friction_mu: [0.5]}\n", "unknown key 'grids'"),
    ("name: s\nparts:\n  - name: p\n    terrains: [flat]\n    grid: {contact.frictoin_mu: [0.5]}\n", "unknown configuration key"),
    ("name: s\nbase: {rover.mass: 3}\nparts:\n" + GOOD_PART, "rover.mass: unknown configuration key"),
    ("name: s\nparts:\n  - name: p\n    terrains: [flat]\n    grid: {}\n", "grid: empty"),
    ("name: s\nparts:\n  - name: p\n    terrains: [flat]\n    grid: {brake.t_c_s: []}\n", "brake.t_c_s: empty"),
    ("name: s\nparts:\n  - name: p\n    terrains: [rocks_13_14cm]\n    grid: {contact.friction_mu: [0.5]}\n", "unknown preset 'rocks_13_14cm'"),
    ("name: s\nparts: []\n", "parts: must be a non-empty list"),
    ("name: s\nparts:\n  - name: p\n    terrains: [flat]\n    grid: {contact.friction_mu: [-1]}\n", "friction_mu"),
    ("name: s\nparts:\n  - name: p\n    analysis: positions\n    terrains: [rocks_5_6cm]\n"
     "    positions: {random: 5, margin_m: 0.05}\n", "hull radius"),
    ("name: s\nparts:\n  - name: p\n    terrains: [flat]\n    grid: {terrain.preset: [flat]}\n", "set by terrains"),
    ("name: s\nconfig: TAKEOFF\nparts:\n  - name: p\n    analysis: sweep\n    terrains: [flat]\n"
     "    grid: {contact.friction_mu: [0.5], brake.t_c_s: [0.05]}\n", "exactly one config key"),
    ("name: s\nparts:\n  - name: p\n    terrains: [flat]\n    grid: {brake.beta_rad_s2: [20, 20.0]}\n", "same inputs"),
    ("name: [s]\nparts:\n" + GOOD_PART, "name"),
    ("name: s\nparts:\n  - name: p\n    terrains: [flat]\n    grid: {contact.friction_mu: [0.5]\n", "not valid YAML"),
])
def test_bad_study_file_is_a_one_line_error_with_exit_code_2_before_any_run(tmp_path, capsys, text, words):
    path = _write(tmp_path, text)
    out = tmp_path / "out"
    assert cli.main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hop: ") and words in err, err
    assert not out.exists()


def test_unwritable_output_folder_is_a_one_line_error_with_exit_code_2(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert cli.main(["study", str(STUDIES / "smoke.yaml"), "--out", str(blocker / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not writable" in err


def test_unreachable_scheduler_is_a_one_line_error_with_exit_code_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT_S", 2.0)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]   # bound, not listening: nothing answers there
        code = cli.main(["study", str(STUDIES / "smoke.yaml"), "--out", str(tmp_path), "--scheduler",
                         f"tcp://127.0.0.1:{port}"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "cannot reach a Dask scheduler" in err


def test_progress_bar_shows_count_rate_and_eta():
    stream = io.StringIO()
    bar = runner.Progress(10, stream=stream)
    for _ in range(10):
        bar.update(True)
    lines = stream.getvalue().splitlines()
    assert 1 <= len(lines) <= 11
    assert "10/10 (100%)" in lines[-1] and "ETA" in lines[-1] and "runs/s" in lines[-1]


# --- running -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def local_smoke(tmp_path_factory):
    """The smoke study run by `hop study` on the default local cluster (2 workers)."""
    out = tmp_path_factory.mktemp("smoke_local")
    proc = subprocess.run([str(HOP), "study", str(STUDIES / "smoke.yaml"), "--out", str(out), "--workers", "2", "--json"],
                          capture_output=True, text=True, timeout=180, start_new_session=True)
    return out, proc


def test_smoke_study_runs_stores_exports_and_reports(local_smoke):
    out, proc = local_smoke
    assert proc.returncode == 0, proc.stderr
    assert "ETA" not in proc.stderr   # --json: no progress bar
    summary = json.loads(proc.stdout)
    assert (summary["runs"], summary["finished"], summary["failed"], summary["lost"]) == (7, 7, 0, 0)
    assert summary["takeoffs_per_s"] > 0
    rows = _rows(out)
    spec = load_study(STUDIES / "smoke.yaml")
    assert sorted(r["id"] for r in rows) == sorted(r.id for r in spec.runs)
    assert all(r["ok"] and r["error"] is None and r["rhs_evaluations"] > 0 and r["wall_time_s"] > 0 for r in rows)
    csv_lines = (out / "results.csv").read_text().splitlines()
    assert len(csv_lines) == 8 and "contact.friction_mu" in csv_lines[0] and "theta_h_deg" in csv_lines[0]
    report = (out / "report.md").read_text()
    for name in ("friction_theta_vs_mu", "friction_vh_vs_mu", "beta_sweep", "positions_vh_box", "positions_theta_box"):
        assert f"](figures/{name}.png)" in report
        assert (out / "figures" / f"{name}.png").stat().st_size > 0 and (out / "figures" / f"{name}.svg").exists()
    assert "31.14" in report and "paper as printed" in report   # the paper's arithmetic beside ours


def test_study_runs_are_the_same_take_offs_as_hop_takeoff(local_smoke):
    out, _ = local_smoke
    row = next(r for r in _rows(out) if r["part"] == "friction" and r["config"]["contact.friction_mu"] == 0.45)
    direct = scenario.build(config.load(TAKEOFF_YAML, ["contact.friction_mu=0.45"])).run("takeoff")
    assert row["v_h_m_s"] == direct.takeoff.v_h_m_s
    assert row["theta_h_rad"] == direct.takeoff.theta_h_rad
    assert row["takeoff_time_s"] == direct.takeoff.time_s


def test_dask_scheduler_gives_the_same_rows_as_the_local_default(local_smoke, processes, tmp_path):
    from distributed import Client, LocalCluster

    local_out, _ = local_smoke
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                      scheduler_kwargs=runner.LOOPBACK_HTTP) as cluster, Client(cluster) as client:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        assert all(w.startswith("tcp://127.0.0.1:") for w in client.scheduler_info()["workers"])
        code, stdout, err = _finish(_hop_study(processes, str(STUDIES / "smoke.yaml"), "--out", str(tmp_path),
                                               "--scheduler", address, "--json"))
    assert code == 0, err
    assert json.loads(stdout)["finished"] == 7
    ours = {r["id"]: {k: v for k, v in r.items() if k not in MACHINE} for r in _rows(tmp_path)}
    local = {r["id"]: {k: v for k, v in r.items() if k not in MACHINE} for r in _rows(local_out)}
    assert ours == local


def _listening_hosts(pid: int) -> set[str]:
    """The addresses that a process and its children listen on."""
    import psutil

    root = psutil.Process(pid)
    hosts = set()
    for p in [root, *root.children(recursive=True)]:
        try:
            hosts |= {c.laddr.ip for c in p.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN}
        except psutil.NoSuchProcess:
            pass
    return hosts


def _long_study(tmp_path: pathlib.Path, runs: int) -> pathlib.Path:
    mus = ", ".join(f"{0.1 + 0.02 * i:.2f}" for i in range(runs))
    return _write(tmp_path, f"name: resume\nconfig: TAKEOFF\nparts:\n  - name: p\n    terrains: [flat]\n"
                            f"    grid: {{contact.friction_mu: [{mus}]}}\n")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=lambda s: s.name)
def test_interrupted_study_reruns_to_the_end_without_losing_or_repeating_a_run(tmp_path, processes, sig):
    total = 40
    path, out = _long_study(tmp_path, total), tmp_path / "out"
    db = out / "results.sqlite"
    proc = _hop_study(processes, str(path), "--out", str(out), "--workers", "1")
    deadline = time.monotonic() + 90
    while _count(db) < 4 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the study ended before it could be interrupted"
    assert _listening_hosts(proc.pid) == {"127.0.0.1"}   # scheduler, nannies, workers: loopback only
    os.kill(proc.pid, sig)
    code, _, err = _finish(proc, timeout=60)
    if sig == signal.SIGKILL:
        # The workers die with their parent; end whatever of the session is left, as a crash would.
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    else:
        assert code == 130 and "the same command finishes the rest" in err, err
    first = {r["id"]: r["finished_utc"] for r in _rows(out)}
    assert 4 <= len(first) < total
    code, stdout, err = _finish(_hop_study(processes, str(path), "--out", str(out), "--workers", "1", "--json"))
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["skipped"] == len(first) and summary["finished"] == total - len(first)
    rows = _rows(out)
    assert len(rows) == total == len({r["id"] for r in rows})
    assert {r["id"] for r in rows} == {r.id for r in load_study(path).runs}
    assert all(r["finished_utc"] == first[r["id"]] for r in rows if r["id"] in first)


# --- the report, from synthetic rows ----------------------------------------------------------

def _synthetic_rows(spec: Study, outputs) -> list[dict]:
    """Rows of every run of ``spec`` with the outputs ``outputs(run)`` gives (v_h, theta_h, time)."""
    rows = []
    for run in spec.runs:
        v, theta, t = outputs(run)
        rows.append({"id": run.id, "study": spec.name, "part": run.part, "idx": run.index, "terrain": run.terrain,
                     "terrain_seed": run.terrain_seed, "x_m": run.x_m, "y_m": run.y_m, "yaw_rad": run.yaw_rad,
                     "overrides": run.overrides, "config": run.config, "ok": True, "error": None,
                     "v_h_m_s": v, "theta_h_rad": theta, "takeoff_time_s": t, "micro_contacts": 0})
    return rows


def test_report_sets_table2_and_anova_beside_the_papers_and_judges_from_the_data(tmp_path):
    spec = load_study(STUDIES / "paper.yaml")
    rng = np.random.default_rng(0)
    draws = {}

    def paper_like(run):
        mu = run.config["contact.friction_mu"]
        if run.part == "friction_sweep":   # the angle law exactly, speed falling with rock size
            return 0.05 - 0.001 * rock_size_cm(run.config) - 0.001 * mu, math.atan2(1.0, mu), 0.1 - 0.01 * mu
        mean, std, _ = PAPER_TABLE2[run.terrain]
        draws.setdefault(run.terrain, []).append(rng.normal(mean, std))
        return draws[run.terrain][-1], math.atan2(1.0, mu) + rng.normal(0.0, 0.002), 0.1

    summary = analyze(spec, _synthetic_rows(spec, paper_like), tmp_path)
    report = (tmp_path / "report.md").read_text()
    mc = summary["parts"]["monte_carlo"]
    ref = stats.f_oneway(*draws.values())
    assert mc["anova"]["f"] == pytest.approx(ref.statistic, rel=1e-12)
    assert mc["anova_from_summary"]["f"] == pytest.approx(ref.statistic, rel=1e-9)
    assert mc["claims"] == {"angle_law": True, "significant": True, "positions_dominate": True,
                            "means_closer_than_ranges": True, "no_monotonic_size_relation": True}
    for preset, (mean, _, _) in PAPER_TABLE2.items():
        assert f"| {terrain_label(preset)} | 100 | {np.mean(draws[preset]):.4f} |" in report
        assert f"| {mean:.4f} |" in report
    sweep = summary["parts"]["friction_sweep"]
    assert sweep["angle_law"]["holds"] and sweep["monotonic_in_size_at_mu"] == sorted({r.config["contact.friction_mu"] for r in spec.runs})
    assert "No monotonic relation between v_h and rock size (paper §2.2): **does not hold**" in report
    assert len(summary["figures"]) == 2 * 5
    assert all(pathlib.Path(f).stat().st_size > 0 for f in summary["figures"])


def test_report_says_when_the_terrains_do_not_differ(tmp_path):
    spec = load_study(STUDIES / "paper.yaml")
    rng = np.random.default_rng(1)
    spec = dataclasses.replace(spec, parts=spec.parts[1:], runs=tuple(r for r in spec.runs if r.part == "monte_carlo"))
    rows = _synthetic_rows(spec, lambda run: (rng.normal(0.015, 0.008), math.radians(60.0), 0.1))
    mc = analyze(spec, rows, tmp_path)["parts"]["monte_carlo"]
    assert mc["claims"]["significant"] is False and mc["claims"]["angle_law"] is False
    assert mc["anova"]["p"] > 1e-3


def test_the_fork_servers_warm_up_runs_both_take_offs():
    """``study.warm`` (imported by the local workers' fork server) must not fail quietly: it
    would leave every worker loading the compiled kernels at its first run."""
    code = "import hop_sim.study.warm as w; print(w.SECONDS)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout) > 0.0


def test_the_paper_studys_tolerance_gives_its_take_offs_to_1e_4():
    """paper.yaml runs at rtol 1e-7 (its comment): on a sample of its runs (every 40th, both
    parts, all six terrains) the take-off at the configuration's 1e-8 is the same to 1e-4 in
    v_h and 0.01 deg in theta_h, below what the report prints."""
    paper = load_study(STUDIES / "paper.yaml")
    assert {r.config["integrator.rtol"] for r in paper.runs} == {1e-7}
    sample = paper.runs[::40]
    assert {r.terrain for r in sample} == {r.terrain for r in paper.runs} and {r.part for r in sample} == {
        "friction_sweep", "monte_carlo"}
    for run in sample:
        coarse = tasks.execute(run)
        fine = tasks.execute(dataclasses.replace(run, config={**run.config, "integrator.rtol": 1e-8}))
        assert coarse["ok"] and fine["ok"]
        assert coarse["v_h_m_s"] == pytest.approx(fine["v_h_m_s"], rel=1e-4), run.index
        assert math.degrees(abs(coarse["theta_h_rad"] - fine["theta_h_rad"])) < 0.01, run.index
        assert coarse["rhs_evaluations"] < fine["rhs_evaluations"]


def test_take_offs_go_to_the_workers_a_few_at_a_time_within_one_part_and_terrain():
    paper = load_study(STUDIES / "paper.yaml")
    groups = runner.tasks_of(list(paper.runs))
    assert [run.id for runs in groups.values() for run in runs] == [run.id for run in paper.runs]
    assert all(1 <= len(runs) <= runner.TAKEOFFS_PER_TASK for runs in groups.values())
    assert all(len({(run.part, run.terrain) for run in runs}) == 1 for runs in groups.values())
    # 13 sweep runs per terrain: 4 + 4 + 4 + 1; 100 positions: 25 chunks of 4.
    assert len(groups) == 6 * 4 + 6 * 25
    assert list(runner.tasks_of(list(load_study(STUDIES / "paper.yaml").runs))) == list(groups)
