"""The trial-hop planner (paper eqs. 30-31) without ROS: numbers, limits, hop directions, the
controller's settings and the strategy's decisions the node and the studies share."""

import math

import numpy as np
import pytest

from hop_sim import config, scenario
from hop_sim.control import planner, strategy
from hop_sim.control.planner import (
    PlanError,
    calibrate,
    choose_direction,
    plan_hop,
    plan_hop_shooting,
    wrap_angle,
    yaw_of,
)
from hop_sim.control.settings import CONTROLLER_DEFAULTS, Settings
from hop_sim.errors import ConfigError
from hop_sim.model.attitude import quat_from_rotvec, quat_multiply, rotation_matrix
from hop_sim.model.flywheel import BrakeCommand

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
    # Once answered with beta = 0 and success: a hop too short to leave the rest speed.
    (5e-324, r"needs a take-off at 0 m/s, below 0.0001 m/s .*too short for a hop"),
    (1e-6, r"needs a take-off at 1.\d+e-05 m/s, below 0.0001 m/s"),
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


def _old_node_yaw(q) -> float:
    """How the controller node read the yaw before it shared ``yaw_of`` with the studies."""
    rot = rotation_matrix(q)
    return math.atan2(rot[1, 0], rot[0, 0])


def test_yaw_of_a_level_rover_is_its_rotation_about_z_as_the_rotation_matrix_gives_it():
    yaws = np.linspace(-math.pi + 1e-3, math.pi - 1e-3, 2001)
    for yaw in yaws:
        q = quat_from_rotvec([0.0, 0.0, yaw])
        assert yaw_of(q) == pytest.approx(yaw, abs=1e-12)
        assert abs(yaw_of(q) - _old_node_yaw(q)) <= 1e-12


def test_yaw_of_a_tilted_rover_is_the_heading_of_its_body_x_axis():
    rotvecs = np.random.default_rng(12).normal(scale=0.3, size=(500, 3))
    for q in quat_from_rotvec(rotvecs):
        x_axis = rotation_matrix(q)[:, 0]
        assert yaw_of(q) == pytest.approx(math.atan2(x_axis[1], x_axis[0]), abs=1e-12)
        assert abs(wrap_angle(yaw_of(q) - _old_node_yaw(q))) <= 1e-12


def test_the_strategy_reads_the_yaw_from_the_state_quaternion():
    state = np.zeros(13)
    state[6:10] = quat_from_rotvec([0.0, 0.0, math.radians(90.0)])
    assert yaw_of(state[6:10]) == pytest.approx(math.radians(90.0), abs=1e-15)
    assert strategy.direction(math.radians(100.0), state) == choose_direction(math.radians(100.0),
                                                                              yaw_of(state[6:10]))


def test_controller_defaults_are_the_simulators_where_they_are_the_same_quantity():
    assert CONTROLLER_DEFAULTS == {
        "beta_trial_rad_s2": 20.0, "beta_max_rad_s2": 1000.0, "omega_f0_rad_s": 5000.0 * 2.0 * math.pi / 60.0,
        "t_c_s": 0.05, "g_m_s2": 1.0e-4, "calibration_radius_m": 1.0, "hop_timeout_s": 120.0, "method": "paper",
        "hop_to_max_hops": 10, "hop_to_range_m": 50.0}
    assert CONTROLLER_DEFAULTS["omega_f0_rad_s"] == config.DEFAULTS["brake.omega_f0_rad_s"]
    assert CONTROLLER_DEFAULTS["t_c_s"] == config.DEFAULTS["brake.t_c_s"]
    assert CONTROLLER_DEFAULTS["g_m_s2"] == config.DEFAULTS["gravity.g_m_s2"]
    settings = Settings()
    assert {key: getattr(settings, key) for key in CONTROLLER_DEFAULTS} == CONTROLLER_DEFAULTS
    assert settings.follow == "touchdown"


@pytest.mark.parametrize("override, message", [
    ({"beta_trial_rad_s2": 0.0}, "beta_trial_rad_s2 = 0.0: must be a finite number > 0"),
    ({"g_m_s2": -1.0}, "g_m_s2 = -1.0: must be a finite number > 0"),
    ({"hop_timeout_s": math.inf}, "hop_timeout_s = inf: must be a finite number > 0"),
    ({"method": "bogus"}, "method = 'bogus': must be one of paper, shooting, model"),
    ({"follow": "takeoff"}, "follow = 'takeoff': must be touchdown or rest"),
    ({"hop_to_max_hops": 0}, "hop_to_max_hops = 0: must be an integer >= 1"),
    ({"hop_to_max_hops": 2.5}, "hop_to_max_hops = 2.5: must be an integer >= 1"),
    ({"hop_to_range_m": -5.0}, "hop_to_range_m = -5.0: must be a finite number > 0"),
])
def test_settings_out_of_range_are_one_line_naming_the_parameter(override, message):
    with pytest.raises(ConfigError, match=f"^{message}$".replace("(", r"\(").replace(")", r"\)")):
        Settings(**override)


@pytest.mark.parametrize("method, target, match", [
    ("bogus", 1.0, "available methods are paper, shooting, model"), ("paper", -1.0, "must be a finite number > 0"),
    ("shooting", math.nan, "must be a finite number > 0"), ("paper", math.inf, "must be a finite number > 0"),
])
def test_a_request_the_planner_cannot_take_is_refused_before_any_trial_hop(method, target, match):
    with pytest.raises(PlanError, match=match):
        strategy.check_request(method, target)


def test_a_trial_is_needed_without_a_calibration_or_beyond_its_radius():
    settings = Settings(calibration_radius_m=1.0)
    cal = _calibration()
    assert strategy.needs_trial(None, 0.0, 0.0, settings)
    assert not strategy.needs_trial(cal, 0.6, 0.8, settings)
    assert strategy.needs_trial(cal, 0.6, 0.81, settings)


def test_the_strategys_plan_is_eq_31_or_shooting_from_the_rover_at_the_trials_height():
    settings = Settings()
    cal = calibrate(0.0065, 20.0, math.radians(60.0), 0.1, 0.2, 0.15)
    gravity = scenario.gravity_from_config(config.merge({}))
    assert strategy.plan("paper", 2.0, cal, gravity, settings, 0.3, (0.5, 0.5)) == plan_hop(
        2.0, cal, settings.g_m_s2, settings.beta_max_rad_s2, settings.omega_f0_rad_s, settings.t_c_s)
    assert strategy.plan("shooting", 2.0, cal, gravity, settings, 0.3, (0.5, -0.5)) == plan_hop_shooting(
        2.0, cal, gravity, settings.beta_max_rad_s2, settings.omega_f0_rad_s, settings.t_c_s, 0.3,
        position_m=(0.5, -0.5, 0.15))


@pytest.mark.parametrize("face_turn, yaw", [((0.0, 0.0, 0.0), 0.0), ((0.5 * math.pi, 0.0, 0.0), 0.0),
                                            ((-0.5 * math.pi, 0.0, 0.0), 0.0), ((0.0, 0.5 * math.pi, 0.0), 0.0),
                                            ((0.0, -0.5 * math.pi, 0.0), 0.0), ((math.pi, 0.0, 0.0), 0.3)])
def test_on_whichever_face_it_rests_the_rover_hops_along_the_planned_heading(face_turn, yaw):
    # A cube comes to rest on any of its six faces after a hop (measured on flat ground: body
    # -z, -x and +x up for beta 40, 67 and 80). Turned onto each face (the last also yawed),
    # the pair and sign chosen for a heading take off along the planned heading, and only the
    # two level pairs are offered.
    sc = scenario.build(config.load())
    state = sc.start_state().copy()
    turn = quat_multiply(quat_from_rotvec([0.0, 0.0, yaw]), quat_from_rotvec(face_turn))
    state[6:10] = quat_multiply(turn, state[6:10])
    assert len(planner.hop_directions(state[6:10])) == 4
    for heading_deg in (0.0, 100.0):
        pair, sign, planned = planner.choose_direction_for(math.radians(heading_deg), state[6:10])
        assert abs(wrap_angle(planned - math.radians(heading_deg))) <= math.radians(45.0) + 1e-9
        brake = BrakeCommand(pair=pair, omega_f0_rad_s=sign * OMEGA_F0, beta_rad_s2=104.72, t_c_s=0.05)
        takeoff = sc.simulation.run(state, brake, follow="takeoff").takeoff
        vx, vy, _ = takeoff.velocity_m_s
        assert abs(math.degrees(wrap_angle(math.atan2(vy, vx) - planned))) < 0.01, (pair, sign)

