"""The paper's control strategy (§3.2, SPEC §6): trial hop -> k -> beta for a target distance.

- eq. 30: v_h = k beta, so a trial hop at beta_trial calibrates k = v_h / beta_trial;
- eq. 31: d_h = v_h^2 sin(2 theta_h) / g on flat ground in uniform gravity, so the take-off
  speed for a target is v_h = sqrt(d_h g / sin(2 theta_h)) with the trial's theta_h;
- beta = v_h / k.

Which way the rover hops follows from the wheel pair and the sign of its spin (see
`hop_sim.flywheel`): braking a pair spinning along +axis turns the shell about +axis, so the
y pair at +omega hops along body +x and the x pair at +omega along body -y. A heading is
served by the body direction nearest to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# (body direction of the hop [rad], wheel pair, sign of omega_f0)
BODY_DIRECTIONS = ((0.0, "y", 1.0), (0.5 * math.pi, "x", -1.0),
                   (math.pi, "y", -1.0), (-0.5 * math.pi, "x", 1.0))


class PlanError(ValueError):
    """A request the planner cannot meet; the message is the reason."""


@dataclass(frozen=True)
class Calibration:
    """What a trial hop taught: k and theta_h at a place."""

    k_m_s: float           # v_h / beta [m/s per rad/s^2 = m s]
    theta_h_rad: float
    x_m: float             # where it holds: the trial hop's take-off position
    y_m: float
    beta_trial_rad_s2: float

    def valid_at(self, x_m: float, y_m: float, radius_m: float) -> bool:
        return math.hypot(x_m - self.x_m, y_m - self.y_m) <= radius_m


@dataclass(frozen=True)
class Plan:
    beta_rad_s2: float
    v_h_m_s: float
    theta_h_rad: float
    flight_time_s: float


def calibrate(v_h_m_s: float, beta_trial_rad_s2: float, theta_h_rad: float, x_m: float,
              y_m: float) -> Calibration:
    """Eq. 30 from one trial hop."""
    if not (math.isfinite(v_h_m_s) and v_h_m_s > 0):
        raise PlanError(f"trial hop took off at v_h = {v_h_m_s!r} m/s: cannot calibrate k")
    if not beta_trial_rad_s2 > 0:
        raise PlanError(f"beta_trial = {beta_trial_rad_s2!r} rad/s^2: must be > 0")
    return Calibration(v_h_m_s / beta_trial_rad_s2, theta_h_rad, x_m, y_m, beta_trial_rad_s2)


def plan_hop(target_distance_m: float, calibration: Calibration, g_m_s2: float,
             beta_max_rad_s2: float, omega_f0_rad_s: float, t_c_s: float) -> Plan:
    """Eqs. 31 and 30 for a target distance; raises PlanError with the reason."""
    if not math.isfinite(target_distance_m):
        raise PlanError(f"target_distance = {target_distance_m!r}: must be a finite number")
    if target_distance_m <= 0:
        raise PlanError(f"target_distance = {target_distance_m!r} m: must be > 0")
    s2 = math.sin(2.0 * calibration.theta_h_rad)
    if not s2 > 1e-9:
        raise PlanError(f"trial take-off angle {math.degrees(calibration.theta_h_rad):.2f} deg gives "
                        "no ballistic range (sin 2 theta_h <= 0)")
    v_h = math.sqrt(target_distance_m * g_m_s2 / s2)
    beta = v_h / calibration.k_m_s
    if beta > beta_max_rad_s2:
        raise PlanError(f"beta = {beta:.4g} rad/s^2 needed for {target_distance_m:g} m exceeds "
                        f"beta_max = {beta_max_rad_s2:g} rad/s^2")
    if beta * t_c_s > abs(omega_f0_rad_s):
        raise PlanError(f"beta t_c = {beta * t_c_s:.4g} rad/s exceeds the wheel speed omega_f0 = "
                        f"{abs(omega_f0_rad_s):.4g} rad/s: the flywheel cannot supply the momentum")
    return Plan(beta, v_h, calibration.theta_h_rad, 2.0 * v_h * math.sin(calibration.theta_h_rad) / g_m_s2)


def wrap_angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def choose_direction(heading_rad: float, yaw_rad: float) -> tuple[str, float, float]:
    """(wheel pair, sign of omega_f0, planned heading) for the body direction nearest the
    requested heading, given the rover's yaw."""
    if not math.isfinite(heading_rad):
        raise PlanError(f"heading = {heading_rad!r}: must be a finite number")
    body = wrap_angle(heading_rad - yaw_rad)
    angle, pair, sign = min(BODY_DIRECTIONS, key=lambda d: abs(wrap_angle(body - d[0])))
    return pair, sign, wrap_angle(yaw_rad + angle)
