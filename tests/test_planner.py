"""The trial-hop planner (paper eqs. 30-31) without ROS: numbers, limits, hop directions."""

import math

import pytest

from hop_sim.control.planner import PlanError, calibrate, choose_direction, plan_hop, wrap_angle
from hop_sim import config, scenario

G = 1.0e-4
OMEGA_F0 = 5000.0 * 2.0 * math.pi / 60.0


def _calibration(theta_deg: float = 60.0):
    return calibrate(v_h_m_s=0.0065, beta_trial_rad_s2=20.0, theta_h_rad=math.radians(theta_deg), x_m=0.0, y_m=0.0)


def test_k_is_v_h_over_beta_trial():
    assert _calibration().k_m_s == pytest.approx(0.0065 / 20.0, rel=1e-15)


def test_planned_speed_lands_at_the_target_by_eq_31():
    cal = _calibration(60.0)
    plan = plan_hop(2.0, cal, G, 1000.0, OMEGA_F0, 0.05)
    assert plan.v_h_m_s ** 2 / G * math.sin(2 * cal.theta_h_rad) == pytest.approx(2.0, rel=1e-12)
    assert plan.beta_rad_s2 == pytest.approx(plan.v_h_m_s / cal.k_m_s, rel=1e-15)
    assert plan.flight_time_s == pytest.approx(2 * plan.v_h_m_s * math.sin(cal.theta_h_rad) / G, rel=1e-15)


@pytest.mark.parametrize("distance, match", [
    (-1.0, "must be > 0"), (0.0, "must be > 0"), (math.nan, "finite"), (math.inf, "finite"),
    (1e7, "exceeds beta_max"),
])
def test_requests_the_planner_cannot_meet_say_why(distance, match):
    with pytest.raises(PlanError, match=match):
        plan_hop(distance, _calibration(), G, 1000.0, OMEGA_F0, 0.05)


def test_a_wheel_too_slow_for_the_brake_is_refused():
    with pytest.raises(PlanError, match="flywheel cannot supply the momentum"):
        plan_hop(50.0, _calibration(), G, 1e6, 5.0, 0.05)


def test_a_vertical_trial_take_off_gives_no_range():
    with pytest.raises(PlanError, match="no ballistic range"):
        plan_hop(1.0, _calibration(90.0), G, 1000.0, OMEGA_F0, 0.05)


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 180.0, -90.0, 30.0])
def test_the_chosen_pair_and_sign_take_off_along_the_planned_heading(heading_deg):
    pair, sign, planned = choose_direction(math.radians(heading_deg), yaw_rad=0.0)
    assert abs(math.degrees(planned) - round(heading_deg / 90.0) * 90.0) % 360.0 < 1e-9
    cfg = config.load(None, [f"brake.pair={pair}", f"brake.omega_f0_rad_s={sign * OMEGA_F0}"])
    takeoff = scenario.build(cfg).run("takeoff").takeoff
    vx, vy, _ = takeoff.velocity_m_s
    assert abs(math.degrees(wrap_angle(math.atan2(vy, vx) - planned))) < 0.01


def test_direction_accounts_for_the_rover_yaw():
    pair, sign, planned = choose_direction(math.radians(100.0), yaw_rad=math.radians(90.0))
    assert (pair, sign) == ("y", 1.0)  # body +x now points along terrain +y
    assert math.degrees(planned) == pytest.approx(90.0)
