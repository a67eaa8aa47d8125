"""Sensitivity parts (issue 18): spots x pose draws x model draws, stored with what holds the
rover, decomposed and reported."""

import dataclasses
import json
import math
import pathlib
import subprocess

import numpy as np
import pytest

from hop_sim import cli
from hop_sim.study import store, tasks
from hop_sim.sim.uncertainty import UNCERTAINTY
from hop_sim.study.spec import load_study

ROOT = pathlib.Path(__file__).resolve().parents[2]
HOP = ROOT / "ros2_ws" / "install" / "hop_sim" / "lib" / "hop_sim" / "hop"
TAKEOFF_YAML = ROOT / "config" / "takeoff.yaml"

SMALL = f"""name: small_sensitivity
config: {TAKEOFF_YAML}
parts:
  - name: spots
    analysis: sensitivity
    terrains: [rocks_5_6cm, rocks_11_12cm]
    set: {{contact.friction_mu: 0.75}}
    positions: {{random: 2, seed: 1}}
    perturb: {{poses: 2, models: 2, seed: 4}}
"""
TRIAL_PART = """  - name: trial
    analysis: sensitivity
    terrains: [rocks_5_6cm, rocks_11_12cm]
    set: {contact.friction_mu: 0.75, brake.beta_rad_s2: 20.0}
    positions: {random: 2, seed: 1}
    perturb: {poses: 2, models: 2, seed: 4}
"""


def _study(tmp_path: pathlib.Path, text: str = SMALL) -> pathlib.Path:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return path


def test_each_spot_runs_the_configured_take_off_and_every_pose_with_every_model(tmp_path):
    spec = load_study(_study(tmp_path))
    assert len(spec.runs) == 2 * 2 * (1 + 2 * 2)
    spots = {}
    for run in spec.runs:
        spots.setdefault((run.terrain, run.perturbation["spot"]), []).append(run)
    assert len(spots) == 4
    u = UNCERTAINTY
    for runs in spots.values():
        nominal = [r for r in runs if (r.perturbation["pose"], r.perturbation["model"]) == (0, 0)]
        assert len(nominal) == 1 and nominal[0].perturbation["tilt_x_rad"] == 0.0
        base = nominal[0].config
        assert sorted((r.perturbation["pose"], r.perturbation["model"]) for r in runs) == \
            [(0, 0)] + [(p, m) for p in (1, 2) for m in (1, 2)]
        for r in runs:
            assert abs(r.config["start.x_m"] - base["start.x_m"]) <= u.position_m
            assert abs(r.config["start.y_m"] - base["start.y_m"]) <= u.position_m
            assert abs(r.config["start.yaw_rad"] - base["start.yaw_rad"]) <= u.yaw_rad
            assert max(abs(r.perturbation["tilt_x_rad"]), abs(r.perturbation["tilt_y_rad"])) <= u.tilt_rad
            ratio = r.config["contact.youngs_modulus_pa"] / base["contact.youngs_modulus_pa"]
            assert 1 / u.youngs_factor <= ratio <= u.youngs_factor
            assert u.rtol_range[0] <= r.config["integrator.rtol"] <= u.rtol_range[1] or r is nominal[0]
    # The models are the same at every spot; the poses are each spot's own.
    by_model = {}
    for run in spec.runs:
        key = run.perturbation["model"]
        by_model.setdefault(key, set()).add((run.config["contact.youngs_modulus_pa"], run.config["integrator.rtol"]))
    assert all(len(values) == 1 for values in by_model.values())
    poses = {(r.terrain, r.perturbation["spot"], r.perturbation["pose"]): r.config["start.x_m"] for r in spec.runs}
    assert len(set(poses.values())) == len(poses)
    # Reproducible, and another seed draws others.
    assert [r.id for r in load_study(_study(tmp_path)).runs] == [r.id for r in spec.runs]
    other = load_study(_study(tmp_path, SMALL.replace("seed: 4", "seed: 5")))
    assert other.runs[0].id == spec.runs[0].id and other.runs[1].id != spec.runs[1].id


@pytest.mark.parametrize("part, words", [
    ("    analysis: sensitivity\n    positions: {random: 2}\n", "needs a perturb block"),
    ("    analysis: positions\n    positions: {random: 2}\n    perturb: {poses: 2, models: 2}\n",
     "perturb: only for analysis: sensitivity or friction"),
    ("    analysis: friction\n    grid: {contact.friction_mu: [0.5, 0.6]}\n    perturb: {poses: 2, models: 2}\n",
     "perturb.poses: a friction sweep draws models only"),
    ("    analysis: friction\n    grid: {contact.friction_mu: [0.5, 0.6]}\n    perturb: {seed: 2}\n", "needs models"),
    ("    analysis: friction\n    grid: {contact.friction_mu: [0.5, 0.6]}\n    perturb: {models: 1}\n", "models"),
    ("    analysis: sensitivity\n    positions: {random: 2}\n    perturb: {poses: 1, models: 2}\n", "poses"),
    ("    analysis: sensitivity\n    positions: {random: 2}\n    perturb: {models: 2}\n", "needs poses"),
    ("    analysis: sensitivity\n    positions: {random: 2}\n    perturb: {poses: 2, models: 2, tilt: 1}\n",
     "unknown key 'tilt'"),
    ("    analysis: sensitivity\n    perturb: {poses: 2, models: 2}\n", "needs positions"),
    ("    analysis: sensitivity\n    positions: {random: 2}\n    perturb: {poses: 2, models: 2}\n"
     "    grid: {contact.friction_mu: [0.5, 0.6]}\n", "takes no grid"),
    ("    analysis: sensitivity\n    positions: {random: 2}\n    perturb: {poses: 2, models: 2}\n"
     "    set: {gravity.model: point_mass, gravity.body: ryugu}\n", "uniform gravity only"),
])
def test_a_bad_sensitivity_part_is_a_one_line_error(tmp_path, capsys, part, words):
    path = _study(tmp_path, f"name: s\nparts:\n  - name: p\n    terrains: [rocks_5_6cm]\n{part}")
    assert cli.main(["study", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sensitivity")
    path = _study(folder, SMALL + TRIAL_PART)
    out = folder / "out"
    proc = subprocess.run([str(HOP), "study", str(path), "--out", str(out), "--workers", "2", "--json"],
                          capture_output=True, text=True, timeout=600, start_new_session=True)
    assert proc.returncode == 0, proc.stderr
    with store.ResultStore(out / "results.sqlite") as db:
        rows = db.rows()
    return load_study(path), out, rows, json.loads(proc.stdout)


def test_the_rows_hold_each_runs_draws_and_what_holds_the_rover(small_run):
    spec, _out, rows, summary = small_run
    assert (summary["finished"], summary["lost"]) == (40, 0)
    by_id = {r.id: r for r in spec.runs}
    for row in rows:
        run = by_id[row["id"]]
        assert row["ok"], row["error"]
        assert {k: row[k] for k in store.PERTURBATION_COLUMNS} == run.perturbation
        assert row["support_rocks"] >= 1 and row["support_kind"] and 0.0 <= row["support_tilt_deg"] < 45.0
        assert 0.0 < row["support_depth_m"] < 2e-3


def test_the_configured_run_is_the_take_off_of_its_configuration(small_run):
    """Pose 0 and model 0 are the spot as configured: the take-off of the same configuration
    run without a perturbation (as a positions part runs it) is the same to the bit."""
    spec, _out, rows, _summary = small_run
    row = next(r for r in rows if (r["pose"], r["model"]) == (0, 0))
    run = next(r for r in spec.runs if r.id == row["id"])
    plain = tasks.execute(dataclasses.replace(run, perturbation=None))
    assert plain["v_h_m_s"] == row["v_h_m_s"] and plain["theta_h_rad"] == row["theta_h_rad"]


def test_the_report_decomposes_the_spread_and_names_the_fragile_spots(small_run):
    spec, out, rows, summary = small_run
    numbers = summary["parts"]["spots"]
    for preset in ("rocks_5_6cm", "rocks_11_12cm"):
        entry = numbers["terrains"][preset]
        assert entry["complete"] == 2
        for name in ("v_h", "theta_h"):
            assert sum(entry[name]["shares"].values()) == pytest.approx(1.0, abs=1e-9)
            assert entry[name]["shares"]["terrain"] == pytest.approx(0.0, abs=1e-9)
    pooled = numbers["pooled_v_h"]["shares"]
    assert sum(pooled.values()) == pytest.approx(1.0, abs=1e-9) and pooled["terrain"] > 0.0
    spots = numbers["fragile"]["spots"]
    assert len(spots) == 4
    for s in spots:
        values = [r["v_h_m_s"] for r in rows if r["part"] == "spots" and r["terrain"] == s["terrain"]
                  and r["spot"] == s["spot"] and r["pose"]]
        low, high = np.quantile(values, (0.05, 0.95))
        assert (s["low"], s["high"]) == pytest.approx((low, high), rel=1e-12)
        assert s["fragile"] == ((high - low) / s["nominal"] > 0.10)
    report = (out / "report.md").read_text()
    assert "Shares of the spread of v_h" in report and "Fragile spots" in report
    assert "Standard deviations of v_h by part, all terrains" in report
    assert "The position explains more than the rock size" in report
    assert (out / "figures" / "spots_shares.png").stat().st_size > 10_000
    assert not math.isnan(numbers["pooled_theta_h"]["shares"]["spot"])


def test_the_report_asks_whether_the_trial_hops_k_holds_at_the_papers_beta(small_run):
    _spec, out, rows, summary = small_run
    report = (out / "report.md").read_text()
    assert "The trial hop's k at the same spot (trial at beta = 20, spots at beta = 104.72" in report
    table = report.split("The trial hop's k at the same spot")[1].split("\n\n")[2].splitlines()
    last = table[-1].split("|")
    assert last[1].strip() == "all" and int(last[2]) == 4
    inside = 0
    for terrain in ("rocks_5_6cm", "rocks_11_12cm"):
        for spot in (0, 1):
            def of(part, pose=None):
                return [r["v_h_m_s"] / r["config"]["brake.beta_rad_s2"] for r in rows if r["part"] == part
                        and r["terrain"] == terrain and r["spot"] == spot and (r["pose"] == 0) == (pose == 0)]
            low, high = np.quantile(of("trial", pose=1), (0.05, 0.95))
            inside += bool(low <= of("spots", pose=0)[0] <= high)
    assert int(last[3]) == inside


def test_a_spot_where_a_perturbed_run_gave_no_take_off_is_fragile_and_said_so(tmp_path):
    """Synthetic rows of the small study, one perturbed run of one spot missing (it failed):
    that spot is fragile, named in the report, and out of the decomposition."""
    from hop_sim.report.sensitivity import sensitivity

    spec = load_study(_study(tmp_path))
    part = spec.parts[0]
    rows = []
    for run in spec.runs:
        p = run.perturbation
        rows.append({"id": run.id, "study": spec.name, "part": run.part, "terrain": run.terrain,
                     "terrain_seed": run.terrain_seed, "x_m": run.x_m, "y_m": run.y_m, "config": run.config,
                     "overrides": run.overrides, **p, "v_h_m_s": 0.03 * (1 + 0.01 * p["spot"] + 0.001 * p["model"]),
                     "theta_h_rad": 0.9 + 0.01 * p["pose"], "support_kind": "3V", "support_rocks": 3,
                     "support_tilt_deg": 1.0 + p["spot"]})
    gone = next(r for r in rows if (r["terrain"], r["spot"], r["pose"], r["model"]) == ("rocks_5_6cm", 1, 2, 1))
    report = sensitivity(part, [r for r in rows if r is not gone], tmp_path / "figures")
    text = "\n".join(report.lines)
    assert "Spots whose every run took off (the decomposition's): 3 of 4." in text
    assert "At 1 spot(s) perturbed runs gave no take-off (5-6 cm spot 1: 1 of 4)" in text
    spot = next(s for s in report.numbers["fragile"]["spots"] if (s["terrain"], s["spot"]) == ("rocks_5_6cm", 1))
    assert spot["fragile"] and spot["failed"] == 1
    assert report.numbers["terrains"]["rocks_5_6cm"]["complete"] == 1
    assert "v_h" not in report.numbers["terrains"]["rocks_5_6cm"]   # one complete spot: nothing to decompose


def test_model_draws_span_each_parameter_evenly():
    """The shared model draws are a Latin hypercube: with M models, each parameter has one draw
    in each of M equal strata of its range."""
    from hop_sim.study.spec import _hypercube

    for n in (2, 5, 8):
        points = _hypercube(0, n)
        assert points.shape == (n, 4) and np.all(np.abs(points) <= 1.0)
        for column in points.T:
            assert sorted(np.floor((column + 1.0) / 2.0 * n).astype(int)) == list(range(n))
    assert np.array_equal(_hypercube(3, 5), _hypercube(3, 5)) and not np.array_equal(_hypercube(3, 5), _hypercube(4, 5))


FRICTION_MODELS = f"""name: friction_models
config: {TAKEOFF_YAML}
parts:
  - name: sweep
    analysis: friction
    terrains: [rocks_1_2cm, rocks_5_6cm, rocks_11_12cm]
    grid: {{contact.friction_mu: [0.35, 0.75, 1.15]}}
    perturb: {{models: 2, seed: 0}}
"""


def test_a_friction_sweep_with_model_draws_runs_each_grid_point_under_every_model(tmp_path):
    spec = load_study(_study(tmp_path, FRICTION_MODELS))
    assert len(spec.runs) == 3 * 3 * (1 + 2)
    models = {}
    for run in spec.runs:
        assert (run.perturbation["pose"], run.perturbation["tilt_x_rad"], run.perturbation["tilt_y_rad"]) == (0, 0.0, 0.0)
        assert (run.x_m, run.y_m) == (0.0, 0.0)
        models.setdefault(run.perturbation["model"], set()).add(
            tuple(run.config[k] for k in ("contact.youngs_modulus_pa", "contact.damping_n_s_m3",
                                          "contact.v_eps_m_s", "integrator.rtol")))
    # The configured model and two draws, each the same at every terrain and mu; the draws are
    # the sensitivity parts' Latin hypercube (seed 0, 2 models).
    assert sorted(models) == [0, 1, 2] and all(len(v) == 1 for v in models.values())
    sensitivity = load_study(_study(tmp_path, SMALL.replace("seed: 4", "seed: 0")))
    drawn = {r.perturbation["model"]: r.config["contact.damping_n_s_m3"] for r in sensitivity.runs}
    assert {m: next(iter(v))[1] for m, v in models.items()} == drawn


def _friction_rows(spec, v_h):
    """Rows of ``spec``'s runs, as the store gives them, with v_h from ``v_h(size_cm, mu, model)``
    and the angle law exact."""
    from hop_sim.report.part import rock_size_cm

    rows = []
    for run in spec.runs:
        mu, m = run.config["contact.friction_mu"], run.perturbation["model"]
        rows.append({"id": run.id, "study": spec.name, "part": run.part, "terrain": run.terrain,
                     "terrain_seed": run.terrain_seed, "x_m": run.x_m, "y_m": run.y_m, "config": run.config,
                     "overrides": run.overrides, **run.perturbation, "ok": True,
                     "v_h_m_s": v_h(rock_size_cm(run.config), mu, m), "theta_h_rad": math.atan2(1.0, mu),
                     "takeoff_time_s": 0.1 - 0.01 * mu, "micro_contacts": 0})
    return rows


def test_the_friction_report_judges_size_against_mu_under_each_model(tmp_path):
    """A synthetic sweep with a known answer: under the configured model and model 1, v_h moves
    0.002 m/s over the rock sizes (1.5 to 11.5 cm) and 0.001 m/s over mu (0.35 to 1.15); under
    model 2 the other way round. The verdict holds under 2 of 3 models, the ratios are 2 and
    0.5, the configured model's claims are the part's own, and v_h is monotonic in size at every
    mu under each model."""
    from hop_sim.report import paper

    spec = load_study(_study(tmp_path, FRICTION_MODELS))

    def v_h(size, mu, model):
        a, b = (0.002, 0.001) if model < 2 else (0.001, 0.002)
        return 0.03 + a * (size - 1.5) / 10.0 + b * (mu - 0.35) / 0.8

    rows = _friction_rows(spec, v_h)
    report = paper.friction(spec.parts[0], rows, tmp_path / "figures")
    judged = report.numbers["models"]
    assert (judged["size_wins"], judged["judged"]) == (2, 3)
    ratios = [j["ratio"] for j in judged["per_model"]]
    assert ratios == pytest.approx([2.0, 2.0, 0.5], rel=1e-9)
    assert judged["per_model"][0]["spread"] == report.numbers["spread"]
    assert report.numbers["spread"]["mean_range_across_terrains_m_s"] == pytest.approx(0.002, rel=1e-9)
    assert all(j["angle_law"] and j["monotonic_in_size_at_mu"] == [0.35, 0.75, 1.15] for j in judged["per_model"])
    assert [j["factors"]["E"] for j in judged["per_model"]][0] == 1.0
    text = "\n".join(report.lines)
    assert "| terrain | mu |" in text and text.count("| 11-12 cm | ") == 3   # the configured runs' table only
    assert "holds under 2 of 3 models (range over terrains / range over mu: 0.50 .. 2.00, configured 2.00)" in text
    assert (tmp_path / "figures" / "sweep_vh_vs_mu_models.png").stat().st_size > 10_000
