"""Rotating-body presets and the shooting planner, without ROS: the ballistic flight it aims,
eq. 31 as its flat limit, and landing errors on spinning bodies against eq. 31's."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hop_sim import config, scenario
from hop_sim.control.planner import PlanError, calibrate, plan_hop, plan_hop_shooting, takeoff_velocity
from hop_sim.errors import ConfigError
from hop_sim.model.gravity import BODIES, UniformGravity
from hop_sim.model.rover import RoverModel
from hop_sim.sim.ballistic import effective_acceleration, fly
from hop_sim.sim.dynamics import STATE_SIZE, jacobi_integral, rhs

G = 1.0e-4
OMEGA_F0 = 5000.0 * 2.0 * math.pi / 60.0
HOUR = 3600.0
# The paper setup's trial hop at beta = 20 rad/s^2 on flat ground: v_h, theta_h, take-off height.
CAL = calibrate(v_h_m_s=0.0064854, beta_trial_rad_s2=20.0, theta_h_rad=math.radians(65.767), x_m=0.0, y_m=0.0,
                z_m=0.1002)


def _gravity(*overrides: str):
    return scenario.gravity_from_config(config.load(None, list(overrides)))


def _landing(beta: float, gravity, heading: float = 0.0, cal=CAL):
    r0 = (cal.x_m, cal.y_m, cal.z_m)
    return fly(r0, takeoff_velocity(cal.k_m_s * beta, cal.theta_h_rad, heading, gravity, r0), gravity)


# --- presets -------------------------------------------------------------------------------

@pytest.mark.parametrize("body, gm, radius, period_s", [
    ("ryugu", 30.0, 448.0, 7.63262 * HOUR),         # Watanabe et al. 2019
    ("bennu", 4.892, 245.03, 4.296057 * HOUR),      # Scheeres et al. 2019, Lauretta et al. 2019
    ("kamooalewa", 6.02e-3, 20.5, 28.3 * 60.0),     # Sharkey et al. 2021; 41 m, 2500 kg/m^3 assumed
])
def test_body_presets_load_with_the_published_numbers(body, gm, radius, period_s):
    gravity = _gravity("gravity.model=point_mass", f"gravity.body={body}")
    assert gravity.gm_m3_s2 == pytest.approx(gm, rel=1e-3)
    assert gravity.center_m.tolist() == [0.0, 0.0, -radius]
    assert gravity.spin_rad_s.tolist() == [0.0, 0.0, pytest.approx(2.0 * math.pi / period_s, rel=1e-12)]


def test_kamooalewa_gm_is_its_assumed_density_times_its_volume():
    volume = 4.0 / 3.0 * math.pi * 20.5 ** 3
    assert BODIES["kamooalewa"].gm_m3_s2 == pytest.approx(6.6743e-11 * 2500.0 * volume, rel=1e-5)


@pytest.mark.parametrize("latitude, spin_unit", [
    (90.0, (0.0, 0.0, 1.0)), (0.0, (0.0, 1.0, 0.0)), (-90.0, (0.0, 0.0, -1.0)),
    (30.0, (0.0, math.cos(math.radians(30.0)), 0.5)),
])
def test_latitude_tilts_the_spin_axis_north_in_terrain_components(latitude, spin_unit):
    gravity = _gravity("gravity.model=point_mass", "gravity.body=ryugu", f"gravity.latitude_deg={latitude}")
    rate = 2.0 * math.pi / (7.63262 * HOUR)
    np.testing.assert_allclose(gravity.spin_rad_s, rate * np.array(spin_unit), rtol=0, atol=1e-18)
    assert gravity.center_m.tolist() == [0.0, 0.0, -448.0]  # z stays the local radial up


def test_default_latitude_keeps_the_pole_frame_of_explicit_keys():
    gravity = _gravity("gravity.model=point_mass", "gravity.gm_m3_s2=30", "gravity.radius_m=448",
                       "gravity.spin_period_s=27477")
    assert gravity.spin_rad_s.tolist() == [0.0, 0.0, 2.0 * math.pi / 27477.0]
    assert isinstance(_gravity(), UniformGravity) and _gravity().g_m_s2 == 1.0e-4


def test_equator_centrifugal_acceleration_reduces_gravity_by_omega_squared_r():
    gravity = _gravity("gravity.model=point_mass", "gravity.body=bennu", "gravity.latitude_deg=0")
    body = BODIES["bennu"]
    omega = 2.0 * math.pi / body.spin_period_s
    g_eff = effective_acceleration(gravity, (0.0, 0.0, 0.0))
    np.testing.assert_allclose(g_eff, [0.0, 0.0, -(body.gm_m3_s2 / body.radius_m ** 2 - omega ** 2 * body.radius_m)],
                               rtol=1e-12)


@pytest.mark.parametrize("overrides, message", [
    (["gravity.model=point_mass", "gravity.body=vesta"], "gravity.body = 'vesta': must be none, kamooalewa, ryugu, bennu"),
    (["gravity.body=ryugu"], "gravity.body = 'ryugu': needs gravity.model = point_mass"),
    (["gravity.model=point_mass", "gravity.body=ryugu", "gravity.gm_m3_s2=5"],
     "gravity.gm_m3_s2 = 5.0: set by gravity.body = ryugu"),
    (["gravity.model=point_mass", "gravity.body=bennu", "gravity.latitude_deg=100"],
     "gravity.latitude_deg = 100.0: must be in [-90, 90]"),
    (["gravity.latitude_deg=-91"], "gravity.latitude_deg = -91.0: must be in [-90, 90]"),
    (["gravity.latitude_deg=.nan"], "gravity.latitude_deg = nan: must be finite"),
    (["gravity.body=3"], "gravity.body = 3: must be a string"),
])
def test_bad_presets_and_latitudes_are_one_line_naming_the_key(overrides, message):
    with pytest.raises(ConfigError) as info:
        scenario.build(config.load(None, overrides))
    text = str(info.value)
    assert text.startswith(message) and "\n" not in text, text


# --- the ballistic flight the planner aims ---------------------------------------------------

def test_ballistic_flight_is_the_rigid_body_eq_1_without_contact_and_keeps_the_jacobi_integral():
    # fly() writes the Coriolis and centrifugal terms out by hand; dynamics.rhs is the rover's
    # eq. 1. Same flight, same landing point; and the Jacobi integral holds along it.
    gravity = _gravity("gravity.model=point_mass", "gravity.body=bennu", "gravity.latitude_deg=20")
    r0 = np.array([0.3, -0.2, 0.1002])
    v0 = takeoff_velocity(0.02, CAL.theta_h_rad, 0.7, gravity, r0)
    end = fly(r0, v0, gravity)
    y0 = np.zeros(STATE_SIZE)
    y0[0:3], y0[3:6], y0[9] = r0, v0, 1.0
    model = RoverModel()
    sol = solve_ivp(rhs, (0.0, end.flight_time_s), y0, method="DOP853", rtol=1e-12, atol=1e-14,
                    args=(model, gravity))
    np.testing.assert_allclose(sol.y[0:3, -1], end.position_m, rtol=0, atol=1e-8)
    y_end = y0.copy()
    y_end[0:3], y_end[3:6] = end.position_m, end.velocity_m_s
    assert jacobi_integral(y_end, gravity) == pytest.approx(jacobi_integral(y0, gravity), rel=1e-10)
    assert end.position_m[2] == pytest.approx(r0[2], abs=1e-12)


# --- shooting == eq. 31 where eq. 31 is exact ------------------------------------------------

@pytest.mark.parametrize("target", [0.5, 2.0, 10.0, 50.0])
@pytest.mark.parametrize("heading_deg", [0.0, 120.0])
def test_shooting_reproduces_eq_31_in_uniform_gravity(target, heading_deg):
    paper = plan_hop(target, CAL, G, 1000.0, OMEGA_F0, 0.05)
    shot = plan_hop_shooting(target, CAL, UniformGravity(G), 1000.0, OMEGA_F0, 0.05, math.radians(heading_deg))
    # Measured: agreement to 1e-14 relative (the flight is a parabola DOP853 integrates exactly).
    assert shot.beta_rad_s2 == pytest.approx(paper.beta_rad_s2, rel=1e-10)
    assert shot.v_h_m_s == pytest.approx(paper.v_h_m_s, rel=1e-10)
    assert shot.flight_time_s == pytest.approx(paper.flight_time_s, rel=1e-10)


def test_shooting_to_a_landing_height_matches_the_closed_form_parabola():
    # The centre of mass comes down 2 cm above where it took off (a corner touching first):
    # range = v cos(theta) (v sin(theta) + sqrt(v^2 sin^2(theta) - 2 g dz)) / g.
    dz = 0.02
    shot = plan_hop_shooting(2.0, CAL, UniformGravity(G), 1000.0, OMEGA_F0, 0.05, 0.0,
                             landing_height_m=CAL.z_m + dz)
    v, th = shot.v_h_m_s, CAL.theta_h_rad
    vz = v * math.sin(th)
    assert v * math.cos(th) * (vz + math.sqrt(vz * vz - 2.0 * G * dz)) / G == pytest.approx(2.0, rel=1e-10)
    assert shot.beta_rad_s2 > plan_hop(2.0, CAL, G, 1000.0, OMEGA_F0, 0.05).beta_rad_s2


# --- where eq. 31 is wrong ---------------------------------------------------------------------

@pytest.mark.parametrize("body, heading_deg, target, eq31_error_at_least", [
    ("bennu", 180.0, 10.0, 1.0),     # measured +110.6 %
    ("bennu", 0.0, 2.0, 0.7),        # measured +73.5 %
    ("ryugu", 0.0, 10.0, 0.10),      # measured +11.6 %
    ("ryugu", 180.0, 50.0, 0.25),    # measured +27.4 %
])
def test_on_a_rotating_body_shooting_lands_closer_than_eq_31(body, heading_deg, target, eq31_error_at_least):
    gravity = _gravity("gravity.model=point_mass", f"gravity.body={body}", "gravity.latitude_deg=0")
    g_surface = BODIES[body].gm_m3_s2 / BODIES[body].radius_m ** 2
    heading = math.radians(heading_deg)
    paper = plan_hop(target, CAL, g_surface, 1000.0, OMEGA_F0, 0.05)
    shot = plan_hop_shooting(target, CAL, gravity, 1000.0, OMEGA_F0, 0.05, heading)
    paper_error = _landing(paper.beta_rad_s2, gravity, heading).distance_m / target - 1.0
    shot_error = _landing(shot.beta_rad_s2, gravity, heading).distance_m / target - 1.0
    print(f"{body} equator, heading {heading_deg:g} deg, {target:g} m: eq. 31 lands {100 * paper_error:+.2f} %, "
          f"shooting {100 * shot_error:+.2e} %")
    assert abs(paper_error) > eq31_error_at_least
    assert abs(shot_error) < 1e-8


def test_at_the_pole_the_spin_only_turns_the_landing_point_by_minus_omega_t():
    # Kamo'oalewa's pole, 10 m: eq. 31 with the local g overshoots by 7.4 % (the field of a
    # 20.5 m sphere weakens and tilts along the tangent plane). The spin axis runs through the
    # take-off point, so in inertial space the flight stays in its vertical plane and the
    # rotating frame only turns under it: the shooting hop lands 10 m out, at the azimuth
    # heading - Omega T (T = 2721 s, Omega T = 577 deg).
    gravity = _gravity("gravity.model=point_mass", "gravity.body=kamooalewa")
    g_surface = BODIES["kamooalewa"].gm_m3_s2 / BODIES["kamooalewa"].radius_m ** 2
    paper = plan_hop(10.0, CAL, g_surface, 1000.0, OMEGA_F0, 0.05)
    shot = plan_hop_shooting(10.0, CAL, gravity, 1000.0, OMEGA_F0, 0.05, 0.0)
    assert _landing(paper.beta_rad_s2, gravity).distance_m == pytest.approx(10.74, abs=0.02)
    end = _landing(shot.beta_rad_s2, gravity)
    assert end.distance_m == pytest.approx(10.0, rel=1e-9)
    turn = -float(gravity.spin_rad_s[2]) * end.flight_time_s
    azimuth = math.atan2(end.position_m[1], end.position_m[0])
    assert abs(math.degrees(math.remainder(azimuth - turn, 2.0 * math.pi))) < 0.1


def test_no_hop_comes_back_at_kamooalewas_equator():
    gravity = _gravity("gravity.model=point_mass", "gravity.body=kamooalewa", "gravity.latitude_deg=0")
    with pytest.raises(PlanError, match="centrifugal acceleration exceeds gravity"):
        plan_hop_shooting(1.0, CAL, gravity, 1000.0, OMEGA_F0, 0.05, 0.0)


def test_an_eastward_hop_at_bennus_equator_has_a_longest_range():
    # Lifted by the Coriolis term, a long eastward hop flies so long that it is turned back west.
    gravity = _gravity("gravity.model=point_mass", "gravity.body=bennu", "gravity.latitude_deg=0")
    with pytest.raises(PlanError, match=r"beyond the longest hop along this heading from here \(about 9\.5"):
        plan_hop_shooting(10.0, CAL, gravity, 1000.0, OMEGA_F0, 0.05, 0.0)


@pytest.mark.parametrize("beta_max, omega_f0, match", [
    (50.0, OMEGA_F0, "exceeds beta_max = 50"), (1000.0, 5.0, "flywheel cannot supply the momentum"),
])
def test_shooting_respects_the_brake_limits(beta_max, omega_f0, match):
    with pytest.raises(PlanError, match=match):
        plan_hop_shooting(10.0, CAL, UniformGravity(G), beta_max, omega_f0, 0.05, 0.0)
