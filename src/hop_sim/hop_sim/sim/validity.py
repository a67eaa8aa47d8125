"""What a hop's results must satisfy before they are reported (physical validity).

The run checks each result where it decides it (``hop.HopSimulation``); a result that fails
ends the run with the reason as its error, so ``hop takeoff``, the studies and the simulator
node report it alike. The checks:

- **Take-off upward**: the take-off velocity has a positive component along the local
  vertical (``theta_h > 0``).
- **No faster than the energy allows**: ``v_h <= sqrt(2 E / m + 2 a d)``. ``E`` is the kinetic
  energy at the start: the six wheels' relative to the shell (``1/2 I_f sum omega_i^2``, the
  braked pair at ``omega_f0``) and the rover's own; ``a d`` the work per unit mass that gravity
  less the centrifugal term (``a`` its magnitude at the start) does over a drop of the hull's
  diameter ``d``. The brake dissipates while the shell's rate about the pair's axis changes
  more slowly than the brake changes the wheels' (so the brake torque opposes their relative
  motion), and the contact dissipates apart from the little elastic energy of the start;
  ``SPEED_BOUND_MARGIN`` covers what those assumptions leave. A violation means the
  integration went wrong (a tolerance too loose, a frame that spins too fast), not physics.
- **Touchdown conserves the flight's energy**: between take-off and touchdown the centre of
  mass flies freely, so ``1/2 v^2 + U`` is the same at both ends, with ``U`` the potential of
  gravity less the centrifugal term (the Coriolis force does no work); checked to
  ``FLIGHT_ENERGY_RTOL`` of the larger of the two energies.
- **At rest, not inside the terrain**: no contact element deeper than ``REST_DEPTH_M``
  (resting penetrations are about 1e-9 m on flat ground and 30-110 micrometres on the rock
  presets, where few small faces carry the weight).
- **Escape**: a take-off whose inertial speed exceeds the escape speed of a point-mass body
  never comes back (``escape_speed``); the run then ends "escaped" instead of waiting for a
  touchdown.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from hop_sim.model.flywheel import BrakeCommand
from hop_sim.model.gravity import GravityModel, PointMassGravity
from hop_sim.model.rover import RoverModel
from hop_sim.sim.ballistic import effective_acceleration
from hop_sim.sim.dynamics import rate_in_frame

__all__ = ["FLIGHT_ENERGY_RTOL", "REST_DEPTH_M", "SPEED_BOUND_MARGIN", "escape_speed", "rest_problem",
           "speed_bound", "takeoff_problem", "touchdown_problem"]

SPEED_BOUND_MARGIN = 2.0
FLIGHT_ENERGY_RTOL = 1e-6
REST_DEPTH_M = 1e-3


def speed_bound(model: RoverModel, gravity: GravityModel, y0: NDArray[np.float64], brake: BrakeCommand | None,
                hull_radius_m: float) -> float:
    """The largest take-off speed (m/s) the energy of a run from ``y0`` with ``brake`` allows,
    times ``SPEED_BOUND_MARGIN`` (module docstring)."""
    wheels = np.zeros(6) if brake is None else np.array(brake.other_speeds_rad_s, dtype=float)
    if brake is not None:
        wheels[list(brake.wheels)] = brake.omega_f0_rad_s
    rate = rate_in_frame(y0, gravity)
    energy = (0.5 * model.flywheels.spin_inertia_kg_m2 * float(wheels @ wheels)
              + 0.5 * model.mass_kg * float(y0[3:6] @ y0[3:6]) + 0.5 * float(rate @ model.inertia @ rate))
    work = float(np.linalg.norm(effective_acceleration(gravity, y0[0:3]))) * 2.0 * hull_radius_m
    return SPEED_BOUND_MARGIN * math.sqrt(2.0 * energy / model.mass_kg + 2.0 * work)


def takeoff_problem(v_h_m_s: float, theta_h_rad: float, bound_m_s: float) -> str | None:
    """Why a take-off is not physical, or ``None``."""
    if not (math.isfinite(v_h_m_s) and math.isfinite(theta_h_rad)):
        return f"implausible take-off: v_h = {v_h_m_s!r}, theta_h = {theta_h_rad!r} (not finite)"
    if not theta_h_rad > 0.0:
        return (f"implausible take-off: theta_h = {math.degrees(theta_h_rad):.4g} deg, not upward "
                f"(v_h = {v_h_m_s:.4g} m/s); the integration did not resolve the contact")
    if v_h_m_s > bound_m_s:
        return (f"implausible take-off: v_h = {v_h_m_s:.4g} m/s exceeds {bound_m_s:.4g} m/s, what the "
                "energy of the start allows")
    return None


def _frame_potential(gravity: GravityModel, r: NDArray[np.float64]) -> float:
    """Potential per unit mass of gravity less the centrifugal term at ``r`` (J/kg)."""
    lever = np.cross(gravity.spin_rad_s, np.asarray(r, dtype=float) - gravity.center_m)
    return float(gravity.potential(r)) - 0.5 * float(lever @ lever)


def touchdown_problem(gravity: GravityModel, takeoff_r, takeoff_v, touchdown_r, touchdown_v) -> str | None:
    """Why a touchdown after a free flight from the take-off is not physical, or ``None``."""
    start = 0.5 * float(np.dot(takeoff_v, takeoff_v)) + _frame_potential(gravity, np.asarray(takeoff_r))
    end = 0.5 * float(np.dot(touchdown_v, touchdown_v)) + _frame_potential(gravity, np.asarray(touchdown_r))
    scale = max(0.5 * float(np.dot(takeoff_v, takeoff_v)), 0.5 * float(np.dot(touchdown_v, touchdown_v)))
    if not abs(end - start) <= FLIGHT_ENERGY_RTOL * scale + 1e-15:
        return (f"implausible touchdown: the flight's energy changed by {end - start:.3g} J/kg "
                f"({(end - start) / scale if scale else math.inf:.2g} of its kinetic energy)")
    return None


def rest_problem(depth_m: NDArray[np.float64]) -> str | None:
    """Why a rest with contact elements of penetrations ``depth_m`` is not physical, or ``None``."""
    deepest = float(np.max(depth_m, initial=0.0))
    if not deepest <= REST_DEPTH_M:
        return (f"implausible rest: the rover is {deepest * 1e3:.3g} mm inside the terrain (at most "
                f"{REST_DEPTH_M * 1e3:g} mm)")
    return None


def escape_speed(gravity: GravityModel, r: NDArray[np.float64], v_frame: NDArray[np.float64]) -> float | None:
    """For a point-mass body, the escape speed at ``r`` (m/s) when the inertial speed of the
    frame velocity ``v_frame`` reaches it, else ``None``; ``None`` also for a uniform field,
    which nothing escapes."""
    if not isinstance(gravity, PointMassGravity):
        return None
    d = np.asarray(r, dtype=float) - gravity.center_m
    inertial = np.asarray(v_frame, dtype=float) + np.cross(gravity.spin_rad_s, d)
    escape = math.sqrt(2.0 * gravity.gm_m3_s2 / float(np.linalg.norm(d)))
    return escape if float(np.linalg.norm(inertial)) >= escape else None
