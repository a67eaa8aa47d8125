"""The flywheels and the brake law of paper eq. 2, lock-up included."""

import math

import numpy as np
import pytest

from hop_sim.config import RPM
from hop_sim.errors import ConfigError
from hop_sim.model.flywheel import BrakeCommand, FlywheelSet


def test_ring_spin_inertia_is_m_r_squared():
    assert FlywheelSet().spin_inertia_kg_m2 == pytest.approx(1.0 * 0.10**2, rel=1e-15)
    assert FlywheelSet(mass_kg=2.0, diameter_m=0.5).spin_inertia_kg_m2 == pytest.approx(
        0.125, rel=1e-15)


def test_wheel_axes_are_the_pair_axes_in_order_px_mx_py_my_pz_mz():
    expected = np.array([[1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1]])
    np.testing.assert_array_equal(FlywheelSet().axes, expected)


def test_y_pair_at_omega_carries_2_m_r2_omega_along_plus_y():
    speeds = np.array([0.0, 0.0, 100.0, 100.0, 0.0, 0.0])
    np.testing.assert_allclose(FlywheelSet().momentum_body(speeds), [0.0, 2.0, 0.0],
                               rtol=1e-15, atol=0.0)


def test_default_brake_is_the_papers_y_pair_at_5000_rpm():
    brake = BrakeCommand()
    assert brake.pair == "y"
    assert brake.wheels == (2, 3)
    assert brake.omega_f0_rad_s == pytest.approx(523.599, abs=5e-4)
    assert brake.omega_f0_rad_s == pytest.approx(5000 * RPM, rel=1e-15)
    assert brake.beta_rad_s2 == 104.72
    assert brake.t_c_s == 0.05
    assert brake.t_lock_s is None
    np.testing.assert_array_equal(brake.relative_speeds(0.0),
                                  [0.0, 0.0, 5000 * RPM, 5000 * RPM, 0.0, 0.0])


def test_braked_speed_falls_by_beta_t_then_holds_at_omega_f0_minus_beta_t_c():
    brake = BrakeCommand(t_start_s=1.0)
    w0, beta = brake.omega_f0_rad_s, brake.beta_rad_s2
    assert brake.pair_speed(0.5) == w0
    assert brake.pair_speed(1.0) == w0
    assert brake.pair_speed(1.025) == pytest.approx(w0 - beta * 0.025, rel=1e-13)
    for t in (1.05, 1.2, 100.0):
        assert brake.pair_speed(t) == pytest.approx(w0 - beta * 0.05, rel=1e-13)
    speeds = brake.relative_speeds(1.025)
    assert speeds[2] == speeds[3] == brake.pair_speed(1.025)
    assert np.count_nonzero(speeds) == 2


def test_relative_acceleration_is_minus_beta_only_while_the_brake_acts():
    brake = BrakeCommand(t_start_s=1.0)
    for t, expected in ((0.999, 0.0), (1.0, -104.72), (1.049, -104.72), (1.05, 0.0), (2.0, 0.0)):
        accels = brake.relative_accels(t)
        np.testing.assert_array_equal(accels, [0.0, 0.0, expected, expected, 0.0, 0.0])


def test_a_negative_speed_is_braked_towards_zero():
    brake = BrakeCommand(pair="z", omega_f0_rad_s=-300.0, beta_rad_s2=100.0, t_c_s=1.0)
    assert brake.pair_speed(0.5) == pytest.approx(-250.0, rel=1e-15)
    assert brake.pair_accel(0.5) == 100.0
    assert brake.pair_speed(2.0) == pytest.approx(-200.0, rel=1e-15)


def test_a_brake_held_long_enough_locks_the_wheel_which_never_reverses():
    brake = BrakeCommand(omega_f0_rad_s=50.0, beta_rad_s2=100.0, t_c_s=1.0, t_start_s=0.2)
    assert brake.t_lock_s == pytest.approx(0.7, rel=1e-15)
    assert brake.t_stop_s == brake.t_lock_s
    assert brake.pair_speed(0.7 - 1e-9) == pytest.approx(1e-7, rel=1e-6)
    for t in (0.7, 0.8, 1.2, 1.3, 50.0):
        np.testing.assert_array_equal(brake.relative_speeds(t), np.zeros(6))
        np.testing.assert_array_equal(brake.relative_accels(t), np.zeros(6))


def test_breakpoints_are_the_brake_start_and_the_end_of_deceleration():
    assert BrakeCommand(t_start_s=0.3).breakpoints == pytest.approx((0.3, 0.35), rel=1e-15)
    locking = BrakeCommand(omega_f0_rad_s=50.0, beta_rad_s2=100.0, t_c_s=1.0)
    assert locking.breakpoints == pytest.approx((0.0, 0.5), rel=1e-15)
    assert locking.t_end_s == 1.0
    assert BrakeCommand(t_c_s=0.0).breakpoints == ()
    assert BrakeCommand(beta_rad_s2=0.0).breakpoints == ()
    assert BrakeCommand(omega_f0_rad_s=0.0).breakpoints == ()


@pytest.mark.parametrize("brake", [
    BrakeCommand(t_start_s=0.3),
    BrakeCommand(omega_f0_rad_s=50.0, beta_rad_s2=100.0, t_c_s=1.0),
])
def test_wheel_speed_is_continuous_at_every_breakpoint(brake):
    for t in brake.breakpoints:
        assert brake.pair_speed(t - 1e-12) == pytest.approx(brake.pair_speed(t), abs=1e-9)


@pytest.mark.parametrize("brake", [
    BrakeCommand(t_start_s=0.3, other_speeds_rad_s=(1.0, 2.0, 0.0, 0.0, 3.0, 4.0)),
    BrakeCommand(pair="x", omega_f0_rad_s=-50.0, beta_rad_s2=100.0, t_c_s=1.0),
])
def test_each_phase_is_the_law_inside_its_interval_and_its_left_limit_at_the_end(brake):
    cuts = sorted({0.0, *brake.breakpoints, 10.0})
    for a, b in zip(cuts[:-1], cuts[1:]):
        phase = brake.phase(a)
        for t in np.linspace(a, b, 7)[:-1]:
            np.testing.assert_allclose(phase.relative_speeds(t), brake.relative_speeds(t),
                                       rtol=0.0, atol=1e-12)
            np.testing.assert_array_equal(phase.relative_accels(t), brake.relative_accels(t))
        left = b - 1e-9
        assert phase.pair_speed(b) == pytest.approx(brake.pair_speed(left), abs=1e-6)
        assert phase.pair_accel(b) == brake.pair_accel(left)


def test_wheels_outside_the_braked_pair_keep_their_spun_up_speeds():
    others = (10.0, -20.0, 0.0, 0.0, 30.0, 40.0)
    brake = BrakeCommand(other_speeds_rad_s=others)
    for t in (0.0, 0.03, 1.0):
        speeds = brake.relative_speeds(t)
        np.testing.assert_array_equal(speeds[[0, 1, 4, 5]], [10.0, -20.0, 30.0, 40.0])
        np.testing.assert_array_equal(brake.relative_accels(t)[[0, 1, 4, 5]], np.zeros(4))


@pytest.mark.parametrize("kwargs, key", [
    ({"pair": "w"}, "brake.pair"),
    ({"omega_f0_rad_s": math.nan}, "brake.omega_f0_rad_s"),
    ({"omega_f0_rad_s": math.inf}, "brake.omega_f0_rad_s"),
    ({"beta_rad_s2": -1.0}, "brake.beta_rad_s2"),
    ({"beta_rad_s2": "fast"}, "brake.beta_rad_s2"),
    ({"t_c_s": -0.01}, "brake.t_c_s"),
    ({"t_c_s": math.nan}, "brake.t_c_s"),
    ({"t_start_s": -1.0}, "brake.t_start_s"),
    ({"other_speeds_rad_s": (1.0, 2.0)}, "brake.other_speeds_rad_s"),
    ({"other_speeds_rad_s": (0.0, 0.0, 5.0, 0.0, 0.0, 0.0)}, "brake.other_speeds_rad_s"),
    ({"other_speeds_rad_s": (math.nan, 0.0, 0.0, 0.0, 0.0, 0.0)}, "brake.other_speeds_rad_s"),
])
def test_invalid_brake_parameters_raise_naming_their_key(kwargs, key):
    with pytest.raises(ConfigError, match=rf"^{key} = .*: must") as info:
        BrakeCommand(**kwargs)
    assert info.value.key == key
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("kwargs, key", [
    ({"mass_kg": 0.0}, "rover.flywheels.mass_kg"),
    ({"mass_kg": -1.0}, "rover.flywheels.mass_kg"),
    ({"diameter_m": math.nan}, "rover.flywheels.diameter_m"),
])
def test_invalid_flywheel_parameters_raise_naming_their_key(kwargs, key):
    with pytest.raises(ConfigError, match=rf"^{key} = .*: must be a finite number > 0"):
        FlywheelSet(**kwargs)
