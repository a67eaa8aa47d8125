"""The controller's parameters: one defaults table and the frozen ``Settings`` built from it.

``CONTROLLER_DEFAULTS`` names the ROS parameters of the controller node (``hop_control``) and
their defaults; the node declares exactly these and turns them into ``Settings``, and the studies
(``hop_sim.control.strategy``) play the strategy with the same ``Settings``. Where a parameter is
the simulator's quantity, its default is the simulator's (``hop_sim.config.DEFAULTS``): the wheel
speed and brake time of ``brake.*``, and eq. 31's g equal to the uniform ``gravity.g_m_s2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hop_sim import config
from hop_sim.control.planner import METHODS
from hop_sim.errors import ConfigError

CONTROLLER_DEFAULTS: dict[str, float | str] = {
    "beta_trial_rad_s2": 20.0,                              # the trial hop's brake deceleration
    "beta_max_rad_s2": 1000.0,                              # the most a plan may ask of the brake
    "omega_f0_rad_s": config.DEFAULTS["brake.omega_f0_rad_s"],
    "t_c_s": config.DEFAULTS["brake.t_c_s"],
    "g_m_s2": config.DEFAULTS["gravity.g_m_s2"],            # eq. 31's g
    "calibration_radius_m": 1.0,                            # a calibration holds this far from its trial
    "hop_timeout_s": 120.0,                                 # wall time allowed per commanded hop
    "method": "paper",                                      # of planner.METHODS
    "hop_to_max_hops": 10,                                  # /hop_to's hop budget when a goal gives none
    "hop_to_range_m": 50.0,                                 # /hop_to refuses goals farther than this
}
# Checked in this order, so the first bad one is the one named.
_POSITIVE = ("beta_trial_rad_s2", "beta_max_rad_s2", "t_c_s", "g_m_s2", "calibration_radius_m", "hop_timeout_s",
             "hop_to_range_m")
FOLLOWS = ("touchdown", "rest")


@dataclass(frozen=True)
class Settings:
    """The controller's parameters (``CONTROLLER_DEFAULTS``, same names and units) and how far a
    study follows a real hop (``follow``: ``"touchdown"`` or ``"rest"``; the node's hops go
    through the simulator's action, which follows them to rest). ``omega_f0_rad_s`` is the
    wheel speed before braking; its sign flips the hop (``planner.choose_direction`` gives the
    sign to multiply it by). Raises ``ConfigError`` naming the first parameter out of range."""

    g_m_s2: float = CONTROLLER_DEFAULTS["g_m_s2"]
    omega_f0_rad_s: float = CONTROLLER_DEFAULTS["omega_f0_rad_s"]
    t_c_s: float = CONTROLLER_DEFAULTS["t_c_s"]
    beta_trial_rad_s2: float = CONTROLLER_DEFAULTS["beta_trial_rad_s2"]
    beta_max_rad_s2: float = CONTROLLER_DEFAULTS["beta_max_rad_s2"]
    calibration_radius_m: float = CONTROLLER_DEFAULTS["calibration_radius_m"]
    hop_timeout_s: float = CONTROLLER_DEFAULTS["hop_timeout_s"]
    method: str = CONTROLLER_DEFAULTS["method"]
    hop_to_max_hops: int = CONTROLLER_DEFAULTS["hop_to_max_hops"]
    hop_to_range_m: float = CONTROLLER_DEFAULTS["hop_to_range_m"]
    follow: str = "touchdown"

    def __post_init__(self) -> None:
        for key in _POSITIVE:
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(key, value, "must be a finite number > 0")
        if not (isinstance(self.hop_to_max_hops, int) and self.hop_to_max_hops >= 1):
            raise ConfigError("hop_to_max_hops", self.hop_to_max_hops, "must be an integer >= 1")
        if self.method not in METHODS:
            raise ConfigError("method", self.method, f"must be one of {', '.join(METHODS)}")
        if self.follow not in FOLLOWS:
            raise ConfigError("follow", self.follow, f"must be {' or '.join(FOLLOWS)}")
