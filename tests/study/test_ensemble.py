"""The ensemble take-off (``hop_sim.study.ensemble``, issue 18): a seed gives the same members
and the same take-offs, bit for bit, on any number of workers; the band holds the unperturbed
take-off; on flat ground it is as narrow as the perturbations allow and the angle band holds
arccot(mu) where the contact slides; ``hop takeoff --ensemble N`` prints it, and refuses a bad
N in one line."""

import json
import math
import subprocess
import sys

import pytest

from hop_sim import cli, config
from hop_sim.study import ensemble
from hop_sim.study.ensemble import Uncertainty, draw_members, member_scenario, run_ensemble

FLAT = config.load(cli.DEFAULT_TAKEOFF_CONFIG)
ROCKS = config.load(cli.DEFAULT_TAKEOFF_CONFIG, ["terrain.preset=rocks_11_12cm", "contact.friction_mu=0.75"])


def _takeoffs(result: ensemble.Ensemble) -> list:
    return [m.takeoff for m in result.members]


def test_members_are_drawn_within_the_stated_model_and_are_the_same_for_a_seed():
    members = draw_members(FLAT, 64, seed=5)
    assert members == draw_members(FLAT, 64, seed=5)
    assert members[:8] == draw_members(FLAT, 8, seed=5)
    assert members != draw_members(FLAT, 64, seed=6)
    u = ensemble.UNCERTAINTY
    for key, half in (("start.x_m", u.position_m), ("start.y_m", u.position_m), ("start.yaw_rad", u.yaw_rad)):
        offsets = [m[key] - FLAT[key] for m in members]
        # (Fixed draws; 64 uniform ones miss the outer fifth of their range on a side with odds 0.8^64.)
        assert all(abs(o) <= half for o in offsets) and max(offsets) > 0.6 * half and min(offsets) < -0.6 * half
    for key in (ensemble.TILT_X, ensemble.TILT_Y):
        assert all(abs(m[key]) <= u.tilt_rad for m in members)
    for key, factor in (("contact.youngs_modulus_pa", u.youngs_factor), ("contact.damping_n_s_m3", u.damping_factor),
                        ("contact.v_eps_m_s", u.v_eps_factor)):
        logs = [math.log(m[key] / FLAT[key]) / math.log(factor) for m in members]
        assert all(-1.0 <= x <= 1.0 for x in logs) and max(logs) > 0.6 and min(logs) < -0.6
    assert all(1e-9 <= m["integrator.rtol"] <= 1e-6 for m in members)


def test_the_same_seed_gives_the_same_takeoffs_bit_for_bit_on_one_worker_or_two():
    one = run_ensemble(ROCKS, 4, seed=1, workers=1)
    two = run_ensemble(ROCKS, 4, seed=1, workers=2)
    assert [m.overrides for m in one.members] == [m.overrides for m in two.members] == draw_members(ROCKS, 4, 1)
    assert all(t is not None for t in _takeoffs(one))
    assert _takeoffs(one) == _takeoffs(two) and one.central == two.central and one.bands == two.bands
    # A member is its overrides: run alone, it takes off exactly as it did in the ensemble.
    built = member_scenario(ROCKS, one.members[2].overrides)
    alone = built.simulation.run(built.start_state(), built.brake, follow="takeoff").takeoff
    assert alone == one.members[2].takeoff
    other = run_ensemble(ROCKS, 4, seed=2, workers=1)
    assert [m.overrides for m in other.members] != [m.overrides for m in one.members]
    assert all(a.v_h_m_s != b.v_h_m_s for a, b in zip(_takeoffs(other), _takeoffs(one)))


@pytest.mark.parametrize("cfg", [FLAT, ROCKS], ids=["flat", "rocks_11_12cm"])
def test_the_band_contains_the_unperturbed_takeoff(cfg):
    result = run_ensemble(cfg, 8, seed=0, workers=1)
    assert len(result.took_off) == 8 and result.central.takeoff is not None
    for name in ensemble.QUANTITIES:
        band, central = result.bands[name], getattr(result.central.takeoff, name)
        assert band.min <= band.low <= band.high <= band.max
        assert band.contains(central), name


def test_a_member_that_cannot_run_is_reported_and_the_band_is_of_the_others():
    # 0.3 mm inside the edge of the rock field's plane (|x| <= 1 m - hull radius): the members
    # drawn further out are off the terrain, the others take off.
    limit = 1.0 - math.sqrt(3.0) * 0.1
    cfg = {**ROCKS, "start.x_m": limit - 3e-4}
    result = run_ensemble(cfg, 6, seed=0, workers=1)
    off = [m.overrides["start.x_m"] > limit for m in result.members]
    assert 0 < sum(off) < 6 and result.central.takeoff is not None
    assert [m.takeoff is None for m in result.members] == off
    assert all("start.x_m" in m.error and "off the terrain" in m.error for m, o in zip(result.members, off) if o)
    assert result.bands["v_h_m_s"].max == max(m.takeoff.v_h_m_s for m in result.took_off)


def test_on_flat_ground_the_band_is_narrow_and_its_angle_holds_arccot_mu_while_sliding():
    # The bound, perturbation by perturbation, for the paper's take-off on flat ground (mu =
    # 0.45, where the cube's edge slides through the take-off: docs/physics.md, eq. 21):
    # - start x, y and yaw: nothing. The plane and uniform gravity are the same under a shift
    #   and a turn about the vertical (checked below: 1e-6 with the pose alone perturbed).
    # - tilt (<= 0.05 deg): v_h nothing (gravity's whole impulse over the take-off, m g t =
    #   1.6e-4 N s, is 2.5e-4 of m v_h); theta_h, measured from the local horizontal, turns
    #   with the vertical in the hop's plane: <= 0.05 deg.
    # - E (x 1.2^+-1), v_eps (x 2^+-1), rtol (1e-9 .. 1e-6): at the ends of their ranges, one
    #   at a time, v_h moves < 0.2 % and theta_h < 0.003 deg (the layer's stiffness sets the
    #   depth and the duration of the contact, not its impulse; the sliding edge carries mu F_n
    #   whatever v_eps, as long as it slides faster).
    # - damping (x 1.5^+-1): eq. 9 takes about 4 % of v_h at the default d_l (v_h +1.5 % at
    #   d_l / 1.5, -1.8 % at 1.5 d_l); it scales the normal and friction impulses alike, so
    #   theta_h does not move.
    # So every member within 2.5 % of the central v_h (sum of the one-at-a-time ends, 2.0 %,
    # with margin), and within 0.06 deg of arccot(mu) (tilt 0.05 deg, the 0.005 deg by which the
    # sliding take-off misses arccot mu in docs/physics.md, and E, v_eps, rtol).
    result = run_ensemble(FLAT, 8, seed=0, workers=1)
    v0 = result.central.takeoff.v_h_m_s
    arccot_mu = math.atan2(1.0, FLAT["contact.friction_mu"])
    for t in _takeoffs(result):
        assert abs(t.v_h_m_s / v0 - 1.0) < 0.025
        assert abs(math.degrees(t.theta_h_rad - arccot_mu)) < 0.06
    assert result.bands["theta_h_rad"].contains(arccot_mu)
    # The damping range is what widens the v_h band: wider than the stiffness's alone.
    assert result.bands["v_h_m_s"].max - result.bands["v_h_m_s"].min > 0.01 * v0
    pose_only = Uncertainty(tilt_rad=0.0, youngs_factor=1.0, damping_factor=1.0, v_eps_factor=1.0,
                            rtol_range=(FLAT["integrator.rtol"], FLAT["integrator.rtol"]))
    posed = run_ensemble(FLAT, 4, seed=0, workers=1, uncertainty=pose_only)
    assert all(abs(t.v_h_m_s / v0 - 1.0) < 1e-6 and abs(t.theta_h_rad - result.central.takeoff.theta_h_rad) < 1e-6
               for t in _takeoffs(posed))


def test_a_tilt_turns_theta_h_by_the_tilt_about_the_braked_axis_and_leaves_v_h():
    # The y pair hops the cube along +x; a tilt of the ground by +a about y makes +x downhill:
    # the same take-off against the terrain, seen from a vertical turned by a in its plane.
    tilt = math.radians(0.05)
    takeoffs = {}
    for name, overrides in (("level", {}), ("+y", {ensemble.TILT_Y: tilt}), ("-y", {ensemble.TILT_Y: -tilt}),
                            ("+x", {ensemble.TILT_X: tilt})):
        built = member_scenario(FLAT, overrides)
        takeoffs[name] = built.simulation.run(built.start_state(), built.brake, follow="takeoff").takeoff
    # About x the vertical tips across the hop's plane: theta_h drops by a^2 tan(theta_h) / 2 only.
    level = takeoffs["level"]
    across = -0.5 * tilt**2 * math.tan(level.theta_h_rad)
    for name, turn in (("+y", -tilt), ("-y", tilt), ("+x", across)):
        assert takeoffs[name].theta_h_rad - level.theta_h_rad == pytest.approx(turn, abs=5e-4 * tilt), name
        assert takeoffs[name].v_h_m_s == pytest.approx(level.v_h_m_s, rel=1e-6), name


def test_hop_takeoff_ensemble_prints_the_central_takeoff_and_its_band(capsys):
    assert cli.main(["takeoff", "--ensemble", "4", "--seed", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] and out["takeoff"]["v_h_m_s"] == pytest.approx(0.03241, abs=1e-5)
    band = out["ensemble"]["band"]
    assert set(band) == {"v_h_m_s", "theta_h_deg", "time_s"}
    assert band["theta_h_deg"]["min"] <= out["takeoff"]["theta_h_deg"] <= band["theta_h_deg"]["max"]
    assert band["theta_h_deg"]["q05"] <= out["takeoff"]["arccot_mu_deg"] <= band["theta_h_deg"]["q95"]
    assert out["ensemble"]["size"] == out["ensemble"]["took_off"] == 4 and out["ensemble"]["seed"] == 2
    assert [m["overrides"] for m in out["ensemble"]["members"]] == draw_members(FLAT, 4, 2)
    assert cli.main(["takeoff", "--ensemble", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("take-off on flat (mu = 0.45): v_h = 0.03241 m/s")
    assert lines[1].startswith("ensemble of 2 (seed 0): 2 took off")
    assert [line.split()[0] for line in lines[2:]] == ["v_h", "theta_h", "t"]


@pytest.mark.parametrize("args, says", [
    (["--ensemble", "1"], "--ensemble 1: must be"),
    (["--ensemble", "-3"], "--ensemble -3: must be"),
    (["--ensemble", "x"], "argument --ensemble: invalid int value: 'x'"),
    (["--ensemble", "100001"], "--ensemble 100001: must be"),
    (["--ensemble", "4", "--seed", "-1"], "--seed -1: must be"),
    (["--ensemble", "4", "--seed", str(2**63)], f"--seed {2**63}: must be an integer in 0 .. {2**63 - 1}"),
    (["--seed", "3"], "--seed: seeds the draws of --ensemble"),
    (["--ensemble", "4", "--full"], "--ensemble: "),
    (["--ensemble", "4", "--set", "gravity.model=point_mass", "--set", "gravity.body=ryugu"], "gravity.model"),
])
def test_hop_takeoff_refuses_a_bad_ensemble_in_one_line(capsys, args, says):
    assert cli.main(["takeoff", *args]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1, captured.err
    assert captured.err.startswith("hop: ") and says in captured.err


def test_a_script_without_a_main_guard_gets_one_clear_error_not_a_lost_future(tmp_path):
    # The pool's workers are forked from a server that imports the main module again: a script
    # that runs an ensemble at its top level runs it again there, the worker dies at its start
    # and the script is told why (it used to see an IndexError from the thread submitting members).
    script = tmp_path / "unguarded.py"
    script.write_text("from hop_sim import cli, config\n"
                      "from hop_sim.study.ensemble import run_ensemble\n"
                      "run_ensemble(config.load(cli.DEFAULT_TAKEOFF_CONFIG), 2, seed=0, workers=2)\n")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path)
    assert proc.returncode == 1
    last = [line for line in proc.stderr.splitlines() if line.startswith("hop_sim.")][-1]
    assert last.startswith("hop_sim.study.ensemble.EnsembleError: an ensemble worker process died")
    assert 'if __name__ == "__main__":' in last and "IndexError" not in proc.stderr
