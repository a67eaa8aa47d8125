"""The paper's control strategy (§3.2, SPEC §6): trial hop -> k -> beta for a target distance.

- eq. 30: v_h = k beta, so a trial hop at beta_trial calibrates k = v_h / beta_trial;
- eq. 31: d_h = v_h^2 sin(2 theta_h) / g on flat ground in uniform gravity, so the take-off
  speed for a target is v_h = sqrt(d_h g / sin(2 theta_h)) with the trial's theta_h;
- beta = v_h / k.

Three methods give beta (``METHODS``): ``"paper"`` is eqs. 31 and 30 as the paper writes them,
with a given local g. ``"shooting"`` keeps eq. 30 and the trial's theta_h but replaces eq. 31:
it integrates the centre of mass's ballistic flight in the actual gravity field and frame
(``hop_sim.sim.ballistic``: point-mass gravity, Coriolis and centrifugal terms of the spinning
asteroid; uniform gravity is the flat case) and solves range(beta) = target by ``brentq``. The
take-off velocity is k beta at theta_h above the plane perpendicular to the local vertical
(against gravity, as ``hop_sim.sim.hop`` measures theta_h), along the heading in the terrain
frame; the flight lands where the centre of mass comes back down to its take-off height (or to
a given ``landing_height_m``) above the terrain plane, and the range is the horizontal distance
from the take-off point. With uniform gravity and the take-off height, that is eq. 31 exactly.
``"model"`` (``plan_hop_model``) finds the beta whose hop, as a model predicts it whole (the
caller's: ``strategy.model_predictor``), first touches down at the target.

Which way the rover hops follows from the wheel pair and the sign of its spin (see
`hop_sim.model.flywheel`): braking a pair spinning along +axis turns the shell about +axis, so the
y pair at +omega hops along body +x and the x pair at +omega along body -y: in general along
sign x (the pair's axis) x up. A heading is served by the hop nearest to it that the rover can
make on the face it rests on (``choose_direction_for``): after a hop a cube may rest on any of
its six faces, and the pairs that can tip it are the two whose axes lie level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from hop_sim.config import DEFAULTS
from hop_sim.errors import HopError
from hop_sim.model.attitude import rotation_matrix
from hop_sim.model.gravity import GravityModel
from hop_sim.sim.ballistic import effective_acceleration, fly
from hop_sim.sim.hop import up_direction

METHODS = ("paper", "shooting", "model")


class PlanError(HopError, ValueError):
    """A request the planner cannot meet; the message is the reason."""


class Stopped(PlanError):
    """A plan given up part way because its ``stopping()`` became true (a node shutting down,
    a goal cancelled)."""

    @classmethod
    def check(cls, stopping) -> None:
        """Raise ``Stopped`` when ``stopping`` (a callable, or None) says so."""
        if stopping is not None and stopping():
            raise cls("stopped")


@dataclass(frozen=True)
class Calibration:
    """What a trial hop taught: k and theta_h at a place."""

    k_m_s: float           # v_h / beta [m/s per rad/s^2 = m s]
    theta_h_rad: float
    x_m: float             # where it holds: the trial hop's take-off position
    y_m: float
    beta_trial_rad_s2: float
    z_m: float = 0.0       # the trial's take-off height of the centre of mass

    def valid_at(self, x_m: float, y_m: float, radius_m: float) -> bool:
        return math.hypot(x_m - self.x_m, y_m - self.y_m) <= radius_m


@dataclass(frozen=True)
class Plan:
    beta_rad_s2: float
    v_h_m_s: float
    theta_h_rad: float
    flight_time_s: float


def calibrate(v_h_m_s: float, beta_trial_rad_s2: float, theta_h_rad: float, x_m: float,
              y_m: float, z_m: float = 0.0) -> Calibration:
    """Eq. 30 from one trial hop."""
    if not (math.isfinite(v_h_m_s) and v_h_m_s > 0):
        raise PlanError(f"trial hop took off at v_h = {v_h_m_s!r} m/s: cannot calibrate k")
    if not beta_trial_rad_s2 > 0:
        raise PlanError(f"beta_trial = {beta_trial_rad_s2!r} rad/s^2: must be > 0")
    return Calibration(v_h_m_s / beta_trial_rad_s2, theta_h_rad, x_m, y_m, beta_trial_rad_s2, z_m)


# A plan slower than this at take-off is no hop: it is the speed below which the simulation
# counts the rover at rest (``hop.settle_speed_m_s``).
MIN_TAKEOFF_SPEED_M_S = DEFAULTS["hop.settle_speed_m_s"]


def _check_target(target_distance_m: float) -> None:
    if not math.isfinite(target_distance_m):
        raise PlanError(f"target_distance = {target_distance_m!r}: must be a finite number")
    if target_distance_m <= 0:
        raise PlanError(f"target_distance = {target_distance_m!r} m: must be > 0")


def _check_beta(beta: float, target_distance_m: float, beta_max_rad_s2: float, omega_f0_rad_s: float,
                t_c_s: float, k_m_s: float) -> None:
    if not k_m_s * beta >= MIN_TAKEOFF_SPEED_M_S:
        raise PlanError(f"target_distance = {target_distance_m!r} m needs a take-off at {k_m_s * beta:.3g} m/s, "
                        f"below {MIN_TAKEOFF_SPEED_M_S:g} m/s (the speed the rover counts as at rest): too short "
                        "for a hop")
    if beta > beta_max_rad_s2:
        raise PlanError(f"beta = {beta:.4g} rad/s^2 needed for {target_distance_m:g} m exceeds "
                        f"beta_max = {beta_max_rad_s2:g} rad/s^2")
    if beta * t_c_s > abs(omega_f0_rad_s):
        raise PlanError(f"beta t_c = {beta * t_c_s:.4g} rad/s exceeds the wheel speed omega_f0 = "
                        f"{abs(omega_f0_rad_s):.4g} rad/s: the flywheel cannot supply the momentum")


def _eq31_speed(target_distance_m: float, theta_h_rad: float, g_m_s2: float) -> float:
    s2 = math.sin(2.0 * theta_h_rad)
    if not s2 > 1e-9:
        raise PlanError(f"trial take-off angle {math.degrees(theta_h_rad):.2f} deg gives "
                        "no ballistic range (sin 2 theta_h <= 0)")
    return math.sqrt(target_distance_m * g_m_s2 / s2)


def plan_hop(target_distance_m: float, calibration: Calibration, g_m_s2: float,
             beta_max_rad_s2: float, omega_f0_rad_s: float, t_c_s: float) -> Plan:
    """Eqs. 31 and 30 for a target distance; raises PlanError with the reason."""
    _check_target(target_distance_m)
    v_h = _eq31_speed(target_distance_m, calibration.theta_h_rad, g_m_s2)
    beta = v_h / calibration.k_m_s
    _check_beta(beta, target_distance_m, beta_max_rad_s2, omega_f0_rad_s, t_c_s, calibration.k_m_s)
    return Plan(beta, v_h, calibration.theta_h_rad, 2.0 * v_h * math.sin(calibration.theta_h_rad) / g_m_s2)


def takeoff_velocity(speed_m_s: float, theta_h_rad: float, heading_rad: float, gravity: GravityModel,
                     position_m) -> np.ndarray:
    """The take-off velocity (terrain frame) of speed ``speed_m_s`` at ``theta_h_rad`` above the
    plane perpendicular to the local vertical at ``position_m``, along ``heading_rad`` (about +z
    from +x, projected onto that plane)."""
    up = up_direction(gravity, np.asarray(position_m, dtype=float))
    along = np.array([math.cos(heading_rad), math.sin(heading_rad), 0.0])
    along -= (along @ up) * up
    along /= np.linalg.norm(along)
    return speed_m_s * (math.cos(theta_h_rad) * along + math.sin(theta_h_rad) * up)


def plan_hop_shooting(target_distance_m: float, calibration: Calibration, gravity: GravityModel,
                      beta_max_rad_s2: float, omega_f0_rad_s: float, t_c_s: float, heading_rad: float,
                      position_m=None, landing_height_m: float | None = None) -> Plan:
    """The least beta whose integrated ballistic flight lands ``target_distance_m`` from the
    take-off point.

    The flight starts at ``position_m`` (the centre of mass at take-off, terrain frame; default:
    the calibration's take-off point) with ``takeoff_velocity(k beta, theta_h, heading_rad)``
    and ends where the centre of mass comes down to ``landing_height_m`` (default: its take-off
    height), as ``hop_sim.sim.ballistic.fly`` integrates it; its range is the horizontal distance
    from the take-off point. On a spinning body the range need not grow with beta (an eastward
    hop at the equator is lifted, flies long and is turned back west by the Coriolis term), so
    beta is scanned upwards in steps of 10% from below eq. 31's value for the effective vertical
    gravity (gravity plus centrifugal) at the take-off point, up to ``beta_max_rad_s2``, and
    ``brentq`` refines the first step whose range reaches the target. Raises PlanError with the
    reason when the range stops growing, or the flight stops coming down, short of the target.
    """
    _check_target(target_distance_m)
    if not math.isfinite(heading_rad):
        raise PlanError(f"heading = {heading_rad!r}: must be a finite number")
    k, theta = calibration.k_m_s, calibration.theta_h_rad
    r0 = np.array((calibration.x_m, calibration.y_m, calibration.z_m) if position_m is None else position_m,
                  dtype=float)
    g_up = -float(effective_acceleration(gravity, r0) @ up_direction(gravity, r0))
    if not g_up > 0.0:
        raise PlanError(f"the centrifugal acceleration exceeds gravity at the take-off point (effective "
                        f"vertical gravity {g_up:.3g} m/s^2): a hop does not come back down")
    beta_guess = _eq31_speed(target_distance_m, theta, g_up) / k

    def landing(beta: float):
        return fly(r0, takeoff_velocity(k * beta, theta, heading_rad, gravity, r0), gravity, landing_height_m)

    def miss(beta: float) -> float:
        end = landing(beta)
        return target_distance_m if end is None else end.distance_m - target_distance_m

    lo = min(0.25 * beta_guess, beta_max_rad_s2)
    lo_range = landing(lo)
    for _ in range(60):
        if lo_range is not None and lo_range.distance_m < target_distance_m:
            break
        lo *= 0.5
        lo_range = landing(lo)
    else:
        raise PlanError(f"no hop along this heading lands short of {target_distance_m:g} m")
    while True:
        hi = min(1.1 * lo, beta_max_rad_s2)
        hi_range = landing(hi)
        if hi_range is None:
            raise PlanError(f"{target_distance_m:g} m is beyond the longest hop that comes back down here "
                            f"(about {lo_range.distance_m:.4g} m at beta = {lo:.4g} rad/s^2)")
        if hi_range.distance_m >= target_distance_m:
            break
        if hi_range.distance_m <= lo_range.distance_m:
            raise PlanError(f"{target_distance_m:g} m is beyond the longest hop along this heading from here "
                            f"(about {lo_range.distance_m:.4g} m at beta = {lo:.4g} rad/s^2)")
        if hi == beta_max_rad_s2:
            raise PlanError(f"beta needed for {target_distance_m:g} m exceeds beta_max = {beta_max_rad_s2:g} "
                            f"rad/s^2 (the hop at beta_max lands {hi_range.distance_m:.4g} m away)")
        lo, lo_range = hi, hi_range
    beta = brentq(miss, lo, hi, xtol=1e-13 * hi, rtol=4.0 * np.finfo(float).eps)
    end = landing(beta)
    if end is None or abs(end.distance_m - target_distance_m) > 1e-6 * target_distance_m:
        raise PlanError(f"no hop along this heading lands at {target_distance_m:g} m: the range jumps "
                        f"near beta = {beta:.4g} rad/s^2")
    _check_beta(beta, target_distance_m, beta_max_rad_s2, omega_f0_rad_s, t_c_s, k)
    return Plan(beta, k * beta, theta, end.flight_time_s)


@dataclass(frozen=True)
class Prediction:
    """What a model predicts for a hop at some beta: the first touchdown's distance from the
    take-off point (m), the take-off speed and angle, and the time from take-off to touchdown."""

    distance_m: float
    v_h_m_s: float
    theta_h_rad: float
    flight_time_s: float


#: ``plan_hop_model``: beta is bracketed in steps of this factor, then refined to this relative
#: width (a distance grows about as beta^2, so to about twice that share of the target).
MODEL_BRACKET_STEP = 1.25
MODEL_BETA_RTOL = 2e-4
MODEL_MAX_PREDICTIONS = 40


def plan_hop_model(target_distance_m: float, predict, beta_guess: float, beta_max_rad_s2: float,
                   omega_f0_rad_s: float, t_c_s: float) -> Plan:
    """The beta whose predicted first touchdown lands ``target_distance_m`` from the take-off
    point, ``predict(beta) -> Prediction | None`` being a model of the whole hop (``None``: no
    take-off or no touchdown at that beta). Starting from ``beta_guess`` (e.g. eqs. 30-31's),
    beta is stepped by ``MODEL_BRACKET_STEP`` up or down until the predicted distance brackets
    the target, then refined by ``brentq`` to ``MODEL_BETA_RTOL``; no more than
    ``MODEL_MAX_PREDICTIONS`` predictions in all. Raises PlanError with the reason: the target
    beyond the hop at ``beta_max``, no bracket, or a predicted distance that jumps across the
    target (a take-off that changes its kind there)."""
    _check_target(target_distance_m)
    if not (math.isfinite(beta_guess) and beta_guess > 0.0):
        raise PlanError(f"beta guess {beta_guess!r} rad/s^2: must be a finite number > 0")
    seen: dict[float, Prediction | None] = {}

    def predicted(beta: float) -> Prediction | None:
        if beta not in seen:
            if len(seen) >= MODEL_MAX_PREDICTIONS:
                raise PlanError(f"no beta found for {target_distance_m:g} m in {MODEL_MAX_PREDICTIONS} predicted hops")
            seen[beta] = predict(beta)
        return seen[beta]

    def short_by(beta: float) -> float:
        p = predicted(beta)
        return -target_distance_m if p is None else p.distance_m - target_distance_m

    lo = hi = min(beta_guess, beta_max_rad_s2)
    if short_by(lo) < 0.0:
        while short_by(hi) < 0.0:
            if hi >= beta_max_rad_s2:
                far = predicted(hi)
                raise PlanError(f"beta needed for {target_distance_m:g} m exceeds beta_max = {beta_max_rad_s2:g} "
                                f"rad/s^2 (the predicted hop there lands "
                                f"{'nowhere' if far is None else f'{far.distance_m:.4g} m away'})")
            lo, hi = hi, min(hi * MODEL_BRACKET_STEP, beta_max_rad_s2)
    else:
        while short_by(lo) >= 0.0:
            hi, lo = lo, lo / MODEL_BRACKET_STEP
    beta = brentq(short_by, lo, hi, xtol=MODEL_BETA_RTOL * lo, rtol=MODEL_BETA_RTOL)
    best = min((b for b in seen if seen[b] is not None), key=lambda b: abs(short_by(b)))
    if abs(short_by(best)) > 0.01 * target_distance_m:
        raise PlanError(f"no hop lands at {target_distance_m:g} m: the predicted distance jumps across it "
                        f"near beta = {beta:.4g} rad/s^2")
    p = predicted(best)
    k_m_s = p.v_h_m_s / best
    _check_beta(best, target_distance_m, beta_max_rad_s2, omega_f0_rad_s, t_c_s, k_m_s)
    return Plan(best, p.v_h_m_s, p.theta_h_rad, p.flight_time_s)


def wrap_angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def yaw_of(quaternion_xyzw) -> float:
    """The rover's yaw (rad, about terrain +z from +x) from its attitude quaternion, scalar last
    (x, y, z, w): the heading of body +x projected onto the terrain plane, ``atan2(R10, R00)``
    of the unit quaternion's rotation matrix (``hop_sim.model.attitude.rotation_matrix``)."""
    x, y, z, w = (float(c) for c in quaternion_xyzw)
    return math.atan2(2.0 * (x * y + z * w), 1.0 - 2.0 * (y * y + z * z))


def hop_directions(quaternion_xyzw, up=(0.0, 0.0, 1.0)) -> list[tuple[float, str, float]]:
    """(heading, wheel pair, sign of omega_f0) of every hop the rover can make in its attitude
    (unit quaternion, scalar last): braking a pair turns the shell about the pair's positive
    axis ``a`` times the sign, so the rover tips and hops along ``sign a x up`` (the y pair at
    +omega on an upright rover: body +x). A pair whose axis is within 60 deg of ``up`` cannot
    tip the rover over an edge and is left out; for a cube resting on a face, four remain, and
    at least four in any attitude."""
    axes = rotation_matrix(np.asarray(quaternion_xyzw, dtype=float))
    vertical = np.asarray(up, dtype=float) / np.linalg.norm(up)
    options = []
    for column, pair in enumerate("xyz"):
        along = np.cross(axes[:, column], vertical)
        along -= vertical * float(along @ vertical)
        if np.linalg.norm(along) < 0.5:          # sin 30 deg: the axis is near the vertical
            continue
        for sign in (1.0, -1.0):
            options.append((math.atan2(sign * along[1], sign * along[0]), pair, sign))
    return options


def choose_direction_for(heading_rad: float, quaternion_xyzw) -> tuple[str, float, float]:
    """(wheel pair, sign of omega_f0, planned heading) of the hop nearest the requested heading
    that the rover can make in its attitude (``hop_directions``), on whichever face it rests."""
    if not math.isfinite(heading_rad):
        raise PlanError(f"heading = {heading_rad!r}: must be a finite number")
    # Of three orthogonal axes at most one lies within 60 deg of the vertical: never empty.
    heading, pair, sign = min(hop_directions(quaternion_xyzw), key=lambda o: abs(wrap_angle(heading_rad - o[0])))
    return pair, sign, wrap_angle(heading)


def choose_direction(heading_rad: float, yaw_rad: float) -> tuple[str, float, float]:
    """``choose_direction_for`` an upright rover turned by ``yaw_rad`` about +z."""
    return choose_direction_for(heading_rad, (0.0, 0.0, math.sin(0.5 * yaw_rad), math.cos(0.5 * yaw_rad)))
