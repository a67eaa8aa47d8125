"""The paper's take-off in hop_sim and in MuJoCo, side by side: wall time per take-off, v_h, theta_h.

Run from the repository root with the benchmark's own requirements (MuJoCo is no dependency
of the stack):

    pip install -r benchmarks/requirements.txt
    python benchmarks/bench_mujoco.py [--runs 10] [--timesteps 1e-4,1e-5,3e-6,1e-6]
        [--rocks rocks_11_12cm] [--confirm window|clear] [--set key=value ...]

What it measures. Both engines take the paper's take-off from flat ground and from the
``--rocks`` preset at the configured start (``--set`` changes the hop config of both, as
``hop takeoff --set`` does): hop_sim at rtol 1e-6, 1e-8 (its default) and 1e-10, MuJoCo at
each of ``--timesteps``. Every setting runs once as a warm-up, then N times in turns, so that
a change in the machine's load falls on all of them alike. The table gives the median wall
time per take-off, v_h, theta_h, the take-off time t_h, the micro-contacts, and hop_sim at
its default rtol over that MuJoCo row's time. Equal accuracy: a setting counts as converged
where v_h and theta_h lie within 0.1 % of those of its engine's finest setting. The summary
gives the ratio at MuJoCo's coarsest converged timestep against the issue's goals: hop_sim no
slower than MuJoCo on flat ground (<= 1), within 3x on rocks (<= 3). ``quick()`` gives those
two ratios (timesteps 1e-5, 3e-6 and 1e-6, 2 runs) for ``benchmarks/run_all.py``.

What is timed. hop_sim: ``HopSimulation.run(start, brake, follow="takeoff")`` from the brake
start to the confirmed take-off (the confirmation is a closed-form flight, ``sim/hop.py``), as
``hop takeoff`` runs it but for the placement at the start (``Scenario.start_state``, 20-40 ms
on 11-12 cm), which is made once and not timed, as MuJoCo's settling is not. MuJoCo: its steps from
the brake start to the step that finds no contact left, in MuJoCo's own loop
(``mujoco.rollout``, replaying from the same start with the same controls, bit for bit the
states of a first pass stepped in Python that found the take-off): Python's cost per step
is not counted as MuJoCo's. The flight that confirms the take-off is timed apart
("+confirm"): ``CONFIRM_S`` = 0.1 s without contact, or with ``--confirm clear`` hop_sim's own
criterion (centre of mass one hull radius above the highest terrain near, and rising), which
found the same take-off at 1e-4, 1e-5 and 1e-6 s on flat ground and on 11-12 cm. MuJoCo's
figure thus leaves out a cost it must pay: it is a lower bound. One thread each.

The rover in MuJoCo (``mjcf``). A free body with the rover's mass, and the braked pair of
wheels as one child body on a hinge about the pair's axis, at the centre of mass: spin
inertia ``2 m_f r_f^2``, ``m_f r_f^2`` about the other axes. The shell has the rest of the
mass and inertia, so that the rover with the wheels held has hop_sim's (``m a^2 / 6`` for the
cube, wheels included); the other four wheels do not spin and are part of the shell. The hull
is a box. The brake (eq. 2, ``model/flywheel.py``) is a velocity servo on the hinge,
``tau = k_v (omega_ref - omega_rel)`` with ``k_v`` = 1e4 N m s/rad, an internal torque pair
between shell and wheels, ``omega_ref`` being hop_sim's ``BrakeCommand.pair_speed`` at the end
of each step (beta for t_c, lock-up included): the relative speed follows eq. 2 within about
2e-3 rad/s of the 5.2 rad/s braked (the summary prints it). Integrator ``implicitfast`` (the
servo's damping implicit), Newton solver, elliptic friction cones, gravity ``g`` along -z, the
ground plane, and on the rocks every rock whose circumscribed sphere comes within
``ROCK_RADIUS_M`` = 0.3 m of the start horizontally, as a convex mesh of hop_sim's rock cut at
the ground (``RockTerrain.rock``).

Contact mapping. hop_sim's contact is an elastic foundation (eqs. 8-11): pressure ``c_l u``
over the overlap, ``c_l`` = 5.06e7 N/m^3. MuJoCo's is a soft constraint per contact point,
reference acceleration ``-b v - k r`` along the normal, linear in the depth ``r``. solref =
(timeconst, dampratio) = (1 / omega_n, 1) gives the rover resting on a face the same vertical
natural frequency on both, ``omega_n = sqrt(c_l A / m)`` = 318 rad/s with ``A`` the face area
(timeconst 3.1 ms); solimp = (0.99, 0.99, 0.001) keeps the impedance constant, so that the
spring carries the load; friction mu (condim 3) on every geom. The match holds for a face: on
an edge or a corner hop_sim's force grows with the overlap volume (as u^2, u^3), MuJoCo's stays
linear in the depth per contact point. hop_sim's damping (eq. 9, ramped with the depth) is
about 1e-5 of critical at the nanometre depths of a resting rover, next to none; MuJoCo runs
critically damped, its default, because it has to settle the rover on the rocks: on flat
ground its v_h moves by at most 0.03 % between dampratio 1, 0.1 and 0.01 at 1e-6 s. Its friction is
Coulomb's, without hop_sim's ``v_eps`` regularisation.

Start. hop_sim's start pose (``Scenario.start_state``: resting on the ground, or settled on the
rocks by ``sim/placement.py``) is not at rest in MuJoCo's contact: on the rocks it presses
0.15 mm into them, which MuJoCo's linear contact answers with a kick. So MuJoCo settles it
(``settled_start``): lifted until the deepest contact just touches, wheels held, under a
gravity lowered a decade at a time from 1 m/s^2 to ``g``. At the default start on 11-12 cm it
comes to rest on the same three rocks as hop_sim's rover, 0.2 mm from its pose. The wheels
then get omega_f0 and the brake starts; every timestep starts from that state. Take-off in
MuJoCo is the first step with no contact after the last contact; v_h is the centre of mass
speed there, theta_h the angle of its velocity above the horizontal, and the micro-contacts
are the contact ends before it.
"""

from __future__ import annotations

import argparse
import functools
import math
import statistics
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from hop_sim import config, scenario
from hop_sim.errors import HopError

REQUIREMENTS = "benchmarks/requirements.txt"
CONFIRM_S = 0.1            # s without contact that confirm MuJoCo's take-off (--confirm window)
ROCK_RADIUS_M = 0.3        # rocks this near the start go into the MuJoCo model
SERVO_KV = 1.0e4           # N m s/rad: the brake servo's gain
SOLIMP = 0.99              # MuJoCo's contact impedance, constant
DAMPRATIO = 1.0            # MuJoCo's contact damping ratio
SETTLE_DT_S = 1.0e-4
SETTLE_SPEED_M_S = 1.0e-6  # settled: centre of mass speed plus rim speed below this, in contact
SETTLE_FIRST_S = 3.0       # at 1 m/s^2: the rover tips onto its supports
SETTLE_STAGE_S = 0.5       # each lower gravity: the contacts relax
MAX_CONTACT_S = 2.0        # MuJoCo has no take-off if still in contact after this (s) ...
MAX_TIME_S = 30.0          # ... or none confirmed after this
ROLLOUT_CHUNK = 20000      # steps per rollout call while confirming
ACCURACY = 1e-3            # converged: v_h and theta_h within this (relative) of the finest setting
OURS_RTOLS = (1e-6, 1e-8, 1e-10)
OURS_DEFAULT_RTOL = 1e-8
_AXES = {"x": 0, "y": 1, "z": 2}


class BenchError(Exception):
    """Bad input to the benchmark, or a take-off it could not measure: one line, exit 2 or 1."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


def _mujoco():
    try:
        import mujoco
    except ImportError:
        raise BenchError(f"mujoco is not installed: pip install -r {REQUIREMENTS}", 2) from None
    return mujoco


@dataclass(frozen=True)
class Figures:
    """One engine at one setting: median wall time per take-off and the take-off it found."""

    engine: str
    terrain: str
    setting: str
    wall_ms: float
    v_h_m_s: float
    theta_h_rad: float
    time_s: float
    micro_contacts: int
    confirm_ms: float | None = None
    servo_error_rad_s: float | None = None


def near_rocks(terrain, x_m: float, y_m: float, radius_m: float) -> list[int]:
    """Rocks whose circumscribed sphere comes within ``radius_m`` of (x, y), horizontally."""
    if terrain.is_flat:
        return []
    reach = np.hypot(terrain.centers_m[:, 0] - x_m, terrain.centers_m[:, 1] - y_m) - 0.5 * terrain.diameters_m
    return [int(k) for k in np.nonzero(reach < radius_m)[0]]


def _numbers(values) -> str:
    return " ".join(f"{v:.17g}" for v in np.ravel(values))


def mjcf(sc: scenario.Scenario, timestep_s: float, rocks: list[int], dampratio: float = DAMPRATIO) -> str:
    """The rover, the ground and ``rocks`` of ``sc`` as an MJCF model (see the module docstring)."""
    sim, brake = sc.simulation, sc.brake
    model, wheels = sim.model, sim.model.flywheels
    axis = np.eye(3)[_AXES[brake.pair]]
    spin = 2.0 * wheels.spin_inertia_kg_m2
    wheel_inertia = np.diag(np.where(axis > 0, spin, 0.5 * spin))
    shell_inertia = model.inertia - wheel_inertia
    face_area = model.edge_m ** 2
    omega_n = math.sqrt(sim.contact.c_l * face_area / model.mass_kg)
    half = 0.5 * (model.hull_vertices.max(axis=0) - model.hull_vertices.min(axis=0))
    centre = 0.5 * (model.hull_vertices.max(axis=0) + model.hull_vertices.min(axis=0))
    terrain = sim.terrain
    meshes = "".join(f'<mesh name="rock{k}" vertex="{_numbers(terrain.rock(k).vertices)}"/>' for k in rocks)
    rock_geoms = "".join(f'<geom name="rock{k}" type="mesh" mesh="rock{k}"/>' for k in rocks)
    mu = sim.contact.friction_mu
    return f"""<mujoco model="hop rover">
  <option timestep="{timestep_s!r}" gravity="0 0 {-sim.gravity.g_m_s2!r}" integrator="implicitfast"
          cone="elliptic" solver="Newton"/>
  <default><geom solref="{1.0 / (omega_n * dampratio)!r} {dampratio!r}" solimp="{SOLIMP} {SOLIMP} 0.001"
                 friction="{mu!r} 0 0" condim="3"/></default>
  <asset>{meshes}</asset>
  <worldbody>
    <geom name="ground" type="plane" size="1 1 0.1"/>
    {rock_geoms}
    <body name="shell">
      <freejoint/>
      <inertial pos="0 0 0" mass="{model.mass_kg - 2.0 * wheels.mass_kg!r}"
                fullinertia="{_numbers(shell_inertia[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]])}"/>
      <geom name="hull" type="box" pos="{_numbers(centre)}" size="{_numbers(half)}" mass="0"/>
      <body name="wheels">
        <joint name="spin" type="hinge" axis="{_numbers(axis)}"/>
        <inertial pos="0 0 0" mass="{2.0 * wheels.mass_kg!r}" diaginertia="{_numbers(np.diag(wheel_inertia))}"/>
      </body>
    </body>
  </worldbody>
  <actuator><velocity name="brake" joint="spin" kv="{SERVO_KV!r}"/></actuator>
</mujoco>"""


def compiled(xml: str):
    """The MuJoCo model of ``xml``; a model MuJoCo refuses (a shell inertia that is not positive
    once the wheels are taken out, say) is a ``BenchError`` naming MuJoCo's reason."""
    try:
        return _mujoco().MjModel.from_xml_string(xml)
    except ValueError as exc:
        reason = " ".join(str(exc).split())
        raise BenchError(f"MuJoCo refuses the rover built from this config: {reason}", 2) from None


class MujocoTakeoff:
    """The take-off of ``sc`` in MuJoCo at ``timestep_s`` from ``start`` (an integration state,
    ``settled_start``). ``find`` steps it in Python and finds the take-off; ``timed`` repeats
    those very steps in MuJoCo's own loop (``mujoco.rollout``, the same controls and start,
    bit for bit the same states) and times them."""

    def __init__(self, sc: scenario.Scenario, timestep_s: float, rocks: list[int], start: np.ndarray,
                 dampratio: float = DAMPRATIO) -> None:
        mujoco = _mujoco()
        self.sc = sc
        self.model = compiled(mjcf(sc, timestep_s, rocks, dampratio))
        self.data = mujoco.MjData(self.model)
        self.start = start
        self.hull_radius_m = sc.simulation.hull_radius_m
        self.figures: dict[str, Any] | None = None
        self.steps: tuple[int, int] | None = None
        self._v_end: np.ndarray | None = None
        self._schedule_cache: tuple[np.ndarray, list[np.ndarray]] | None = None

    def _confirmed(self, t_end: float, confirm: str) -> bool:
        data, terrain = self.data, self.sc.simulation.terrain
        if confirm == "window":
            return data.time - t_end >= CONFIRM_S
        x, y, z = data.qpos[0:3]
        r = self.hull_radius_m
        return data.qvel[2] > 0.0 and z - r > terrain.top_height_near(x, y, r)

    def find(self, confirm: str = "window") -> dict[str, Any]:
        """Step from the start until the take-off is confirmed: its figures, and how far the
        wheels' relative speed strayed from eq. 2. Keeps the step counts for ``timed``."""
        mujoco = _mujoco()
        model, data, law = self.model, self.data, self.sc.brake.pair_speed
        mujoco.mj_setState(model, data, self.start, mujoco.mjtState.mjSTATE_INTEGRATION)
        dt, qvel = model.opt.timestep, data.qvel
        in_contact, t_end, n_end, micro, servo_error = True, 0.0, 0, 0, 0.0
        for n in range(1, round(MAX_TIME_S / dt)):
            # The servo's damping is implicit: the relative speed at the step's end follows the control.
            data.ctrl[0] = law(data.time + dt)
            mujoco.mj_step(model, data)
            servo_error = max(servo_error, abs(qvel[6] - law(data.time)))
            # data.ncon is that of the state the step started from, at data.time - dt.
            if in_contact and data.ncon == 0:
                in_contact, t_end, n_end, self._v_end = False, data.time - dt, n, qvel[0:3].copy()
            elif data.ncon and not in_contact:
                in_contact, micro = True, micro + 1
            elif not in_contact and self._confirmed(t_end, confirm):
                break
            if in_contact and data.time > MAX_CONTACT_S:
                break
        if in_contact or not self._confirmed(t_end, confirm):
            raise BenchError(f"MuJoCo at {dt:g} s: no take-off confirmed within {MAX_CONTACT_S:g} s of contact "
                             f"and {MAX_TIME_S:g} s in all", 1)
        self.steps, self._schedule_cache = (n_end, n - n_end), None
        v = self._v_end
        self.figures = {"v_h_m_s": float(np.linalg.norm(v)), "time_s": t_end, "micro_contacts": micro,
                        "theta_h_rad": math.atan2(v[2], math.hypot(v[0], v[1])), "servo_error_rad_s": servo_error}
        return self.figures

    def _controls(self, t: float, count: int) -> tuple[np.ndarray, float]:
        """The controls ``find`` sets in ``count`` steps from time ``t``, and the time after them,
        summed step by step as MuJoCo sums it."""
        law, dt = self.sc.brake.pair_speed, self.model.opt.timestep
        controls = np.empty((1, count, 1))
        for k in range(count):
            controls[0, k, 0] = law(t + dt)
            t += dt
        return controls, t

    def _schedule(self) -> tuple[np.ndarray, list[np.ndarray]]:
        """The controls of the steps to the take-off, and those of the confirmation in chunks of
        at most ``ROLLOUT_CHUNK`` steps (made once)."""
        if self._schedule_cache is None:
            n_end, n_confirm = self.steps
            to_end, t = self._controls(0.0, n_end)
            chunks = []
            for first in range(0, n_confirm, ROLLOUT_CHUNK):
                chunk, t = self._controls(t, min(ROLLOUT_CHUNK, n_confirm - first))
                chunks.append(chunk)
            self._schedule_cache = (to_end, chunks)
        return self._schedule_cache

    def timed(self) -> tuple[float, float]:
        """Wall time (s) of MuJoCo's steps from the start to the take-off found by ``find``, and
        of the steps that confirmed it, in MuJoCo's own loop."""
        mujoco = _mujoco()
        from mujoco import rollout

        model, data = self.model, self.data
        to_end_controls, confirm_controls = self._schedule()
        mujoco.mj_setState(model, data, self.start, mujoco.mjtState.mjSTATE_INTEGRATION)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        initial = np.zeros((1, mujoco.mj_stateSize(model, spec)))
        mujoco.mj_getState(model, data, initial[0], spec)
        warm = data.qacc_warmstart.copy()[None]
        to_end = np.zeros((1, to_end_controls.shape[1], initial.shape[1]))
        confirming = np.zeros((1, ROLLOUT_CHUNK, initial.shape[1]))
        started = time.perf_counter()
        rollout.rollout(model, data, initial, to_end_controls, initial_warmstart=warm, state=to_end)
        ended = time.perf_counter()
        state = to_end[:, -1]
        for chunk in confirm_controls:
            out = confirming[:, :chunk.shape[1]]
            rollout.rollout(model, data, state, chunk, initial_warmstart=data.qacc_warmstart[None], state=out)
            state = out[:, -1]
        done = time.perf_counter()
        velocity = to_end[0, -1, 1 + model.nq:4 + model.nq]
        if not np.array_equal(velocity, self._v_end):
            raise BenchError(f"MuJoCo at {model.opt.timestep:g} s: its own loop did not repeat the take-off "
                             "found step by step", 1)
        return ended - started, done - ended


def settled_start(sc: scenario.Scenario, rocks: list[int]) -> np.ndarray:
    """MuJoCo's integration state of the rover at rest at ``sc``'s start, wheels at their speed
    before the brake, time 0.

    hop_sim's start pose, lifted until MuJoCo's deepest contact just touches, is settled by
    MuJoCo at ``SETTLE_DT_S`` with the wheels held, under a gravity lowered a decade at a time
    from 1 m/s^2 to the config's: a rest held by friction is the same pose under any gravity,
    and at 1e-4 m/s^2 the rover would take minutes of bouncing to find it (on a single support
    the spinning wheels would make it precess instead)."""
    mujoco = _mujoco()
    model = compiled(mjcf(sc, SETTLE_DT_S, rocks))
    data = mujoco.MjData(model)
    y = sc.start_state()
    data.qpos[0:3] = y[0:3]
    data.qpos[3:7] = (y[9], y[6], y[7], y[8])  # MuJoCo's quaternion is scalar first, hop_sim's scalar last
    mujoco.mj_forward(model, data)
    if data.ncon:
        data.qpos[2] -= min(0.0, float(data.contact.dist[:data.ncon].min()))
    g = sc.simulation.gravity.g_m_s2
    for stage, g_settle in enumerate([*(10.0 ** -k for k in range(8) if 10.0 ** -k > g), g]):
        model.opt.gravity[2] = -g_settle
        for _ in range(round((SETTLE_STAGE_S if stage else SETTLE_FIRST_S) / SETTLE_DT_S)):
            mujoco.mj_step(model, data)
    speed = np.linalg.norm(data.qvel[0:3]) + sc.simulation.hull_radius_m * np.linalg.norm(data.qvel[3:6])
    if not (data.ncon and speed < SETTLE_SPEED_M_S):
        raise BenchError(f"MuJoCo did not settle the rover at the start on {sc.simulation.terrain.name}: "
                         f"{speed:.3g} m/s, {data.ncon} contacts", 1)
    data.time = 0.0
    data.qvel[6] = data.ctrl[0] = sc.brake.pair_speed(0.0)
    state = np.zeros(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    return state


def _scenario(overrides: list[str], preset: str, rtol: float = OURS_DEFAULT_RTOL) -> scenario.Scenario:
    return scenario.build(config.load(None, [*overrides, f"terrain.preset={preset}", f"integrator.rtol={rtol!r}"]))


def _ours_run(sc: scenario.Scenario, label: str):
    """A timed take-off of ``sc`` from its start state, placed once and left out of the time as
    MuJoCo's settling is."""
    y0 = sc.start_state()

    def run() -> tuple[dict[str, Any], float, float | None]:
        start = time.perf_counter()
        result = sc.simulation.run(y0, sc.brake, t0=0.0, follow="takeoff")
        wall = time.perf_counter() - start
        if not result.ok:
            raise BenchError(f"hop_sim on {sc.config['terrain.preset']} at {label}: {result.error}", 1)
        t = result.takeoff
        return ({"v_h_m_s": t.v_h_m_s, "theta_h_rad": t.theta_h_rad, "time_s": t.time_s,
                 "micro_contacts": t.micro_contacts}, wall, None)
    return run


def _mujoco_run(takeoff: MujocoTakeoff) -> tuple[dict[str, Any], float, float | None]:
    return (takeoff.figures, *takeoff.timed())


def measure(overrides: list[str], preset: str, timesteps: list[float], runs: int,
          confirm: str = "window") -> tuple[list[Figures], int]:
    """Both engines on ``preset``: hop_sim at each of ``OURS_RTOLS``, MuJoCo at each of
    ``timesteps`` from one settled start (its take-off found once, ``MujocoTakeoff.find``); the
    median wall time of ``runs`` take-offs after a warm-up, taken in turns so that a change in
    the machine's load falls on all settings alike. Also the number of rocks MuJoCo was given."""
    settings = [("hop_sim", f"rtol {rtol:g}", _ours_run(_scenario(overrides, preset, rtol), f"rtol {rtol:g}"))
                for rtol in OURS_RTOLS]
    # The warm-up (imports, caches, first allocations), hop_sim's first: a config it cannot take
    # off from fails in a second, not after MuJoCo's long search.
    first = [run() for _, _, run in settings]
    sc = _scenario(overrides, preset)
    rocks = near_rocks(sc.simulation.terrain, sc.config["start.x_m"], sc.config["start.y_m"], ROCK_RADIUS_M)
    start = settled_start(sc, rocks)
    for dt in timesteps:
        takeoff = MujocoTakeoff(sc, dt, rocks, start)
        takeoff.find(confirm)
        settings.append(("MuJoCo", f"dt {dt:g} s", functools.partial(_mujoco_run, takeoff)))
        first.append(settings[-1][2]())
    walls: list[list[float]] = [[] for _ in settings]
    confirms: list[list[float]] = [[] for _ in settings]
    for _ in range(runs):
        for i, (engine, label, run) in enumerate(settings):
            figures, wall, extra = run()
            if figures["time_s"] != first[i][0]["time_s"]:
                raise BenchError(f"{engine} on {preset} at {label}: runs from the same start took off at "
                                 "different times", 1)
            walls[i].append(wall)
            confirms[i].append(extra)
    rows = []
    for i, (engine, label, _) in enumerate(settings):
        figures = first[i][0]
        rows.append(Figures(engine, preset, label, statistics.median(walls[i]) * 1e3, figures["v_h_m_s"],
                            figures["theta_h_rad"], figures["time_s"], figures["micro_contacts"],
                            None if engine == "hop_sim" else statistics.median(confirms[i]) * 1e3,
                            figures.get("servo_error_rad_s")))
    return rows, len(rocks)


def converged(rows: list[Figures]) -> Figures:
    """The coarsest of ``rows`` (ordered coarse to fine) whose v_h and theta_h lie within
    ``ACCURACY`` (relative) of the finest row's."""
    finest = rows[-1]
    return next(row for row in rows
                if abs(row.v_h_m_s - finest.v_h_m_s) <= ACCURACY * finest.v_h_m_s
                and abs(row.theta_h_rad - finest.theta_h_rad) <= ACCURACY * abs(finest.theta_h_rad))


@dataclass(frozen=True)
class Comparison:
    """Both engines on one terrain, and the ratio of their times at equal accuracy."""

    terrain: str
    ours: list[Figures]
    mujoco: list[Figures]
    rocks: int

    @property
    def ours_default(self) -> Figures:
        return self.ours[OURS_RTOLS.index(OURS_DEFAULT_RTOL)]

    @property
    def ratio(self) -> float:
        """hop_sim at its default rtol over MuJoCo at its coarsest converged timestep."""
        return self.ours_default.wall_ms / converged(self.mujoco).wall_ms


def compare(overrides: list[str], preset: str, timesteps: list[float], runs: int,
            confirm: str = "window") -> Comparison:
    rows, rocks = measure(overrides, preset, timesteps, runs, confirm)
    return Comparison(preset, [r for r in rows if r.engine == "hop_sim"], [r for r in rows if r.engine == "MuJoCo"],
                      rocks)


GOALS = {"flat": 1.0}
ROCK_GOAL = 3.0


def goal_of(terrain: str) -> float:
    return GOALS.get(terrain, ROCK_GOAL)


def table(comparisons: list[Comparison]) -> str:
    head = (f"{'engine':8s} {'terrain':14s} {'setting':12s} {'ms/take-off':>11s} {'+confirm':>9s} "
            f"{'v_h (m/s)':>10s} {'theta_h':>9s} {'t_h (s)':>8s} {'micro':>5s} {'ours/MuJoCo':>11s}")
    lines = [head, "-" * len(head)]
    for c in comparisons:
        for row in [*c.ours, *c.mujoco]:
            confirm = "" if row.confirm_ms is None else f"{row.confirm_ms:9.1f}"
            ratio = "" if row.engine == "hop_sim" else f"{c.ours_default.wall_ms / row.wall_ms:11.2f}"
            lines.append(f"{row.engine:8s} {row.terrain:14s} {row.setting:12s} {row.wall_ms:11.1f} {confirm:>9s} "
                         f"{row.v_h_m_s:10.7f} {math.degrees(row.theta_h_rad):9.4f} {row.time_s:8.5f} "
                         f"{row.micro_contacts:5d} {ratio:>11s}")
    return "\n".join(lines)


def summary(comparisons: list[Comparison]) -> str:
    lines = [f"equal accuracy: v_h and theta_h within {ACCURACY:.1%} of the engine's finest setting; "
             f"ratio = hop_sim at rtol {OURS_DEFAULT_RTOL:g} / MuJoCo at its coarsest such timestep"]
    for c in comparisons:
        ours, theirs = converged(c.ours), converged(c.mujoco)
        goal = goal_of(c.terrain)
        verdict = "met" if c.ratio <= goal else "not met"
        lines.append(f"  {c.terrain}: hop_sim converged from {ours.setting}, MuJoCo from {theirs.setting}; "
                     f"ratio {c.ratio:.2f} (goal <= {goal:g}: {verdict}); MuJoCo given {c.rocks} rocks; "
                     f"brake servo within {max(r.servo_error_rad_s for r in c.mujoco):.2g} rad/s of eq. 2")
    return "\n".join(lines)


def quick() -> list[dict]:
    """The two ratios at equal accuracy, flat ground and the 11-12 cm rocks, with fewer runs.
    Without MuJoCo installed, ``SystemExit`` with the one line that says so (a runner's "cannot
    run here")."""
    try:
        _mujoco()
    except BenchError as exc:
        raise SystemExit(str(exc)) from None
    comparisons = [compare([], preset, [1e-5, 3e-6, 1e-6], runs=2) for preset in ("flat", "rocks_11_12cm")]
    return [{"name": f"take-off time ratio ours/MuJoCo, {c.terrain}", "value": c.ratio, "unit": "x",
             "goal": f"<= {goal_of(c.terrain):.1f}", "met": c.ratio <= goal_of(c.terrain)} for c in comparisons]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        raise BenchError(message, 2)


def _timesteps(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if not values or not all(math.isfinite(v) and 0.0 < v <= 1e-3 for v in values):
        raise BenchError(f"--timesteps {text!r}: must be a comma-separated list of timesteps in (0, 1e-3] s", 2)
    return sorted(set(values), reverse=True)


def parse(argv: list[str] | None) -> argparse.Namespace:
    from hop_sim.model.rockfield import PRESETS

    parser = _Parser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="timed take-offs per engine and setting (default 10)")
    parser.add_argument("--timesteps", default="1e-4,1e-5,3e-6,1e-6", help="MuJoCo timesteps (s), comma-separated")
    parser.add_argument("--rocks", default="rocks_11_12cm", help="the rock preset (default rocks_11_12cm)")
    parser.add_argument("--confirm", choices=("window", "clear"), default="window",
                        help=f"MuJoCo's take-off confirmation: {CONFIRM_S:g} s without contact, or hop_sim's "
                        "criterion (centre of mass clear of the terrain by the hull radius)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="hop config override")
    args = parser.parse_args(argv)
    if args.runs < 1:
        raise BenchError(f"--runs {args.runs}: must be at least 1", 2)
    args.timesteps = _timesteps(args.timesteps)
    rock_presets = [name for name, size in PRESETS.items() if size is not None]
    if args.rocks not in rock_presets:
        raise BenchError(f"--rocks {args.rocks!r}: must be one of {', '.join(rock_presets)}", 2)
    return args


def _check_config(overrides: list[str]) -> None:
    """The config the MuJoCo model can be built from: the cube rover in uniform gravity, on the
    terrains the benchmark chooses."""
    cfg = config.load(None, overrides)
    if any(o.split("=", 1)[0].strip() == "terrain.preset" for o in overrides):
        raise BenchError("--set terrain.preset: the benchmark runs flat ground and --rocks; choose the rocks there", 2)
    if cfg["rover.vertices_m"]:
        raise BenchError("--set rover.vertices_m: the MuJoCo model is the cube rover (rover.edge_m) only", 2)
    if cfg["start.placement"] != "settled":
        raise BenchError(f"--set start.placement={cfg['start.placement']}: both engines start from the rover at "
                         "rest (settled)", 2)
    if cfg["gravity.model"] != "uniform":
        raise BenchError(f"--set gravity.model={cfg['gravity.model']}: the MuJoCo model has uniform gravity only", 2)


def main(argv: list[str] | None = None) -> int:
    try:
        args = parse(argv)
        _mujoco()
        _check_config(args.set)
        comparisons = [compare(args.set, preset, args.timesteps, args.runs, args.confirm)
                       for preset in ("flat", args.rocks)]
    except BenchError as exc:
        print(f"bench_mujoco: {exc}", file=sys.stderr)
        return exc.code
    except HopError as exc:
        print(f"bench_mujoco: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, ValueError) else 1
    except KeyboardInterrupt:
        print("bench_mujoco: interrupted", file=sys.stderr)
        return 130
    print(f"take-off of the paper's setup, median of {args.runs} runs after a warm-up; MuJoCo's time to its last "
          f"contact end, +confirm the {CONFIRM_S:g} s flight that confirms it ({args.confirm})")
    print(table(comparisons))
    print(summary(comparisons))
    return 0


if __name__ == "__main__":
    sys.exit(main())
