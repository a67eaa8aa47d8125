"""Flywheels and their brake law (paper eq. 2 and the wheel terms of eqs. 3-4).

Six thin homogeneous rings, one inside each face of the shell, index order
``+x, -x, +y, -y, +z, -z`` (``WHEEL_NAMES``). Both wheels of a pair spin about the same
body axis; a wheel's signed speed *relative to the shell*, ``omega_f[i]``, is positive for
right-handed rotation about the pair's *positive* axis (not about its face's outward
normal), so the ``-y`` wheel spinning at ``+100 rad/s`` turns the same way as the ``+y``
wheel at ``+100 rad/s``. The paper spins both y wheels the same way, along ``+y``.

A ring's spin inertia is ``m r^2``; the wheels' relative spin adds ``I_f omega_f`` to the
rover's angular momentum (``FlywheelSet.momentum_body``, with the axis matrix
``FlywheelSet.axes``). The rover's mass and inertia already contain the wheels held fixed to
the shell (see ``rover.py``), so the rings' diametral inertia ``m r^2 / 2`` is not needed here.

The wheels are not integrated: their relative speeds are a known function of time, the
brake law of eq. 2 as given by a ``BrakeCommand``. The relative acceleration jumps at the
brake's start and where the deceleration stops (brake end or lock-up); an integrator
should stop at ``BrakeCommand.breakpoints`` instead of stepping across them, and integrate
each interval with the smooth piece ``BrakeCommand.phase(start of the interval)``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hop_sim.config import DEFAULTS
from hop_sim.errors import ConfigError

__all__ = [
    "PAIRS",
    "WHEEL_NAMES",
    "BrakeCommand",
    "BrakePhase",
    "FlywheelSet",
]

WHEEL_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")

# Row i is wheel i's spin axis in body components: its pair's positive axis.
_AXES = np.repeat(np.eye(3), 2, axis=0)
_AXES.setflags(write=False)

PAIRS = ("x", "y", "z")
_PAIR_WHEELS = {"x": (0, 1), "y": (2, 3), "z": (4, 5)}


def _finite(key: str, value: object, *, minimum: float | None = None,
            strict: bool = False, unit: str = "") -> float:
    """``value`` as a float, checked finite and, if asked, ``>= minimum`` (``>`` if strict)."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        number = math.nan
    ok = math.isfinite(number)
    if ok and minimum is not None:
        ok = number > minimum if strict else number >= minimum
    if not ok:
        bound = "" if minimum is None else f" {'>' if strict else '>='} {minimum:g}"
        raise ConfigError(key, value, f"must be a finite number{bound}{unit}")
    return number


@dataclass(frozen=True)
class FlywheelSet:
    """Six identical thin rings (paper §1.1 defaults: 1 kg, 0.20 m diameter each).

    Config keys ``rover.flywheels.mass_kg`` and ``rover.flywheels.diameter_m``.
    """

    mass_kg: float = DEFAULTS["rover.flywheels.mass_kg"]
    diameter_m: float = DEFAULTS["rover.flywheels.diameter_m"]
    spin_inertia_kg_m2: float = field(init=False)
    """``m r^2`` of one ring about its axis."""

    def __post_init__(self) -> None:
        mass = _finite("rover.flywheels.mass_kg", self.mass_kg, minimum=0.0,
                       strict=True, unit=" (kg)")
        diameter = _finite("rover.flywheels.diameter_m", self.diameter_m, minimum=0.0,
                           strict=True, unit=" (m)")
        object.__setattr__(self, "mass_kg", mass)
        object.__setattr__(self, "diameter_m", diameter)
        # A product, not a power: beyond the float range it is inf (refused by the rover), not OverflowError.
        object.__setattr__(self, "spin_inertia_kg_m2", mass * (0.5 * diameter) * (0.5 * diameter))

    @property
    def total_mass_kg(self) -> float:
        """Mass of all six rings (kg)."""
        return 6.0 * self.mass_kg

    @property
    def axes(self) -> NDArray[np.float64]:
        """(6, 3) read-only: row i is wheel i's spin axis in body components."""
        return _AXES

    def momentum_body(self, relative_speeds: ArrayLike) -> NDArray[np.float64]:
        """``I_f omega_f`` in body components (kg m^2/s) for ``(..., 6)`` relative speeds.

        Applied to relative accelerations it gives ``I_f d(omega_f)/dt`` (N m), the reaction
        term of eq. 4.
        """
        return self.spin_inertia_kg_m2 * (np.asarray(relative_speeds, dtype=float) @ _AXES)


class _PairLaw(ABC):
    """All six wheels from a law for the braked pair; the other wheels keep ``_base`` speeds."""

    pair: str
    _base: NDArray[np.float64]

    @abstractmethod
    def pair_speed(self, t: float) -> float:
        """Signed relative speed of each wheel of the braked pair at time ``t`` (rad/s)."""

    @abstractmethod
    def pair_accel(self, t: float) -> float:
        """Relative angular acceleration of each wheel of the braked pair (rad/s^2)."""

    @property
    def wheels(self) -> tuple[int, int]:
        """Indices of the braked pair's two wheels."""
        return _PAIR_WHEELS[self.pair]

    @property
    def axis(self) -> int:
        """Index (0, 1, 2) of the braked pair's body axis."""
        return PAIRS.index(self.pair)

    def relative_speeds(self, t: float) -> NDArray[np.float64]:
        """(6,) relative speeds of all wheels at time ``t`` (rad/s)."""
        speeds = self._base.copy()
        i, j = _PAIR_WHEELS[self.pair]
        speeds[i] = speeds[j] = self.pair_speed(t)
        return speeds

    def relative_accels(self, t: float) -> NDArray[np.float64]:
        """(6,) relative angular accelerations of all wheels at time ``t`` (rad/s^2)."""
        accels = np.zeros(6)
        i, j = _PAIR_WHEELS[self.pair]
        accels[i] = accels[j] = self.pair_accel(t)
        return accels


@dataclass(frozen=True)
class BrakePhase(_PairLaw):
    """One smooth piece of a brake law: the pair's speed ``speed0 + accel (t - t0)``.

    Made by ``BrakeCommand.phase``. Being smooth, it can be evaluated up to and at the end of
    its interval, where it gives the left limit of the piecewise law.
    """

    pair: str
    t0_s: float
    speed0_rad_s: float
    accel_rad_s2: float
    _base: NDArray[np.float64] = field(repr=False, compare=False)

    def pair_speed(self, t: float) -> float:
        """Signed relative speed of each wheel of the braked pair (rad/s)."""
        return self.speed0_rad_s + self.accel_rad_s2 * (t - self.t0_s)

    def pair_accel(self, t: float) -> float:
        """Relative angular acceleration of each wheel of the braked pair (rad/s^2)."""
        return self.accel_rad_s2


@dataclass(frozen=True)
class BrakeCommand(_PairLaw):
    """One brake command: which pair, how fast it spins, how hard and how long it is braked.

    Fields (config keys ``brake.<field>``):

    - ``pair``: body axis of the braked pair, ``"x"``, ``"y"`` or ``"z"``; both of its wheels
      are braked alike.
    - ``omega_f0_rad_s``: signed speed of both wheels of the pair relative to the shell before
      the brake, about the pair's positive axis (default 5000 rpm = 523.599 rad/s; the
      paper's setup is pair ``"y"`` spinning along ``+y``). Braking a positive speed gives
      the shell a torque of ``+2 I_f beta`` about the axis, hence a rate along ``+axis``.
    - ``beta_rad_s2``: magnitude of the brake's angular deceleration, ``>= 0`` (default
      104.72 rad/s^2, i.e. 1000 rpm per second as the paper rounds it); the brake always
      drives the relative speed towards zero, whatever its sign.
    - ``t_c_s``: brake duration, ``>= 0`` (default 0.05 s).
    - ``t_start_s``: simulation time at which the brake engages, ``>= 0``.
    - ``other_speeds_rad_s``: constant relative speeds of all six wheels (index order
      ``+x..-z``) for the four wheels outside ``pair`` (a spun-up initial state); the two
      entries of ``pair`` must be 0, their speed is ``omega_f0_rad_s``.

    Eq. 2 with ``tau = t - t_start_s`` and ``s = sign(omega_f0)``: the pair's relative speed is
    ``omega_f0`` before the brake, ``omega_f0 - s beta tau`` while it acts, then constant. If
    the speed reaches zero while the brake still acts (``|omega_f0| <= beta t_c``), the wheel
    locks to the shell at ``t_lock_s`` and stays at zero relative speed: it never reverses.
    Values are right-continuous at the breakpoints, as eq. 2 is at ``t_c``; an integrator
    that stops there should integrate each interval with ``phase``.
    """

    pair: str = DEFAULTS["brake.pair"]
    omega_f0_rad_s: float = DEFAULTS["brake.omega_f0_rad_s"]
    beta_rad_s2: float = DEFAULTS["brake.beta_rad_s2"]
    t_c_s: float = DEFAULTS["brake.t_c_s"]
    t_start_s: float = 0.0
    other_speeds_rad_s: tuple[float, ...] = (0.0,) * 6
    t_end_s: float = field(init=False)
    """``t_start_s + t_c_s``: the brake releases."""
    t_lock_s: float | None = field(init=False)
    """When the pair locks to the shell, or ``None`` if the brake ends first."""
    t_stop_s: float = field(init=False)
    """When the deceleration stops: ``t_lock_s`` if it locks, else ``t_end_s``."""
    _base: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.pair not in PAIRS:
            raise ConfigError("brake.pair", self.pair, f"must be one of {', '.join(PAIRS)}")
        omega_f0 = _finite("brake.omega_f0_rad_s", self.omega_f0_rad_s, unit=" (rad/s)")
        beta = _finite("brake.beta_rad_s2", self.beta_rad_s2, minimum=0.0, unit=" (rad/s^2)")
        t_c = _finite("brake.t_c_s", self.t_c_s, minimum=0.0, unit=" (s)")
        t_start = _finite("brake.t_start_s", self.t_start_s, minimum=0.0, unit=" (s)")
        others = self.other_speeds_rad_s
        try:
            base = np.array(others, dtype=float)
        except (TypeError, ValueError):
            base = np.full(1, np.nan)
        if base.shape != (6,) or not np.all(np.isfinite(base)):
            raise ConfigError("brake.other_speeds_rad_s", others,
                              "must be 6 finite speeds (rad/s), order +x,-x,+y,-y,+z,-z")
        wheels = _PAIR_WHEELS[self.pair]
        if np.any(base[list(wheels)] != 0.0):
            raise ConfigError("brake.other_speeds_rad_s", others,
                              f"must be 0 at entries {wheels[0]} and {wheels[1]} (the braked "
                              f"pair {self.pair}), whose speed is brake.omega_f0_rad_s")
        t_end = t_start + t_c
        t_lock: float | None = None
        if abs(omega_f0) <= beta * t_c:
            # beta > 0 here unless omega_f0 == 0, which is "locked from the start".
            t_lock = t_start if omega_f0 == 0.0 else t_start + abs(omega_f0) / beta
        base[list(wheels)] = omega_f0
        base.setflags(write=False)
        object.__setattr__(self, "omega_f0_rad_s", omega_f0)
        object.__setattr__(self, "beta_rad_s2", beta)
        object.__setattr__(self, "t_c_s", t_c)
        object.__setattr__(self, "t_start_s", t_start)
        object.__setattr__(self, "other_speeds_rad_s", tuple(float(v) for v in others))
        object.__setattr__(self, "t_end_s", t_end)
        object.__setattr__(self, "t_lock_s", t_lock)
        object.__setattr__(self, "t_stop_s", t_end if t_lock is None else t_lock)
        object.__setattr__(self, "_base", base)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times where the relative acceleration jumps (brake start; brake end or lock-up).

        Empty when the brake never decelerates anything (``beta t_c == 0`` or a still wheel).
        """
        if self.beta_rad_s2 > 0.0 and self.t_stop_s > self.t_start_s:
            return (self.t_start_s, self.t_stop_s)
        return ()

    def pair_speed(self, t: float) -> float:
        """Signed relative speed of each wheel of the braked pair at time ``t`` (rad/s)."""
        if t < self.t_start_s:
            return self.omega_f0_rad_s
        if self.t_lock_s is not None and t >= self.t_lock_s:
            return 0.0
        tau = min(t, self.t_end_s) - self.t_start_s
        return self.omega_f0_rad_s - math.copysign(self.beta_rad_s2 * tau, self.omega_f0_rad_s)

    def pair_accel(self, t: float) -> float:
        """Relative angular acceleration of each wheel of the braked pair (rad/s^2)."""
        if self.t_start_s <= t < self.t_stop_s:
            return -math.copysign(self.beta_rad_s2, self.omega_f0_rad_s)
        return 0.0

    def held(self, t: float) -> BrakeCommand:
        """The wheels as this command has left them at ``t`` (>= 0), no longer braked: the pair
        keeps its speed at ``t``, the other wheels theirs."""
        return BrakeCommand(pair=self.pair, omega_f0_rad_s=self.pair_speed(t), beta_rad_s2=0.0, t_c_s=0.0,
                            t_start_s=max(t, 0.0), other_speeds_rad_s=self.other_speeds_rad_s)

    def phase(self, t: float) -> BrakePhase:
        """The smooth piece of the law in force at ``t``, valid up to the next breakpoint.

        Integrate each interval ``[a, b]`` between breakpoints with ``phase(a)`` as the brake:
        an integrator's last stages evaluate the law at ``b`` itself, where this one gives the
        left limit instead of the next piece's jump.
        """
        if t < self.t_start_s:
            t0, speed0, accel = self.t_start_s, self.omega_f0_rad_s, 0.0
        elif t < self.t_stop_s:
            t0, speed0, accel = self.t_start_s, self.omega_f0_rad_s, self.pair_accel(t)
        else:
            t0, speed0, accel = self.t_stop_s, self.pair_speed(self.t_stop_s), 0.0
        return BrakePhase(self.pair, t0, speed0, accel, self._base)
