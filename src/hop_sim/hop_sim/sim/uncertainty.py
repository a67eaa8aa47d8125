"""The uncertainty model of issue 18: what the paper's text does not fix, drawn per member of an
ensemble. One model for every ensemble of the project: the take-off ensemble and the
sensitivity study (``hop_sim.study.ensemble``, ``hop_sim.study.spec``, which draw start poses
and models from it) and the band of a ``/plan_hop`` prediction (``hop_sim.control.strategy``,
``prediction_band``, which draws the model and the tilt around the rover's measured state).

The uncertainty model (``Uncertainty``; each value drawn uniformly and independently per
member, log-uniformly for the factors):

- start pose: ``start.x_m`` and ``start.y_m`` within +-0.5 mm of the configured start,
  ``start.yaw_rad`` within +-0.05 deg. The rover is placed again at the drawn start by the
  project's placement (``Scenario.start_state``: resting on flat ground, settled on rocks), so
  every member starts at rest, on whatever holds it there.
- tilt within +-0.05 deg about x and about y (``TILT_X``, ``TILT_Y``, rad). A rover resting
  on a plane lies on it; a settled pose turned on its own is no rest (the springs would right
  it), and the placement decides the pose on rocks. So the tilt is the ground's, relative to
  the local vertical: gravity's direction is turned by the inverse of the tilt's rotation (the
  rotation vector (tilt_x, tilt_y, 0)) and the rover is placed at rest on the terrain under
  it, which friction holds (tan 0.07 deg = 1.2e-3, far below any mu); a positive tilt_y makes
  +x downhill. theta_h is measured from the local horizontal (``hop.up_direction``), so it
  moves by the tilt about the braked pair's axis (the default hop along +x: theta_h by
  -tilt_y, v_h by 1e-7) and to second order by the other; on rocks the Coulomb rest test
  weighs the tilted weight (the quasi-static tip of the placement takes gravity along -z).
  Tilted uniform gravity only: the two keys are no configuration keys (``tilted`` applies
  them to a simulation), and a point-mass field is refused.
- ``contact.youngs_modulus_pa`` times a factor in 1/1.2 .. 1.2, ``contact.damping_n_s_m3`` in
  1/1.5 .. 1.5, ``contact.v_eps_m_s`` in 1/2 .. 2 (log-uniform);
- ``integrator.rtol`` log-uniform in 1e-9 .. 1e-6, whatever the configured one.

Member i draws ``POSE_DRAWS + MODEL_DRAWS`` uniform numbers in -1 .. 1 from
``numpy.random.default_rng([seed, i])`` (``draws``): the first five for the pose
(``pose_overrides``: x, y, yaw, tilt x, tilt y), the other four for the model
(``model_overrides``). So a seed gives the same members, the first members of a larger ensemble
are those of a smaller one, and member i of any ensemble of a seed has the same model and tilt.
A member is a set of configuration overrides (``pose_overrides``, ``model_overrides``) or, from
a simulation already built, that simulation perturbed (``perturbed``: the model and the tilt,
no start moves).

A band over members (``Band``) is their 5 % and 95 % quantiles (numpy's linear interpolation)
with the extremes: the one statistic every ensemble of the project reports.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hop_sim.errors import ConfigError
from hop_sim.model.attitude import quat_from_rotvec, rotation_matrix
from hop_sim.model.gravity import UniformGravity
from hop_sim.sim.hop import HopSimulation

__all__ = ["MODEL_DRAWS", "POSE_DRAWS", "QUANTILES", "TILT_X", "TILT_Y", "UNCERTAINTY", "Band", "Uncertainty", "draws",
           "model_overrides", "perturbed", "pose_overrides", "split_tilt", "tilt_of", "tilted"]

#: A member's tilt about the terrain's x and y axes (rad): overrides of this module, not
#: configuration keys.
TILT_X = "ensemble.tilt_x_rad"
TILT_Y = "ensemble.tilt_y_rad"
#: How many uniform numbers in -1 .. 1 a pose and a model draw take.
POSE_DRAWS = 5
MODEL_DRAWS = 4
#: The quantiles a band spans.
QUANTILES = (0.05, 0.95)


@dataclass(frozen=True)
class Uncertainty:
    """How far each member's values may lie from the configured ones: half-widths of uniform
    draws (``position_m``, ``yaw_rad``, ``tilt_rad``), factors of log-uniform draws in
    1/f .. f (``youngs_factor``, ``damping_factor``, ``v_eps_factor``), and the range of the
    log-uniform ``integrator.rtol``."""

    position_m: float = 0.5e-3
    yaw_rad: float = math.radians(0.05)
    tilt_rad: float = math.radians(0.05)
    youngs_factor: float = 1.2
    damping_factor: float = 1.5
    v_eps_factor: float = 2.0
    rtol_range: tuple[float, float] = (1e-9, 1e-6)

    def as_json(self) -> dict[str, Any]:
        return {"start_xy_m": self.position_m, "start_yaw_deg": math.degrees(self.yaw_rad),
                "tilt_deg": math.degrees(self.tilt_rad), "youngs_modulus_factor": self.youngs_factor,
                "damping_factor": self.damping_factor, "v_eps_factor": self.v_eps_factor,
                "rtol_range": list(self.rtol_range)}


UNCERTAINTY = Uncertainty()


def draws(seed: int, i: int) -> np.ndarray:
    """Member ``i``'s ``POSE_DRAWS + MODEL_DRAWS`` uniform numbers in -1 .. 1 for ``seed``."""
    return np.random.default_rng([seed, i]).uniform(-1.0, 1.0, POSE_DRAWS + MODEL_DRAWS)


def tilt_of(s, uncertainty: Uncertainty = UNCERTAINTY) -> tuple[float, float]:
    """The ground's tilt (about x, about y, rad) of a pose draw ``s`` (its numbers 4 and 5)."""
    return float(uncertainty.tilt_rad * s[3]), float(uncertainty.tilt_rad * s[4])


def pose_overrides(cfg: dict[str, Any], s, uncertainty: Uncertainty = UNCERTAINTY) -> dict[str, float]:
    """The start pose of ``cfg`` moved by ``s`` (``POSE_DRAWS`` numbers in -1 .. 1) times the
    half-widths of ``uncertainty``: x, y, yaw and the tilt (``TILT_X``, ``TILT_Y``)."""
    u = uncertainty
    tilt_x, tilt_y = tilt_of(s, u)
    return {"start.x_m": float(cfg["start.x_m"] + u.position_m * s[0]),
            "start.y_m": float(cfg["start.y_m"] + u.position_m * s[1]),
            "start.yaw_rad": float(cfg["start.yaw_rad"] + u.yaw_rad * s[2]),
            TILT_X: tilt_x,
            TILT_Y: tilt_y}


def model_overrides(cfg: dict[str, Any], s, uncertainty: Uncertainty = UNCERTAINTY) -> dict[str, float]:
    """The contact parameters and tolerance of ``cfg`` under ``s`` (``MODEL_DRAWS`` numbers in
    -1 .. 1): each factor ``f ** s_i`` (log-uniform in 1/f .. f) and rtol log-uniform in its range."""
    u = uncertainty
    lo, hi = u.rtol_range
    return {"contact.youngs_modulus_pa": float(cfg["contact.youngs_modulus_pa"] * u.youngs_factor ** s[0]),
            "contact.damping_n_s_m3": float(cfg["contact.damping_n_s_m3"] * u.damping_factor ** s[1]),
            "contact.v_eps_m_s": float(cfg["contact.v_eps_m_s"] * u.v_eps_factor ** s[2]),
            "integrator.rtol": float(lo * (hi / lo) ** (0.5 * (s[3] + 1.0)))}


def tilted(sim: HopSimulation, tilt: tuple[float, float]) -> HopSimulation:
    """``sim`` with its uniform gravity turned by the ground's ``tilt`` (about x, about y, rad;
    the module docstring); ``ConfigError`` for another gravity model."""
    if tilt == (0.0, 0.0):
        return sim
    if not isinstance(sim.gravity, UniformGravity):
        raise ConfigError("gravity.model", "point_mass", "an ensemble tilts uniform gravity only")
    turn = rotation_matrix(quat_from_rotvec([tilt[0], tilt[1], 0.0]))
    gravity = UniformGravity(g_m_s2=sim.gravity.g_m_s2, direction=turn.T @ sim.gravity.direction)
    return HopSimulation(sim.model, sim.contact, sim.terrain, gravity, sim.integrator, sim.hop)


def split_tilt(overrides: dict[str, Any]) -> tuple[dict[str, Any], tuple[float, float]]:
    """``overrides`` less ``TILT_X`` and ``TILT_Y``, and the tilt they give."""
    rest = {k: v for k, v in overrides.items() if k not in (TILT_X, TILT_Y)}
    return rest, (float(overrides.get(TILT_X, 0.0)), float(overrides.get(TILT_Y, 0.0)))


def perturbed(sim: HopSimulation, s, uncertainty: Uncertainty = UNCERTAINTY) -> HopSimulation:
    """``sim`` as member ``s`` (``draws``) sees it: its contact parameters and rtol by
    ``model_overrides`` (of ``s``'s last ``MODEL_DRAWS`` numbers), its gravity tilted by
    ``tilt_of`` (of the pose draws; the start moves are not used: ``sim`` has no start). The
    rover model and the terrain are ``sim``'s own. ``ConfigError`` as ``tilted``."""
    c, integrator = sim.contact, sim.integrator
    now = {"contact.youngs_modulus_pa": c.youngs_modulus_pa, "contact.damping_n_s_m3": c.damping_n_s_m3,
           "contact.v_eps_m_s": c.v_eps_m_s, "integrator.rtol": integrator.rtol}
    drawn = model_overrides(now, s[POSE_DRAWS:], uncertainty)
    contact = dataclasses.replace(c, youngs_modulus_pa=drawn["contact.youngs_modulus_pa"],
                                  damping_n_s_m3=drawn["contact.damping_n_s_m3"],
                                  v_eps_m_s=drawn["contact.v_eps_m_s"])
    member = HopSimulation(sim.model, contact, sim.terrain, sim.gravity,
                           dataclasses.replace(integrator, rtol=drawn["integrator.rtol"]), sim.hop)
    return tilted(member, tilt_of(s[:POSE_DRAWS], uncertainty))


@dataclass(frozen=True)
class Band:
    """A quantity over an ensemble's members: its ``QUANTILES`` (``low``, ``high``), min and max."""

    low: float
    high: float
    min: float
    max: float

    @classmethod
    def of(cls, values) -> Band:
        values = np.asarray(values, dtype=float)
        low, high = np.quantile(values, QUANTILES)
        return cls(float(low), float(high), float(values.min()), float(values.max()))

    def contains(self, value: float) -> bool:
        """``value`` within the band (``low`` .. ``high``)."""
        return self.low <= value <= self.high
