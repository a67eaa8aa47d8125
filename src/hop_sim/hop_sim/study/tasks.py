"""What a study worker runs: one take-off (``execute``), one control task (``execute_control``),
and the per-worker caches that make a study's runs cheap (spec's docstring: terrains, settled
starts and flat-ground calibrations, each bounded).

``run_study`` submits ``execute_task`` by reference, so a worker imports this module by its path
(``hop_sim.study.tasks``) from its own copy of ``hop_sim``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import socket
import time
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np

from hop_sim import scenario
from hop_sim.control import planner, strategy
from hop_sim.control.settings import Settings
from hop_sim.sim.hop import HopSimulation
from hop_sim.sim.placement import settled_state
from hop_sim.sim.support import describe_support
from hop_sim.sim import uncertainty
from hop_sim.study.spec import Run

# Per worker process: terrains by their config keys, the rest of a scenario by everything but
# its start, settled start states by everything settling depends on, flat-ground calibrations
# (the ``flat`` baseline) by configuration and wheel direction. Bounded so that a study over
# many seeds does not hold every terrain at once.
_TERRAINS: OrderedDict[str, Any] = OrderedDict()
_SCENARIOS: OrderedDict[str, Any] = OrderedDict()
_SETTLED: OrderedDict[str, np.ndarray] = OrderedDict()
_FLAT: OrderedDict[str, Any] = OrderedDict()
_MAX_TERRAINS = 8
_MAX_SCENARIOS = 64
_MAX_SETTLED = 512


def _cached(cache: OrderedDict, key: str, limit: int, make: Callable[[], Any]) -> Any:
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    value = cache[key] = make()
    while len(cache) > limit:
        cache.popitem(last=False)
    return value


def _scenario(cfg: dict[str, Any]) -> scenario.Scenario:
    """``scenario.build(cfg)`` with the worker's copy of the terrain: everything else is built
    for a flat ground, then the simulation is made again with the cached terrain; kept for the
    runs that differ only in their start (the study checked each run's whole configuration
    when it was loaded)."""
    key = json.dumps({k: v for k, v in cfg.items() if not k.startswith("start.")}, sort_keys=True)

    def build() -> scenario.Scenario:
        terrain_key = json.dumps({k: v for k, v in cfg.items() if k.startswith("terrain.")}, sort_keys=True)
        ground = _cached(_TERRAINS, terrain_key, _MAX_TERRAINS, lambda: scenario.terrain_from_config(cfg))
        flat = scenario.build({**cfg, "terrain.preset": "flat"})
        sim = flat.simulation
        return dataclasses.replace(flat, simulation=HopSimulation(sim.model, sim.contact, ground, sim.gravity,
                                                                  sim.integrator, sim.hop))
    return dataclasses.replace(_cached(_SCENARIOS, key, _MAX_SCENARIOS, build), config=cfg)


def _start(built: scenario.Scenario, tilt: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """The run's start state, settled once per worker for everything settling depends on: the
    configuration less the brake, and the ground's ``tilt`` (``built``'s gravity)."""
    cfg = built.config
    if built.simulation.terrain.is_flat or cfg["start.placement"] != "settled":
        return built.start_state()
    key = json.dumps({"config": {k: v for k, v in cfg.items() if not k.startswith("brake.")}, "tilt": tilt},
                     sort_keys=True)
    state = _cached(_SETTLED, key, _MAX_SETTLED, lambda: settled_state(
        built.simulation, cfg["start.x_m"], cfg["start.y_m"], cfg["start.yaw_rad"], rest=cfg["start.rest"]))
    return state.copy()


def execute(run: Run) -> dict[str, Any]:
    """Run one take-off; its outputs as a row (``store.OUTPUT_COLUMNS``). Never raises for a
    bad run: a failure is a row with ``ok = False`` and the error, so the study goes on."""
    started = time.perf_counter()
    row: dict[str, Any] = {"ok": False, "error": None, "worker": f"{socket.gethostname()}:{os.getpid()}"}
    settle_s = 0.0
    try:
        built, tilt = _scenario(run.config), (0.0, 0.0)
        if run.perturbation is not None:
            tilt = (run.perturbation["tilt_x_rad"], run.perturbation["tilt_y_rad"])
            built = dataclasses.replace(built, simulation=uncertainty.tilted(built.simulation, tilt))
        t0 = time.perf_counter()
        state = _start(built, tilt)
        settle_s = time.perf_counter() - t0
        if run.perturbation is not None:
            row.update(_support_columns(describe_support(built.simulation, state)))
        result = built.simulation.run(state, built.brake, t0=0.0, follow="takeoff")
    except Exception as exc:  # noqa: BLE001 - any failure of one run is that run's result
        row["error"] = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    else:
        row["rhs_evaluations"] = result.rhs_evaluations
        to = result.takeoff
        if to is not None:
            row.update(v_h_m_s=to.v_h_m_s, theta_h_rad=to.theta_h_rad, takeoff_time_s=to.time_s,
                       micro_contacts=to.micro_contacts,
                       vx_m_s=to.velocity_m_s[0], vy_m_s=to.velocity_m_s[1], vz_m_s=to.velocity_m_s[2],
                       takeoff_x_m=to.position_m[0], takeoff_y_m=to.position_m[1], takeoff_z_m=to.position_m[2])
        row["ok"] = bool(result.ok and to is not None)
        row["error"] = None if row["ok"] else (result.error or "no take-off")
    row["settle_wall_time_s"] = settle_s
    row["wall_time_s"] = time.perf_counter() - started
    return row


def _support_columns(support) -> dict[str, Any]:
    """``sim.support.Support`` as the row's ``support_*`` columns."""
    return {"support_rocks": support.rocks, "support_ground": int(support.ground), "support_kind": support.kind,
            "support_tilt_deg": support.tilt_deg, "support_depth_m": support.depth_m}


def execute_task(runs: list[Run]) -> list[dict[str, Any]]:
    """The rows of a task's runs (``Run.task``), in their order: a take-off run alone
    (``execute``), a traverse alone (``execute_traverse``), or a control task
    (``execute_control``)."""
    if runs[0].control is None:
        return [execute(run) for run in runs]
    if "tolerance_m" in runs[0].control:
        return [execute_traverse(run) for run in runs]
    return execute_control(runs)


def _flat_calibration(cfg: dict[str, Any], heading_rad: float, settings):
    """The ``flat`` method's calibration: the trial hop on flat ground (the rover upright at yaw
    0) along ``heading_rad``, by the pair that hops that way there. The pair that hops along it
    where the rover rests on rocks can be the one whose axis is vertical on flat ground, where
    braking it only turns the rover."""
    flat_cfg = {**cfg, "terrain.preset": "flat", "terrain.seed": 0, "start.x_m": 0.0, "start.y_m": 0.0,
                "start.yaw_rad": 0.0}
    pair, sign, _ = planner.choose_direction(heading_rad, 0.0)
    key = json.dumps({"config": {k: v for k, v in flat_cfg.items() if not k.startswith("brake.")}, "pair": pair,
                      "sign": sign, "beta_trial": settings.beta_trial_rad_s2}, sort_keys=True)

    def make():
        built = scenario.build(flat_cfg)
        return strategy.trial(built.simulation, built.start_state(), pair, sign, settings)[0]
    return _cached(_FLAT, key, _MAX_SETTLED, make)


def execute_control(runs: list[Run]) -> list[dict[str, Any]]:
    """Play one control task (runs of one start, grid point and heading) with
    ``hop_sim.control.strategy.play``; one row per run (``store.CONTROL_OUTPUT_COLUMNS``). Never
    raises for a bad run: a failure is a row with ``ok = False`` and the error."""
    started = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    first = runs[0]
    cfg, control = first.config, first.control
    targets = list(dict.fromkeys(run.control["target_m"] for run in runs))
    methods = list(dict.fromkeys(run.control["method"] for run in runs))
    settle_s = 0.0
    try:
        sim, state, settings, settle_s = _control_start(cfg, control)
        pair, sign, heading = strategy.direction(control["heading_rad"], state)
        flat, flat_error = None, None
        if "flat" in methods:
            try:
                flat = _flat_calibration(cfg, control["heading_rad"], settings)
            except planner.PlanError as exc:      # the flat method's runs fail; the others are played
                flat_error = f"flat-ground trial hop: {exc}"
        trial, outcomes = strategy.play(sim, state, control["heading_rad"], targets, methods, settings, flat,
                                        flat_error=flat_error)
    except Exception as exc:  # noqa: BLE001 - any failure of a task is its runs' result
        error = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
        return [{"ok": False, "error": error, "worker": worker, "settle_wall_time_s": settle_s,
                 "wall_time_s": time.perf_counter() - started} for _ in runs]
    by_key = {(o.target_m, o.method): o for o in outcomes}
    rows = []
    for run in runs:
        row = control_row(by_key[(run.control["target_m"], run.control["method"])], trial, settings)
        row.update(planned_heading_rad=heading, wheel_pair=pair, omega_sign=sign, worker=worker, settle_wall_time_s=settle_s, task_wall_time_s=time.perf_counter() - started)
        rows.append(row)
    return rows


#: A study's traverse methods as (planner method, aim) of ``strategy.traverse``.
TRAVERSE_PLANNERS = {"paper": ("paper", "touchdown"), "shooting": ("shooting", "touchdown"),
                     "model": ("model", "touchdown"), "model_rest": ("model", "rest")}


def _control_start(cfg: dict[str, Any], control: dict[str, Any]):
    """A control run's simulation, its settled start state, the controller's settings (eq. 31's
    g defaulting to |gravity| at the start) and the wall time the start took to settle."""
    built = _scenario(cfg)
    t0 = time.perf_counter()
    state = _start(built)
    settle_s = time.perf_counter() - t0
    sim = built.simulation
    g = control["g_m_s2"] or float(np.linalg.norm(sim.gravity.acceleration(state[0:3])))
    settings = Settings(g_m_s2=g, omega_f0_rad_s=abs(cfg["brake.omega_f0_rad_s"]), t_c_s=cfg["brake.t_c_s"],
                        beta_trial_rad_s2=control["beta_trial_rad_s2"], beta_max_rad_s2=control["beta_max_rad_s2"],
                        follow=control["follow"])
    return sim, state, settings, settle_s


def execute_traverse(run: Run) -> dict[str, Any]:
    """One traverse (``strategy.traverse``) from the run's settled start to the goal
    ``target_m`` away along its heading; one row (``store.CONTROL_OUTPUT_COLUMNS``), ``ok`` when
    the traverse ran (reached, or ended with its reason in ``error``: the budget spent, a plan
    refused, a hop that did not come to rest). Never raises: a failure is the row's error."""
    started = time.perf_counter()
    row: dict[str, Any] = {"ok": False, "worker": f"{socket.gethostname()}:{os.getpid()}"}
    cfg, control = run.config, run.control
    settle_s = 0.0
    try:
        sim, state, settings, settle_s = _control_start(cfg, control)
        heading, target = control["heading_rad"], control["target_m"]
        goal = (float(state[0]) + target * math.cos(heading), float(state[1]) + target * math.sin(heading))
        method, aim = TRAVERSE_PLANNERS[control["method"]]
        done = strategy.traverse(sim, sim.gravity, state, strategy.simulated_hop(sim, settings), goal,
                                 control["tolerance_m"], control["max_hops"], method, aim, settings)
        row.update(ok=True, error=done.reason or None, goal_x_m=goal[0], goal_y_m=goal[1],
                   hops=len(done.legs), trial_hops=done.trial_hops, final_distance_m=done.final_distance_m,
                   final_x_m=done.final_xy[0], final_y_m=done.final_xy[1],
                   planned_heading_rad=math.atan2(goal[1] - state[1], goal[0] - state[0]))
    except Exception as exc:  # noqa: BLE001 - any failure of a run is its result
        row["error"] = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    row["settle_wall_time_s"] = settle_s
    row["wall_time_s"] = row["task_wall_time_s"] = time.perf_counter() - started
    return row


def control_row(outcome, trial, settings) -> dict[str, Any]:
    """A control run's outputs (``store.CONTROL_OUTPUT_COLUMNS``) from its
    ``hop_sim.control.strategy.Outcome``, the task's trial hop and its ``settings.Settings``."""
    row: dict[str, Any] = {"ok": False, "error": outcome.error}
    if trial is not None and trial.result.takeoff is not None:
        t = trial.result.takeoff
        row.update(trial_v_h_m_s=t.v_h_m_s, trial_theta_h_rad=t.theta_h_rad,
                   trial_k_m_s=t.v_h_m_s / trial.beta_rad_s2, trial_wall_time_s=trial.wall_time_s)
    cal, plan, hop = outcome.calibration, outcome.plan, outcome.hop
    if cal is not None:
        row.update(k_m_s=cal.k_m_s, theta_cal_rad=cal.theta_h_rad, g_m_s2=settings.g_m_s2)
    if plan is not None:
        row.update(beta_rad_s2=plan.beta_rad_s2, predicted_v_h_m_s=plan.v_h_m_s,
                   predicted_flight_time_s=plan.flight_time_s, plan_wall_time_s=outcome.plan_wall_time_s)
    if outcome.rest is not None:
        low, high = outcome.rest.band_m
        row.update(predicted_rest_m=outcome.rest.median_m, predicted_rest_low_m=low, predicted_rest_high_m=high)
    if outcome.first is not None:
        f = outcome.first.result
        row.update(first_beta_rad_s2=outcome.first.beta_rad_s2,
                   first_touchdown_m=None if f.touchdown is None else f.touchdown.distance_m)
    if hop is None:
        return row
    r = hop.result
    row.update(hop_wall_time_s=hop.wall_time_s, rhs_evaluations=r.rhs_evaluations, bounces=r.bounces)
    cost = hop.wall_time_s + (outcome.first.wall_time_s if outcome.first is not None else 0.0)
    if outcome.method != "flat" and trial is not None:
        cost += trial.wall_time_s
    row["wall_time_s"] = cost + outcome.plan_wall_time_s
    target = outcome.target_m
    if r.takeoff is not None:
        to = r.takeoff
        row.update(v_h_m_s=to.v_h_m_s, theta_h_rad=to.theta_h_rad, real_k_m_s=to.v_h_m_s / hop.beta_rad_s2,
                   takeoff_x_m=to.position_m[0], takeoff_y_m=to.position_m[1], takeoff_z_m=to.position_m[2])
    if r.touchdown is not None and r.takeoff is not None:
        td = r.touchdown
        row.update(touchdown_m=td.distance_m, touchdown_error_m=td.distance_m - target,
                   touchdown_rel_error=(td.distance_m - target) / target,
                   flight_time_s=td.time_s - r.takeoff.time_s,
                   touchdown_x_m=td.position_m[0], touchdown_y_m=td.position_m[1])
    if r.settled is not None:
        rest = r.settled
        row.update(rest_m=rest.distance_m, rest_error_m=rest.distance_m - target,
                   rest_rel_error=(rest.distance_m - target) / target)
    row["ok"] = bool(r.ok and r.touchdown is not None and (settings.follow != "rest" or r.settled is not None))
    row["error"] = None if row["ok"] else (r.error or "no touchdown")
    return row
