"""Physical validity of results (sim/validity.py) and the configurations that cannot give a
valid one: each check fails on the case that once slipped through, and holds on sound runs."""

import math

import numpy as np
import pytest

from hop_sim import cli, config, scenario
from hop_sim.errors import ConfigError
from hop_sim.sim import validity
from hop_sim.sim.hop import MAX_ATOL_SCALE


def _build(*overrides: str):
    return scenario.build(config.load(overrides=list(overrides)))


def _one_line_exit_2(capsys, *argv: str) -> str:
    assert cli.main(list(argv)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("setting, message", [
    ("integrator.atol_scale=1e300", f"integrator.atol_scale = 1e+300: must be in (0, {MAX_ATOL_SCALE:g}]"),
    ("rover.flywheels.diameter_m=1e300", "rover.flywheels.diameter_m = 1e+300: must fit in the hull: at most its "
                                         "narrowest width, 0.2 m"),
    ("terrain.size_m=1e300", "terrain.size_m = 1e+300: gives about 10^602 rocks of 0.11-0.12 m (eq. 19); "
                             "must give 1 to 5000000"),
])
def test_values_that_broke_the_physics_or_overflowed_are_one_line_errors(capsys, setting, message):
    err = _one_line_exit_2(capsys, "takeoff", "--set", "terrain.preset=rocks_11_12cm", "--set", setting)
    assert err == f"hop: {message}"


def test_a_body_spinning_faster_than_it_holds_the_rover_is_refused(capsys):
    err = _one_line_exit_2(capsys, "takeoff", "--set", "gravity.model=point_mass", "--set", "gravity.gm_m3_s2=5",
                           "--set", "gravity.radius_m=250", "--set", "gravity.spin_period_s=0.001")
    assert err.startswith("hop: gravity.spin_period_s = 0.001: the body's spin throws the rover off its start")
    assert "more than friction (mu = 0.45) holds" in err
    with pytest.raises(ConfigError, match=r"the centrifugal term exceeds gravity \(0\.000266 m/s\^2 up\)"):
        _build("gravity.model=point_mass", "gravity.body=kamooalewa", "gravity.latitude_deg=0")
    for body in ("kamooalewa", "ryugu", "bennu"):          # their poles hold it
        _build("gravity.model=point_mass", f"gravity.body={body}")


def test_a_takeoff_integrated_with_tolerances_too_loose_is_reported_not_returned():
    sc = _build("integrator.method=LSODA")
    # As --set integrator.atol_scale=1e300 ran with LSODA before it was refused: a take-off
    # "downward". (RK45's relative tolerance still steers it to a take-off 5 % off.)
    object.__setattr__(sc.simulation.integrator, "atol_scale", 1e300)
    result = sc.run("takeoff")
    assert not result.ok and result.takeoff is not None
    assert result.takeoff.theta_h_rad < 0.0
    assert result.error.startswith(f"implausible take-off: theta_h = {math.degrees(result.takeoff.theta_h_rad):.4g} "
                                   "deg, not upward")


@pytest.mark.parametrize("setting", ["brake.beta_rad_s2=0", "brake.omega_f0_rad_s=0", "brake.t_c_s=0"])
def test_a_brake_that_gives_nothing_ends_no_take_off_soon_after_it(setting):
    sc = _build(setting)
    result = sc.run("rest")
    assert not result.ok and result.takeoff is None
    assert result.error == "no take-off: the rover is at rest in contact 2 s after the brake stopped"
    assert result.final_time_s == pytest.approx(0.05 + 2.0, abs=0.1) or setting == "brake.t_c_s=0"
    assert result.rhs_evaluations < 5000


def test_a_hop_faster_than_the_escape_speed_ends_escaped():
    # GM = 1e-6 m^3/s^2 at 10 m: escape speed sqrt(2 GM / r) = 4.5e-4 m/s, far below the take-off.
    sc = _build("gravity.model=point_mass", "gravity.gm_m3_s2=1e-6", "gravity.radius_m=10")
    assert sc.run("takeoff").ok
    result = sc.run("rest")
    assert not result.ok and result.takeoff is not None and result.touchdown is None
    assert result.error.startswith("escaped: the take-off at 0.03")
    escape = math.sqrt(2e-6 / np.linalg.norm(np.array(result.takeoff.position_m) - sc.simulation.gravity.center_m))
    assert f"escape speed ({escape:.4g} m/s inertial)" in result.error


def test_sound_hops_pass_every_check_on_flat_ground_and_rocks():
    for preset in ("flat", "rocks_11_12cm"):
        result = _build(f"terrain.preset={preset}").run("rest")
        assert result.ok and result.error is None and result.settled is not None, (preset, result.error)


def test_the_speed_bound_is_the_start_energy_and_the_checks_name_what_fails():
    sc = _build()
    sim, y0 = sc.simulation, sc.start_state()
    bound = validity.speed_bound(sim.model, sim.gravity, y0, sc.brake, sim.hull_radius_m)
    i_f = sim.model.flywheels.spin_inertia_kg_m2
    wheels_only = math.sqrt(2.0 * (i_f * sc.brake.omega_f0_rad_s ** 2) / sim.model.mass_kg)
    assert wheels_only * validity.SPEED_BOUND_MARGIN < bound < 1.01 * wheels_only * validity.SPEED_BOUND_MARGIN
    assert validity.takeoff_problem(0.0324, 1.148, bound) is None
    assert "exceeds" in validity.takeoff_problem(94.7, 0.06, bound)
    assert "not finite" in validity.takeoff_problem(math.nan, 1.0, bound)
    # Free flight in uniform gravity: 1/2 v^2 + g z is kept; a touchdown faster than that is not.
    g = 1e-4
    up, down = np.array([0.0, 0.0, 0.1]), np.array([0.5, 0.0, 0.1])
    v0, v1 = np.array([0.01, 0.0, 0.02]), np.array([0.01, 0.0, -0.02])
    assert validity.touchdown_problem(sim.gravity, up, v0, down, v1) is None
    assert validity.touchdown_problem(sim.gravity, up, v0, down, 1.1 * v1).startswith("implausible touchdown")
    assert g == sim.gravity.g_m_s2
    assert validity.rest_problem(np.array([1e-9, 2e-3])) == (
        "implausible rest: the rover is 2 mm inside the terrain (at most 1 mm)")
    assert validity.rest_problem(np.zeros(0)) is None
