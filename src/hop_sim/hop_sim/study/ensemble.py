"""Ensemble take-off: one configuration's take-off under N perturbations of what the paper's
text does not fix (issue 18), reported as the central value with a band.

The central value is the take-off of the configuration as given (what ``hop takeoff`` prints).
Each member is that configuration with a few values drawn from ``UNCERTAINTY``, and is fully
described by its overrides (``draw_members``: a dict of keys on top of the loaded
configuration), so it can be reported and run again alone (``member_scenario``). The band of a
quantity (v_h, theta_h, take-off time) is the 5 % and 95 % quantiles of the members' take-offs
(numpy's linear interpolation) and their min and max; the central value is not one of them.

The uncertainty model (``Uncertainty``: start pose within +-0.5 mm and +-0.05 deg of yaw, the
ground tilted within +-0.05 deg, Young's modulus, damping and v_eps by log-uniform factors,
rtol log-uniform in 1e-9 .. 1e-6) is described, and implemented, in ``hop_sim.sim.uncertainty``,
where the controller's prediction band (``hop_sim.control.strategy.prediction_band``) draws from
it too; this module re-exports its names (``Uncertainty``, ``UNCERTAINTY``, ``POSE_DRAWS``,
``MODEL_DRAWS``, ``pose_overrides``, ``model_overrides``, ``tilted``, ``split_tilt``,
``TILT_X``, ``TILT_Y``). A member's tilt keys are no configuration keys (``member_scenario``
applies them), and ``run_ensemble`` refuses ``gravity.model = point_mass``.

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
import os
import threading
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from hop_sim import scenario
from hop_sim.control.pool import forked_pool
from hop_sim.errors import ConfigError, HopError
from hop_sim.sim.hop import HopSimulation, Takeoff
from hop_sim.sim.uncertainty import (MODEL_DRAWS, POSE_DRAWS, QUANTILES, TILT_X, TILT_Y, UNCERTAINTY, Band,
                                     Uncertainty, draws, model_overrides, pose_overrides, split_tilt, tilted)

__all__ = ["MODEL_DRAWS", "POSE_DRAWS", "QUANTITIES", "TILT_X", "TILT_Y", "UNCERTAINTY", "Band", "Ensemble",
           "Member", "Uncertainty", "draw_members", "member_scenario", "model_overrides", "pose_overrides",
           "run_ensemble", "split_tilt", "tilted"]

#: The take-off quantities a band is given for (attributes of ``hop.Takeoff``).
QUANTITIES = ("v_h_m_s", "theta_h_rad", "time_s")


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
        s = draws(seed, i)
        members.append({**pose_overrides(cfg, s[:POSE_DRAWS], uncertainty),
                        **model_overrides(cfg, s[POSE_DRAWS:], uncertainty)})
    return members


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
                "quantiles": list(QUANTILES), "band": bands, "members": members}


class EnsembleError(HopError, RuntimeError):
    """A worker process of the ensemble's pool died (killed, out of memory, or unable to start)."""


def _pool(workers: int) -> ProcessPoolExecutor:
    """``workers`` processes forked from a server that has imported this module (and so numpy,
    scipy and numba) once; each loads the compiled kernels from numba's disk cache."""
    return forked_pool(workers, [__name__])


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
        refused: list[BaseException] = []

        def submit() -> None:
            try:
                futures.extend(pool.submit(_member_takeoff, cfg, m) for m in members)
            except BaseException as error:  # a pool already broken, or this process a worker's start
                refused.append(error)

        submitting = threading.Thread(target=submit)
        submitting.start()
        try:
            central = _run(built, {})
            submitting.join()
            if refused:
                raise refused[0]
            here = {}
            for i in reversed(range(len(members))):
                if futures[i].cancel():  # not yet handed to a worker
                    here[i] = _member_takeoff(cfg, members[i])
            return central, [here[i] if i in here else f.result() for i, f in enumerate(futures)]
        except BaseException as error:  # a central take-off that raised, a dead worker, or Ctrl-C:
            submitting.join()            # the members left are not run
            pool.shutdown(cancel_futures=True)
            if isinstance(error, BrokenProcessPool):
                raise EnsembleError(
                    "an ensemble worker process died (killed, out of memory, or started from a script "
                    "without an `if __name__ == \"__main__\":` guard, which its start runs again); "
                    "workers=1 runs the ensemble in this process") from error
            raise


def run_ensemble(cfg: dict[str, Any], n: int, seed: int = 0, workers: int | None = None,
                 uncertainty: Uncertainty = UNCERTAINTY) -> Ensemble:
    """The take-off of ``cfg`` (a ``config.load`` result) and of ``n`` members drawn from
    ``uncertainty`` with ``seed`` (``draw_members``), on ``workers`` processes, this one
    included (default one per core; 1: all in this one).

    Raises ``ConfigError`` for a configuration the central take-off cannot run (before any
    worker starts, but for a start off the terrain), ``SimulationError`` if the rover finds
    no rest at the configured start and ``EnsembleError`` if a worker process dies; a member
    that fails is reported by its ``error``."""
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
