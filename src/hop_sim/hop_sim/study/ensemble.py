"""Ensemble take-off: one configuration's take-off under N perturbations of what the paper's
text does not fix (issue 18), reported as the central value with a band.

The central value is the take-off of the configuration as given (what ``hop takeoff`` prints).
Each member is that configuration with a few values drawn from ``UNCERTAINTY``, and is fully
described by its overrides (``draw_members``: a dict of keys on top of the loaded
configuration), so it can be reported and run again alone (``member_scenario``). The band of a
quantity (v_h, theta_h, take-off time) is the 5 % and 95 % quantiles of the members' take-offs
(numpy's linear interpolation) and their min and max; the central value is not one of them.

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
  Tilted uniform gravity only: the two keys are no configuration keys (this module applies
  them), and ``run_ensemble`` refuses ``gravity.model = point_mass``.
- ``contact.youngs_modulus_pa`` times a factor in 1/1.2 .. 1.2, ``contact.damping_n_s_m3`` in
  1/1.5 .. 1.5, ``contact.v_eps_m_s`` in 1/2 .. 2 (log-uniform);
- ``integrator.rtol`` log-uniform in 1e-9 .. 1e-6, whatever the configured one.

Reproducible: member i draws from ``numpy.random.default_rng([seed, i])``, so a seed gives the
same members, and the first members of a larger ensemble are those of a smaller one. Each
member's take-off is a function of its configuration alone, so the results do not depend on
the number of processes or on which one runs which member (``run_ensemble``: one process per
core, this one and a pool of the others started by a ``forkserver``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import os
import signal
import threading
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from hop_sim import scenario
from hop_sim.errors import ConfigError
from hop_sim.model.attitude import quat_from_rotvec, rotation_matrix
from hop_sim.model.gravity import UniformGravity
from hop_sim.sim.hop import HopSimulation, Takeoff

__all__ = ["MODEL_DRAWS", "POSE_DRAWS", "QUANTITIES", "TILT_X", "TILT_Y", "UNCERTAINTY", "Band", "Ensemble",
           "Member", "Uncertainty", "draw_members", "member_scenario", "model_overrides", "pose_overrides",
           "run_ensemble", "split_tilt", "tilted"]

#: A member's tilt about the terrain's x and y axes (rad): overrides of this module, not
#: configuration keys.
TILT_X = "ensemble.tilt_x_rad"
TILT_Y = "ensemble.tilt_y_rad"
#: How many uniform numbers in -1 .. 1 a pose and a model draw take.
POSE_DRAWS = 5
MODEL_DRAWS = 4
#: The take-off quantities a band is given for (attributes of ``hop.Takeoff``).
QUANTITIES = ("v_h_m_s", "theta_h_rad", "time_s")
_QUANTILES = (0.05, 0.95)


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


def draw_members(cfg: dict[str, Any], n: int, seed: int = 0,
                 uncertainty: Uncertainty = UNCERTAINTY) -> list[dict[str, float]]:
    """``n`` members' overrides of ``cfg`` (a ``config.load`` result), drawn from
    ``uncertainty`` with ``seed`` (an int >= 0): member i from ``default_rng([seed, i])``, its
    first five numbers for the pose (``pose_overrides``), the other four for the model
    (``model_overrides``)."""
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"n = {n!r}: must be an int >= 1 (members)")
    if not (isinstance(seed, int) and seed >= 0):
        raise ValueError(f"seed = {seed!r}: must be an int >= 0")
    members = []
    for i in range(n):
        s = np.random.default_rng([seed, i]).uniform(-1.0, 1.0, POSE_DRAWS + MODEL_DRAWS)
        members.append({**pose_overrides(cfg, s[:POSE_DRAWS], uncertainty),
                        **model_overrides(cfg, s[POSE_DRAWS:], uncertainty)})
    return members


def pose_overrides(cfg: dict[str, Any], s, uncertainty: Uncertainty = UNCERTAINTY) -> dict[str, float]:
    """The start pose of ``cfg`` moved by ``s`` (``POSE_DRAWS`` numbers in -1 .. 1) times the
    half-widths of ``uncertainty``: x, y, yaw and the tilt (``TILT_X``, ``TILT_Y``)."""
    u = uncertainty
    return {"start.x_m": float(cfg["start.x_m"] + u.position_m * s[0]),
            "start.y_m": float(cfg["start.y_m"] + u.position_m * s[1]),
            "start.yaw_rad": float(cfg["start.yaw_rad"] + u.yaw_rad * s[2]),
            TILT_X: float(u.tilt_rad * s[3]),
            TILT_Y: float(u.tilt_rad * s[4])}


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


# Per process: the terrain of the configuration last run, by its keys (an ensemble has one;
# rebuilding a rock field for every member would cost as much as its take-off).
_TERRAIN: dict[str, Any] = {}


def member_scenario(cfg: dict[str, Any], overrides: dict[str, float]) -> scenario.Scenario:
    """The scenario of ``cfg`` with a member's ``overrides`` (``{}``: the central one), its
    gravity tilted by ``TILT_X`` and ``TILT_Y``. Raises ``ConfigError`` as ``scenario.build``."""
    member, tilt = split_tilt({**cfg, **overrides})
    key = json.dumps({k: v for k, v in member.items() if k.startswith("terrain.")}, sort_keys=True)
    if key not in _TERRAIN:
        _TERRAIN.clear()
        _TERRAIN[key] = scenario.terrain_from_config(member)
    flat = scenario.build({**member, "terrain.preset": "flat"})
    sim = flat.simulation
    simulation = HopSimulation(sim.model, sim.contact, _TERRAIN[key], sim.gravity, sim.integrator, sim.hop)
    return dataclasses.replace(flat, config=member, simulation=tilted(simulation, tilt))


@dataclass(frozen=True)
class Member:
    """One take-off of an ensemble: the ``overrides`` it ran with, its ``takeoff`` (``None``
    if it gave none) or the ``error`` that stopped it, and its right-hand-side evaluations."""

    overrides: dict[str, float]
    takeoff: Takeoff | None
    error: str | None
    rhs_evaluations: int = 0


def _run(built: scenario.Scenario, overrides: dict[str, float]) -> Member:
    """The take-off of ``built`` from its configured start, placed there again."""
    result = built.simulation.run(built.start_state(), built.brake, t0=0.0, follow="takeoff")
    ok = result.ok and result.takeoff is not None
    return Member(overrides, result.takeoff if ok else None, None if ok else (result.error or "no take-off"),
                  result.rhs_evaluations)


def _member_takeoff(cfg: dict[str, Any], overrides: dict[str, float]) -> Member:
    """A member's take-off in a worker; never raises: a failure is the member's result."""
    try:
        return _run(member_scenario(cfg, overrides), overrides)
    except Exception as exc:  # noqa: BLE001 - any failure of one member is that member's result
        text = str(exc).splitlines()[0] if str(exc) else ""
        return Member(overrides, None, f"{type(exc).__name__}: {text}")


@dataclass(frozen=True)
class Band:
    """A quantity over the members that took off: the 5 % and 95 % quantiles, min and max."""

    low: float
    high: float
    min: float
    max: float

    @classmethod
    def of(cls, values: list[float]) -> Band:
        low, high = np.quantile(values, _QUANTILES)
        return cls(float(low), float(high), float(min(values)), float(max(values)))

    def contains(self, value: float) -> bool:
        """``value`` within the 5-95 % band."""
        return self.low <= value <= self.high


@dataclass(frozen=True)
class Ensemble:
    """An ensemble take-off: the ``central`` one (the configuration as given), the
    ``members``' (in the order drawn), and ``bands`` (quantity of ``QUANTITIES`` -> ``Band``)
    over the members that took off (empty if none did)."""

    seed: int
    uncertainty: Uncertainty
    central: Member
    members: tuple[Member, ...]
    bands: dict[str, Band]
    workers: int

    @property
    def took_off(self) -> list[Member]:
        return [m for m in self.members if m.takeoff is not None]

    def as_json(self) -> dict[str, Any]:
        """The ensemble as JSON values, angles in degrees (``theta_h_deg``)."""
        def shown(name: str, value: float) -> tuple[str, float]:
            return ("theta_h_deg", math.degrees(value)) if name == "theta_h_rad" else (name, value)

        bands = {}
        for name, band in self.bands.items():
            key = shown(name, 0.0)[0]
            bands[key] = {label: shown(name, getattr(band, attr))[1] for label, attr in
                          (("q05", "low"), ("q95", "high"), ("min", "min"), ("max", "max"))}
        members = []
        for m in self.members:
            row: dict[str, Any] = {"overrides": m.overrides, "error": m.error}
            if m.takeoff is not None:
                row.update(dict(shown(name, getattr(m.takeoff, name)) for name in QUANTITIES),
                           micro_contacts=m.takeoff.micro_contacts)
            members.append(row)
        return {"size": len(self.members), "seed": self.seed, "workers": self.workers,
                "took_off": len(self.took_off), "uncertainty": self.uncertainty.as_json(),
                "quantiles": list(_QUANTILES), "band": bands, "members": members}


def _ignore_interrupts() -> None:
    """A worker leaves Ctrl-C to the process that started it, which stops the pool."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _pool(workers: int) -> ProcessPoolExecutor:
    """``workers`` processes forked from a server that has imported this module (and so numpy,
    scipy and numba) once; each loads the compiled kernels from numba's disk cache."""
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([__name__])
    return ProcessPoolExecutor(workers, mp_context=context, initializer=_ignore_interrupts)


def _pooled(cfg: dict[str, Any], built: scenario.Scenario, members: list[dict[str, float]],
            workers: int) -> tuple[Member, list[Member]]:
    """The central take-off (``built``) here, the members on ``workers - 1`` pool processes and
    on this one: the pool's processes take them from the front of the queue, this one, once the
    central take-off is done, from the back. The pool takes a second or two to start (imports,
    compiled kernels) and this process is warm: for a few dozen members it runs most of them."""
    with _pool(workers - 1) as pool:
        # Starting the first worker waits for the fork server to import this module: the
        # members are submitted from a thread while this one runs the central take-off.
        futures: list[Future] = []
        submit = threading.Thread(target=lambda: futures.extend(pool.submit(_member_takeoff, cfg, m)
                                                               for m in members))
        submit.start()
        try:
            central = _run(built, {})
            submit.join()
            here = {}
            for i in reversed(range(len(members))):
                if futures[i].cancel():  # not yet handed to a worker
                    here[i] = _member_takeoff(cfg, members[i])
            return central, [here[i] if i in here else f.result() for i, f in enumerate(futures)]
        except BaseException:  # a central take-off that raised, or Ctrl-C: the members left are not run
            submit.join()
            pool.shutdown(cancel_futures=True)
            raise


def run_ensemble(cfg: dict[str, Any], n: int, seed: int = 0, workers: int | None = None,
                 uncertainty: Uncertainty = UNCERTAINTY) -> Ensemble:
    """The take-off of ``cfg`` (a ``config.load`` result) and of ``n`` members drawn from
    ``uncertainty`` with ``seed`` (``draw_members``), on ``workers`` processes, this one
    included (default one per core; 1: all in this one).

    Raises ``ConfigError`` for a configuration the central take-off cannot run (before any
    worker starts, but for a start off the terrain) and ``SimulationError`` if the rover finds
    no rest at the configured start; a member that fails is reported by its ``error``."""
    members = draw_members(cfg, n, seed, uncertainty)
    if uncertainty.tilt_rad > 0.0 and cfg["gravity.model"] != "uniform":
        raise ConfigError("gravity.model", cfg["gravity.model"],
                          "an ensemble take-off tilts uniform gravity only; use gravity.model = uniform")
    built = member_scenario(cfg, {})
    workers = max(1, min(len(os.sched_getaffinity(0)) if workers is None else workers, n))
    if workers == 1:
        central, outcomes = _run(built, {}), [_member_takeoff(cfg, m) for m in members]
    else:
        central, outcomes = _pooled(cfg, built, members, workers)
    took_off = [m.takeoff for m in outcomes if m.takeoff is not None]
    bands = {name: Band.of([getattr(t, name) for t in took_off]) for name in QUANTITIES} if took_off else {}
    return Ensemble(seed, uncertainty, central, tuple(outcomes), bands, workers)
