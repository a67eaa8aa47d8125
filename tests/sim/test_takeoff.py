"""The integrated rover on flat ground against analytic cases and the paper's eq. 21."""

import json
import math
import subprocess

import numpy as np
import pytest
from conftest import INSTALL

from hop_sim import config, scenario
from hop_sim.sim.dynamics import STATE_SIZE

HOP = str(INSTALL / "hop_sim" / "lib" / "hop_sim" / "hop")


def _scenario(*overrides: str) -> scenario.Scenario:
    return scenario.build(config.load(None, overrides))


def _cube_on_ground(z_m: float) -> np.ndarray:
    y = np.zeros(STATE_SIZE)
    y[2] = z_m
    y[9] = 1.0
    return y


def test_resting_cube_sinks_mg_over_cl_a():
    # Released with its bottom face just touching, the cube oscillates about its static
    # penetration (the layer's damping is tiny at nanometre depths), so the time average over
    # whole periods is the static penetration m g / (c_l A).
    sc = _scenario()
    sim = sc.simulation
    edge, area = 0.2, 0.2 * 0.2
    expected = sim.model.mass_kg * 1.0e-4 / (sim.contact.c_l * area)
    period = 2 * math.pi / math.sqrt(sim.contact.c_l * area / sim.model.mass_kg)
    t, y = sim.trajectory(_cube_on_ground(edge / 2), 10 * period)
    penetration = edge / 2 - y[2]
    mean = np.trapezoid(penetration, t) / (t[-1] - t[0])
    assert mean == pytest.approx(expected, rel=0.01)
    assert expected == pytest.approx(9.88e-10, rel=0.01)


def test_sliding_block_decelerates_at_mu_g():
    # g = 0.1 m/s^2 so the block stops within a second of simulated time; sliding at
    # 50 mm/s, far above v_eps = 1 mm/s, friction is pure Coulomb.
    mu, g = 0.45, 0.1
    sc = _scenario(f"contact.friction_mu={mu}", f"gravity.g_m_s2={g}")
    sim = sc.simulation
    y0 = sc.resting_state(0.0, 0.0, 0.0)
    y0[3] = 0.05
    t, y = sim.trajectory(y0, 0.8)
    sliding = (t > 0.1) & (y[3] > 0.005)
    slope = np.polyfit(t[sliding], y[3, sliding], 1)[0]
    assert slope == pytest.approx(-mu * g, rel=0.02)


MU_SWEEP = [round(0.15 + 0.1 * i, 2) for i in range(13)]


@pytest.fixture(scope="module")
def friction_sweep():
    results = {}
    for mu in MU_SWEEP:
        result = _scenario(f"contact.friction_mu={mu}").run("takeoff")
        assert result.ok, result.error
        results[mu] = result
    return results


def test_takeoff_angle_follows_arccot_mu_while_sliding(friction_sweep):
    # Eq. 21 assumes the contact slides throughout: it does on flat ground up to mu = 0.75.
    for mu in [m for m in MU_SWEEP if m <= 0.75]:
        theta = math.degrees(friction_sweep[mu].takeoff.theta_h_rad)
        assert theta == pytest.approx(math.degrees(math.atan2(1.0, mu)), abs=0.1), mu


def test_takeoff_angle_saturates_near_50_deg_once_the_contact_sticks(friction_sweep):
    # From mu ~ 0.85 the friction the pivoting cube needs is less than mu F_n, the contact
    # sticks, and theta_h no longer follows arccot(mu) (docs/physics.md).
    sticking = [m for m in MU_SWEEP if m >= 0.95]
    thetas = [math.degrees(friction_sweep[m].takeoff.theta_h_rad) for m in sticking]
    assert max(thetas) - min(thetas) < 1.0
    assert 48.0 < min(thetas) and max(thetas) < 52.0
    for mu, theta in zip(sticking, thetas):
        assert theta - math.degrees(math.atan2(1.0, mu)) > 3.0, mu


def test_takeoff_speed_depends_weakly_on_friction_on_flat_ground(friction_sweep):
    speeds = np.array([friction_sweep[m].takeoff.v_h_m_s for m in MU_SWEEP])
    assert speeds.min() > 0.030 and speeds.max() < 0.036
    assert np.all(np.diff(speeds) <= 1e-6)  # monotone: more friction, more of the impulse sideways


def test_tightening_the_integrator_tolerances_tenfold_changes_v_h_by_less_than_half_a_percent():
    base = _scenario().run("takeoff").takeoff
    tight = _scenario("integrator.rtol=1e-9", "integrator.atol_scale=0.1").run("takeoff").takeoff
    assert tight.v_h_m_s == pytest.approx(base.v_h_m_s, rel=0.005)
    assert tight.theta_h_rad == pytest.approx(base.theta_h_rad, abs=math.radians(0.05))
    assert tight.time_s == pytest.approx(base.time_s, rel=0.005)


def test_every_solver_agrees_on_the_takeoff():
    speeds = [_scenario(f"integrator.method={m}").run("takeoff").takeoff.v_h_m_s
              for m in ("LSODA", "BDF", "Radau", "RK45")]
    assert max(speeds) - min(speeds) < 1e-4 * max(speeds)


def test_braked_pair_locks_to_the_shell_and_stays_locked_in_a_run():
    # omega_f0 = 2 rad/s braked at 104.72 rad/s^2 for 0.5 s: the pair stops relative to the
    # shell after 19 ms and must stay stopped; the shell keeps the pair's momentum.
    sc = _scenario("brake.omega_f0_rad_s=2.0", "brake.t_c_s=0.5")
    brake = sc.brake
    assert brake.t_lock_s == pytest.approx(2.0 / 104.72)
    t, y = sc.simulation.trajectory(sc.start_state(), 0.6, brake)
    speeds = np.array([brake.pair_speed(ti) for ti in t])
    after = t >= brake.t_lock_s
    assert np.all(speeds[after] == 0.0)
    assert np.all(speeds[~after] > 0.0)


def test_a_diverging_integration_ends_with_an_error_result_not_nan():
    result = _scenario("contact.youngs_modulus_pa=1e300", "integrator.max_rhs_evaluations=20000").run("takeoff")
    assert not result.ok and result.takeoff is None
    assert "integrator.max_rhs_evaluations" in result.error or "diverged" in result.error
    assert np.all(np.isfinite(result.y))


@pytest.mark.parametrize("override, key", [
    ("rover.mass_kg=-1", "rover.mass_kg"),
    ("rover.mass_kg=0", "rover.mass_kg"),
    ("rover.inertia_kg_m2=[1, 1, -1]", "rover.inertia_kg_m2"),
    ("contact.poisson_ratio=0.5", "contact.poisson_ratio"),
    ("contact.poisson_ratio=0", "contact.poisson_ratio"),
    ("contact.friction_mu=-0.1", "contact.friction_mu"),
    ("contact.youngs_modulus_pa=.nan", "contact.youngs_modulus_pa"),
    ("gravity.g_m_s2=.inf", "gravity.g_m_s2"),
    ("rover.vertices_m=[0,0,0, 1,0,0, 0,1,0, 1,1,0]", "rover.vertices_m"),
    ("rover.vertices_m=[-1,-1,-1, 1,-1,-1, -1,1,-1, 1,1,-1, -1,-1,1, 1,-1,1, -1,1,1, 1,1,1, 0,0,0.5]",
     "rover.vertices_m"),
    ("contact.frictoin_mu=0.3", "contact.frictoin_mu"),
])
def test_bad_input_is_one_line_naming_the_key_with_exit_code_2(override, key):
    proc = subprocess.run([HOP, "takeoff", "--set", override, "--set", "rover.inertia_kg_m2=[1,1,1]"]
                          if "vertices" in override else [HOP, "takeoff", "--set", override],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout == ""


def test_hop_takeoff_json_reports_the_paper_setup(tmp_path):
    plot = tmp_path / "takeoff.png"
    proc = subprocess.run([HOP, "takeoff", "--json", "--plot", str(plot)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    takeoff = summary["takeoff"]
    assert summary["ok"] and summary["mu"] == 0.45
    assert takeoff["theta_h_deg"] == pytest.approx(takeoff["arccot_mu_deg"], abs=0.1)
    assert 0.05 < takeoff["time_s"] < 0.1  # after the 0.05 s brake: the layer pushes on
    assert plot.stat().st_size > 10_000
