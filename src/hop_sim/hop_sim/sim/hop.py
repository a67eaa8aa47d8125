"""One hop, integrated: brake, take-off, flight, touchdown, bounces, rest (SPEC §3).

The equations of motion (``dynamics.rhs``; the integrator evaluates them with the terrain's
contact wrench in one compiled call, ``rhs.contact_derivative``) are integrated segment by
segment (``integrate.integrate``): by default with Dormand-Prince 5(4) steps taken in compiled
code (``dopri``; scipy's ``RK45`` method, step control and dense output), or with SciPy's
LSODA, BDF or Radau stepped as ``solve_ivp`` steps them. LSODA, left to choose, stays in its
non-stiff Adams mode through a take-off: at rtol 1e-8 the contact springs do not make the
problem stiff, and the explicit method takes as many steps. Error control is on every state
component, and events are located at:

- contact end / start: zero crossings of the terrain's signed gap (``terrain.gap``; its sign
  at the steps' ends from ``terrain.gap_sign``);
- apex: the centre of mass stops rising along the local vertical (gravity's up direction);
- the brake's breakpoints (start, release, lock-up), where the wheel acceleration jumps, are
  segment ends rather than events; each segment integrates one smooth piece of the law.

Free flight is not integrated where it has a closed form (``flight.py``: isotropic inertia,
wheels not accelerating; in uniform gravity wholly, in point-mass gravity the rotation, with
the centre of mass integrated on its own): the flight's state is evaluated exactly, its
touchdown, apex and clearance are located on that solution, and the time series holds
samples of it. Elsewhere (an anisotropic rover, a brake acting in flight, a flight whose
event search gives up) and with ``IntegratorSettings.analytic_flight`` off, the flight is
integrated like the rest of the hop; ``HopResult.rhs_evaluations`` does not count the centre
of mass' own evaluations. Both paths stop at the same events and agree to the integrator's error;
a whole hop's bounces amplify that error, so their rest positions differ
(``tests/sim/test_flight.py``).

Take-off is the instant contact ends for good: a contact end after which the centre of mass
reaches its apex without touching the terrain again. Each contact end that is followed by a
new contact before the apex is a micro-contact (paper §3.1.1). The apex of a slow hop is
minutes away, so the take-off is confirmed as soon as a new contact before the apex has
become impossible: once the centre of mass is higher than the hull radius above the highest
terrain point within that radius and still rising, no point of the hull can reach the
terrain before the apex (the same test, decided earlier). After take-off the flight
continues to the first touchdown; later contact starts count as bounces, and the rover is at
rest when its centre-of-mass speed and its rim speed (|omega| times the hull radius) stay
below ``settle_speed_m_s`` for ``settle_time_s`` with some contact in that time: a rover at rest on
the elastic layer keeps rocking on its corners at nanometre amplitudes, as the ramped damping
of eq. 9 vanishes with the penetration, so contact alone need not last.

Absolute tolerances: the resting penetration of the paper's cube is m g / (c_l A) ~ 1e-9 m, so
positions carry an absolute tolerance of 1e-13 m (times ``atol_scale``), velocities 1e-11 m/s,
quaternion components 1e-12, body rates 1e-11 rad/s; ``rtol`` applies on top.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hop_sim.config import DEFAULTS
from hop_sim.errors import ConfigError, SimulationError
from hop_sim.model.attitude import rotation_matrix
from hop_sim.model.contact import ContactParams, contact_wrench
from hop_sim.model.flywheel import BrakeCommand
from hop_sim.model.geometry import ConvexPolyhedron
from hop_sim.model.gravity import GravityModel
from hop_sim.model.rover import RoverModel
from hop_sim.model.terrain import Terrain
from hop_sim.sim.dynamics import STATE_SIZE, BrakeLaw, rate_in_frame
from hop_sim.sim.flight import FlightUnresolved, FreeFlight
from hop_sim.sim.flight_events import apex_time, clearance_time, first_contact, sample_times
from hop_sim.sim.integrate import integrate
from hop_sim.sim.rhs import Evaluations as _Evaluations
from hop_sim.sim.rhs import Interrupted, right_hand_side
from hop_sim.sim.validity import escape_speed, rest_problem, speed_bound, takeoff_problem, touchdown_problem

_ATOL = np.array([1e-13] * 3 + [1e-11] * 3 + [1e-12] * 4 + [1e-11] * 3)
MAX_ATOL_SCALE = 1e4


@dataclass(frozen=True)
class IntegratorSettings:
    """How the hop is integrated. ``analytic_flight``: evaluate free flight in closed form
    where ``flight.FreeFlight`` applies (False integrates it too, to compare the two).
    Defaults: ``config.DEFAULTS``; ``max_step_s`` is unlimited (``integrator.max_step_s = 0``)."""

    method: str = DEFAULTS["integrator.method"]
    rtol: float = DEFAULTS["integrator.rtol"]
    atol_scale: float = DEFAULTS["integrator.atol_scale"]
    max_step_s: float = math.inf
    max_rhs_evaluations: int = DEFAULTS["integrator.max_rhs_evaluations"]
    analytic_flight: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.analytic_flight, bool):
            raise ConfigError("integrator.analytic_flight", self.analytic_flight, "must be true or false")
        if not self.max_rhs_evaluations >= 1:
            raise ConfigError("integrator.max_rhs_evaluations", self.max_rhs_evaluations, "must be >= 1")
        if self.method not in ("LSODA", "BDF", "Radau", "RK45"):
            raise ConfigError("integrator.method", self.method, "must be LSODA, BDF, Radau or RK45")
        if not (math.isfinite(self.rtol) and 1e-14 <= self.rtol <= 1e-3):
            raise ConfigError("integrator.rtol", self.rtol, "must be in [1e-14, 1e-3]")
        if not (math.isfinite(self.atol_scale) and 0 < self.atol_scale <= MAX_ATOL_SCALE):
            # Beyond, the position tolerance (1e-13 m x atol_scale) passes the rover's resting
            # penetration (about 1e-9 m by default) and the contact is no longer resolved.
            raise ConfigError("integrator.atol_scale", self.atol_scale, f"must be in (0, {MAX_ATOL_SCALE:g}]")
        if not self.max_step_s > 0:
            raise ConfigError("integrator.max_step_s", self.max_step_s, "must be > 0")


@dataclass(frozen=True)
class HopSettings:
    """How far a hop is followed and when the rover is at rest; defaults ``config.DEFAULTS``."""

    max_time_s: float = DEFAULTS["hop.max_time_s"]
    settle_speed_m_s: float = DEFAULTS["hop.settle_speed_m_s"]
    settle_time_s: float = DEFAULTS["hop.settle_time_s"]

    def __post_init__(self) -> None:
        for key in ("max_time_s", "settle_speed_m_s", "settle_time_s"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"hop.{key}", value, "must be a finite number > 0")


@dataclass(frozen=True)
class Takeoff:
    time_s: float                      # since the brake started
    v_h_m_s: float
    theta_h_rad: float
    position_m: tuple[float, float, float]
    velocity_m_s: tuple[float, float, float]
    body_rates_rad_s: tuple[float, float, float]
    micro_contacts: int


@dataclass(frozen=True)
class Touchdown:
    time_s: float                      # since the brake started
    position_m: tuple[float, float, float]
    velocity_m_s: tuple[float, float, float]
    distance_m: float                  # horizontal, from the take-off position


@dataclass
class HopResult:
    ok: bool
    error: str | None
    takeoff: Takeoff | None = None
    touchdown: Touchdown | None = None
    settled: Touchdown | None = None
    bounces: int = 0
    contact_intervals: list[tuple[float, float]] = field(default_factory=list)
    final_state: NDArray[np.float64] | None = None
    final_time_s: float = 0.0
    rhs_evaluations: int = 0
    t: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    y: NDArray[np.float64] = field(default_factory=lambda: np.zeros((STATE_SIZE, 0)))

    def decimated(self, max_points: int = 2000) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(t, y)`` thinned to at most ``max_points`` of its points (solver steps, and samples
        of closed-form flights), always keeping the first and last, for plots and recordings."""
        if len(self.t) <= max_points:
            return self.t, self.y
        idx = np.unique(np.linspace(0, len(self.t) - 1, max_points).round().astype(int))
        return self.t[idx], self.y[:, idx]

    @property
    def hop_distance_m(self) -> float | None:
        """Horizontal distance from take-off to rest (to the first touchdown if not settled)."""
        end = self.settled or self.touchdown
        return None if end is None else end.distance_m


@dataclass(frozen=True)
class _Segment:
    """One stretch of a run: the states it went through and why it stopped: ``"gap"`` (a
    contact started or ended), ``"apex"`` (apex or clearance) or ``None`` (its end time)."""

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    hit: str | None
    flight: FreeFlight | None = None   # a closed-form flight: its state at any time in the segment


def _exact_at_start(event, t0: float, y0: NDArray[np.float64]):
    """``event`` with its value at ``t0`` taken from the exact start state ``y0``. solve_ivp
    compares an event's values at a step's ends, then brackets the crossing on its dense
    output; at a segment that starts on the contact boundary (gap exactly 0) the dense output's
    value at ``t0`` can differ in sign by rounding, and the bracket fails."""
    def at(t, y):
        return event(t0, y0) if t == t0 else event(t, y)
    sign = getattr(event, "sign", None)
    if sign is not None:
        at.sign = lambda t, y: event(t0, y0) if t == t0 else sign(t, y)
    if hasattr(event, "kernel"):
        at.kernel = event.kernel
    at.terminal, at.direction = getattr(event, "terminal", False), getattr(event, "direction", 0.0)
    return at


def _waiting_for_takeoff(run: _Progress, follow: str) -> bool:
    """Whether the run still waits for a take-off with the brake done and no candidate: at
    rest in contact, it has none to wait for (``validity``)."""
    return follow != "settle" and run.result.takeoff is None and run.candidate is None and run.t >= run.brake_done_s


def up_direction(gravity: GravityModel, r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Local vertical: against gravity at ``r``."""
    g = gravity.acceleration(r)
    norm = float(np.linalg.norm(g))
    return np.array([0.0, 0.0, 1.0]) if norm == 0.0 else -g / norm


def takeoff_angle(velocity: NDArray[np.float64], up: NDArray[np.float64]) -> float:
    """Angle between the velocity and the local ground plane (rad), positive upwards."""
    vertical = float(velocity @ up)
    horizontal = float(np.linalg.norm(velocity - vertical * up))
    return math.atan2(vertical, horizontal)


@dataclass
class _Progress:
    """A run between two segments: where the rover is, the states so far and what the hop
    has seen (the take-off candidate, micro-contacts, since when it has been calm)."""

    t: float
    y: NDArray[np.float64]
    in_contact: bool
    contact_since: float | None
    result: HopResult
    ts: list[NDArray[np.float64]]
    ys: list[NDArray[np.float64]]
    candidate: Takeoff | None = None
    takeoff_state: NDArray[np.float64] | None = None
    micro_contacts: int = 0
    calm_since: float | None = None
    flights: list[tuple[float, float, FreeFlight]] = field(default_factory=list)
    brake_done_s: float = 0.0                  # when the brake has stopped acting
    speed_bound_m_s: float = math.inf          # validity.speed_bound of the run's start


class HopSimulation:
    """A rover on a terrain under gravity: integrates hops from a given state. The model and
    the settings are fixed at construction; every integration is a function of its arguments."""

    def __init__(self, model: RoverModel, contact: ContactParams, terrain: Terrain,
                 gravity: GravityModel, integrator: IntegratorSettings = IntegratorSettings(),
                 hop: HopSettings = HopSettings()) -> None:
        self.model = model
        self.contact = contact
        self.terrain = terrain
        self.gravity = gravity
        self.integrator = integrator
        self.hop = hop
        self.hull = ConvexPolyhedron.from_vertices(model.hull_vertices)
        self.hull_radius_m = float(np.linalg.norm(model.hull_vertices, axis=1).max())

    def with_max_time(self, max_time_s: float) -> HopSimulation:
        """This simulation with hops followed for at most ``max_time_s`` (itself if unchanged)."""
        hop = HopSettings(max_time_s=max_time_s, settle_speed_m_s=self.hop.settle_speed_m_s,
                          settle_time_s=self.hop.settle_time_s)
        if hop == self.hop:
            return self
        return HopSimulation(self.model, self.contact, self.terrain, self.gravity, self.integrator, hop)

    def derivative(self, t: float, y: NDArray[np.float64], brake: BrakeCommand | None) -> NDArray[np.float64]:
        """The state's time derivative at ``t`` with the wheels of ``brake`` (or still)."""
        piece = brake.phase(t) if brake is not None else None
        return self._fun(piece, _Evaluations(), t)(t, np.asarray(y, dtype=float))

    # --- contact, as the dynamics see it -------------------------------------------------
    def placed_hull(self, y: NDArray[np.float64]) -> ConvexPolyhedron:
        return self.hull.moved(rotation_matrix(y[6:10]), np.asarray(y[0:3], dtype=float))

    def contact_state(self, y: NDArray[np.float64], outlined: bool = False):
        """(elements, force, moment about the CoM, normal forces, friction forces), terrain frame;
        the elements with their cells when ``outlined``."""
        rot = rotation_matrix(y[6:10])
        elements = self.terrain.elements(self.hull.moved(rot, y[0:3]), outlined)
        if len(elements) == 0:
            zero = np.zeros(3)
            return elements, zero, zero, np.zeros(0), np.zeros((0, 3))
        omega_world = rot @ y[10:13] - self.gravity.spin_rad_s
        force, moment, fn, ft = contact_wrench(elements, y[3:6], omega_world, y[0:3], self.contact)
        return elements, force, moment, fn, ft

    def gap(self, y: NDArray[np.float64]) -> float:
        rot = rotation_matrix(y[6:10])
        return self.terrain.gap(self.model.hull_vertices @ rot.T + y[0:3])

    def gap_sign(self, y: NDArray[np.float64]) -> float:
        """A value with the sign of ``gap(y)`` (``Terrain.gap_sign``; the gap itself for a
        terrain that has no cheaper one)."""
        rot = rotation_matrix(y[6:10])
        vertices = self.model.hull_vertices @ rot.T + y[0:3]
        sign = getattr(self.terrain, "gap_sign", None)
        return self.terrain.gap(vertices) if sign is None else sign(vertices)

    def _fun(self, brake: BrakeLaw | None, evaluations: _Evaluations, t_ref: float = 0.0):
        """The integrator's right-hand side ``fun(t, y)`` (``rhs.right_hand_side``) for wheels
        in one smooth piece of the brake law (a ``BrakePhase`` or ``None``), taken at ``t_ref``
        with its rate. Each call counts in ``evaluations``."""
        return right_hand_side(self.model, self.gravity, self.terrain, self.contact, self.hull, brake, evaluations,
                               self.integrator.max_rhs_evaluations, t_ref)

    def trajectory(self, y0: NDArray[np.float64], t_end: float, brake: BrakeCommand | None = None,
                   t0: float = 0.0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Integrate from ``t0`` to ``t_end`` with no events (split at the brake's breakpoints);
        returns the solver's steps ``(t, y)``, ``y`` of shape (13, len(t)). Raises
        ``SimulationError`` when the integration fails."""
        atol = _ATOL * self.integrator.atol_scale
        cuts = [t0, *sorted(b for b in (brake.breakpoints if brake is not None else ()) if t0 < b < t_end), t_end]
        y = np.asarray(y0, dtype=float)
        ts, ys = [np.array([t0])], [y[:, None]]
        evaluations = _Evaluations()
        for a, b in zip(cuts[:-1], cuts[1:]):
            fun = self._fun(brake.phase(a) if brake is not None else None, evaluations, a)
            sol = integrate(fun, a, b, y, self.integrator.method, self.integrator.rtol, atol,
                            self.integrator.max_step_s, [])
            if sol.failed:
                raise SimulationError(f"integration failed at t = {sol.t[-1]:.6g} s: {sol.message}")
            ts.append(sol.t[1:])
            ys.append(sol.y[:, 1:])
            y = sol.y[:, -1]
        return np.concatenate(ts), np.concatenate(ys, axis=1)

    # --- the hop ------------------------------------------------------------------------
    def run(self, y0: NDArray[np.float64], brake: BrakeCommand | None, t0: float = 0.0,
            follow: str = "rest") -> HopResult:
        """Integrate from ``y0`` at ``t0`` with ``brake``; ``follow`` is ``"takeoff"``,
        ``"touchdown"`` or ``"rest"`` (how far to follow the hop), or ``"settle"`` (no hop: the
        motion from ``y0`` until the rover is at rest, with no take-off watched). The run goes
        segment by segment (``HopRun.advance``), each ending at an event, a brake breakpoint or
        a rest check."""
        run = self.start(y0, brake, t0, follow)
        while not run.done:
            run.advance()
        return run.result()

    def start(self, y0: NDArray[np.float64], brake: BrakeCommand | None, t0: float = 0.0,
              follow: str = "rest", interrupted: Callable[[], bool] | None = None) -> HopRun:
        """A run from ``y0`` at ``t0`` that the caller advances one segment at a time
        (``HopRun.advance``); driven to its end it is ``run``. ``interrupted``, when given, is
        asked every few right-hand-side evaluations; once it answers true the segment being
        integrated is abandoned (``Interrupted``) and the run stays where it was."""
        return HopRun(self, y0, brake, t0, follow, interrupted)

    def _events(self):
        """The run's event functions for ``integrate``: the gap (its direction set per segment:
        contact end or start; its sign alone at the steps' ends, ``gap_sign``), the apex and
        the clearance (both confirm a take-off)."""
        def gap_event(_t, yy):
            return self.gap(yy)
        gap_event.terminal = True
        gap_event.sign = lambda _t, yy: self.gap_sign(yy)
        sign_arguments = getattr(self.terrain, "gap_sign_arguments", None)
        if sign_arguments is not None:
            # The rover's hull and the terrain's arguments for a compiled sign test (``dopri``).
            hull = np.ascontiguousarray(self.model.hull_vertices, dtype=float)
            gap_event.kernel = (hull, sign_arguments(hull))

        def apex_event(_t, yy):
            return float(yy[3:6] @ up_direction(self.gravity, yy[0:3]))
        apex_event.terminal = True
        apex_event.direction = -1.0

        def clear_event(_t, yy):
            r = self.hull_radius_m
            return float(yy[2] - r - self.terrain.top_height_near(yy[0], yy[1], r))
        clear_event.terminal = True
        clear_event.direction = 1.0
        return gap_event, apex_event, clear_event

    def _next_segment(self, run: _Progress, brake: BrakeCommand | None, breakpoints: list[float], t_end: float,
                      follow: str, events, evaluations: _Evaluations) -> _Segment | None:
        """The run's next segment from ``run.t``: the closed-form flight where it applies
        (``_fly``), else integrated (``_integrate``). ``None`` when the integration fails, with
        ``run.result.error`` set."""
        gap_event, apex_event, clear_event = events
        gap_event.direction = 1.0 if run.in_contact else -1.0
        active = [gap_event]
        watching_apex = (not run.in_contact) and run.candidate is not None and run.result.takeoff is None
        if watching_apex:
            active += [apex_event, clear_event]
        t, y = run.t, run.y
        segment_end = next((b for b in breakpoints if b > t + 1e-15), t_end)
        if run.in_contact and (follow in ("rest", "settle") or _waiting_for_takeoff(run, follow)):
            segment_end = min(segment_end, t + self.hop.settle_time_s)
        # The brake law is smooth within a segment; its piece is taken at the segment start
        # so the solver's last stage, at a breakpoint, still sees this piece.
        piece = brake.phase(t) if brake is not None else None
        flight = (FreeFlight.start(t, y, self.model, self.gravity, piece)
                  if self.integrator.analytic_flight and not run.in_contact else None)
        try:
            segment = None if flight is None else self._fly(flight, segment_end, watching_apex)
            if segment is None:
                segment = self._integrate(run, piece, segment_end, active, evaluations)
        except (SimulationError, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            run.result.error = f"integration failed at t = {t:.6g} s: {exc}"
            return None
        return segment

    def _integrate(self, run: _Progress, piece: BrakeLaw | None, segment_end: float, events: list,
                   evaluations: _Evaluations) -> _Segment | None:
        """``run.t`` to ``segment_end`` or the first of ``events`` (``integrate.integrate``, which
        steps as ``solve_ivp``); ``None`` when it fails, with ``run.result.error`` set."""
        settings = self.integrator
        t = run.t
        stretch = integrate(self._fun(piece, evaluations, t), t, segment_end, run.y, settings.method, settings.rtol,
                            _ATOL * settings.atol_scale, settings.max_step_s,
                            [_exact_at_start(event, t, run.y) for event in events])
        if stretch.failed or not np.all(np.isfinite(stretch.y)):
            run.result.error = f"integration failed at t = {stretch.t[-1]:.6g} s: {stretch.message}"
            return None
        # The events are the gap's, then the apex's and the clearance's (watched together).
        hit = None if stretch.event is None else "gap" if stretch.event == 0 else "apex"
        return _Segment(stretch.t, stretch.y, hit)

    def _record(self, run: _Progress, segment: _Segment, follow: str, t_brake: float) -> bool:
        """Append ``segment`` to the run and read the hop from where it stopped: a contact end
        (a take-off candidate), a contact start (a micro-contact before take-off, a bounce after
        it), an apex (the take-off confirmed), or rest. Whether the run is done."""
        run.ts.append(segment.t[1:])
        run.ys.append(segment.y[:, 1:])
        if segment.flight is not None:
            run.flights.append((float(segment.t[0]), float(segment.t[-1]), segment.flight))
        run.t, run.y = float(segment.t[-1]), segment.y[:, -1].copy()
        run.y[6:10] /= np.linalg.norm(run.y[6:10])
        result, t, y = run.result, run.t, run.y
        hit_gap = segment.hit == "gap"
        hit_apex = segment.hit == "apex"
        waiting = _waiting_for_takeoff(run, follow)
        if follow == "settle" or (follow == "rest" and result.takeoff is not None) or waiting:
            run.calm_since = self._update_calm(segment, run.calm_since)
        if hit_gap and run.in_contact:
            run.in_contact = False
            result.contact_intervals.append((run.contact_since, t))
            if result.takeoff is None and follow != "settle":
                run.candidate = self._takeoff(t - t_brake, y, run.micro_contacts)
                run.takeoff_state = y.copy()
                run.calm_since = None          # a calm before this contact ended does not carry past it
        elif hit_gap:
            run.in_contact = True
            run.contact_since = t
            if follow == "settle":
                pass
            elif result.takeoff is None:
                run.micro_contacts += 1
                run.candidate = None
            else:
                result.bounces += 1
                if result.touchdown is None:
                    result.touchdown = self._touchdown(t - t_brake, y, run.takeoff_state)
                    result.error = touchdown_problem(self.gravity, run.takeoff_state[0:3], run.takeoff_state[3:6],
                                                     y[0:3], y[3:6])
                    if follow == "touchdown" or result.error:
                        result.ok = result.error is None
                        return True
        elif hit_apex:
            result.takeoff = run.candidate
            result.error = self._takeoff_problem(run, follow)
            if follow == "takeoff" or result.error:
                result.ok = result.error is None
                return True
        calm = run.calm_since is not None and t - run.calm_since >= self.hop.settle_time_s
        if waiting and calm and run.in_contact:
            result.error = (f"no take-off: the rover is at rest in contact {t - run.brake_done_s:.3g} s after "
                            "the brake stopped")
            return True
        if (follow in ("rest", "settle") and calm
                and (run.in_contact or (result.contact_intervals and result.contact_intervals[-1][1] >= run.calm_since))):
            result.settled = self._touchdown(t - t_brake, y, run.takeoff_state)
            result.error = rest_problem(self.terrain.elements(self.placed_hull(y)).depth)
            result.ok = result.error is None
            return True
        return False

    def _takeoff_problem(self, run: _Progress, follow: str) -> str | None:
        """Why the confirmed take-off cannot be reported (``validity``), or why the hop ends
        there: it escapes the body, so there is no touchdown to follow."""
        takeoff = run.candidate
        problem = takeoff_problem(takeoff.v_h_m_s, takeoff.theta_h_rad, run.speed_bound_m_s)
        if problem is None and follow != "takeoff":
            escape = escape_speed(self.gravity, run.takeoff_state[0:3], run.takeoff_state[3:6])
            if escape is not None:
                problem = (f"escaped: the take-off at {takeoff.v_h_m_s:.4g} m/s reaches the body's escape speed "
                           f"({escape:.4g} m/s inertial); it never comes down")
        return problem

    def _takeoff(self, time_s: float, y: NDArray[np.float64], micro_contacts: int) -> Takeoff:
        """The take-off, were the contact that just ended at ``y`` the last one."""
        up = up_direction(self.gravity, y[0:3])
        v = y[3:6]
        return Takeoff(time_s=time_s, v_h_m_s=float(np.linalg.norm(v)), theta_h_rad=takeoff_angle(v, up),
                       position_m=tuple(y[0:3]), velocity_m_s=tuple(v), body_rates_rad_s=tuple(y[10:13]),
                       micro_contacts=micro_contacts)

    def _fly(self, flight: FreeFlight, t_stop: float, watching_apex: bool) -> _Segment | None:
        """The closed-form flight up to ``t_stop`` or its first event, where the integrator
        with the run's events would stop; ``None`` if the event search cannot settle it
        (``flight.FlightUnresolved``: a grazing contact end, or a hull skimming a rock), which
        leaves the flight to the integrator."""
        hit = None
        if watching_apex:
            apex = apex_time(flight)
            if apex is not None and apex <= t_stop:
                t_stop, hit = apex, "apex"
            clear = clearance_time(flight, self.terrain, self.hull_radius_m, t_stop)
            if clear is not None:
                t_stop, hit = clear, "apex"
        try:
            touch = first_contact(flight, self.terrain, self.model.hull_vertices, t_stop)
        except FlightUnresolved:
            return None
        if touch is not None:
            t_stop, hit = touch, "gap"
        times = sample_times(flight, t_stop, self.hull_radius_m)
        return _Segment(times, flight.state(times), hit, flight)

    def settle(self, y0: NDArray[np.float64], max_time_s: float) -> NDArray[np.float64]:
        """Integrate from ``y0`` with the wheels still until the rover is at rest in contact,
        by the hop's rest test (``hop.settle_speed_m_s`` for ``hop.settle_time_s``), and
        return that state. Raises ``SimulationError`` if that takes longer than ``max_time_s``."""
        settings, hop = self.integrator, self.hop
        atol = _ATOL * settings.atol_scale
        fun = self._fun(None, _Evaluations())
        t, y = 0.0, np.asarray(y0, dtype=float).copy()
        calm_since: float | None = None
        while t < max_time_s:
            sol = integrate(fun, t, t + hop.settle_time_s, y, settings.method, settings.rtol, atol,
                            settings.max_step_s, [])
            if sol.failed or not np.all(np.isfinite(sol.y)):
                raise SimulationError(f"settling failed at t = {sol.t[-1]:.6g} s: {sol.message}")
            t, y = float(sol.t[-1]), sol.y[:, -1].copy()
            y[6:10] /= np.linalg.norm(y[6:10])
            calm_since = self._update_calm(sol, calm_since) if self.gap(y) < 0.0 else None
            if calm_since is not None and t - calm_since >= hop.settle_time_s:
                return y
        raise SimulationError(f"the rover did not come to rest within {max_time_s:g} s")

    def _update_calm(self, sol, calm_since: float | None) -> float | None:
        """Earliest time since which every step of the rover has been below the rest speed (its
        centre-of-mass speed plus its rim speed, both relative to the frame)."""
        speed = (np.linalg.norm(sol.y[3:6], axis=0)
                 + self.hull_radius_m * np.linalg.norm(rate_in_frame(sol.y, self.gravity), axis=0))
        fast = np.flatnonzero(speed >= self.hop.settle_speed_m_s)
        if len(fast) == 0:
            return float(sol.t[0]) if calm_since is None else calm_since
        last_fast = fast[-1]
        return None if last_fast == len(sol.t) - 1 else float(sol.t[last_fast + 1])

    @staticmethod
    def _touchdown(time_s: float, y: NDArray[np.float64], takeoff_state: NDArray[np.float64] | None) -> Touchdown:
        start = y[0:3] if takeoff_state is None else takeoff_state[0:3]
        return Touchdown(time_s=time_s, position_m=tuple(y[0:3]), velocity_m_s=tuple(y[3:6]),
                         distance_m=float(np.hypot(*(y[0:2] - start[0:2]))))


class HopRun:
    """A run in progress (``HopSimulation.start``): ``advance`` integrates its next segment,
    ``result`` is the ``HopResult`` once ``done``. Between segments it tells where the rover is
    (``t``, ``y``), what the hop has seen so far (``takeoff``, ``touchdown``, ``candidate_time``)
    and the states it went through (``times``/``states``: one array per segment, in order).
    A front end that publishes while the hop is integrated (the simulator node) reads those;
    driving it to the end is exactly ``HopSimulation.run``."""

    def __init__(self, simulation: HopSimulation, y0: NDArray[np.float64], brake: BrakeCommand | None,
                 t0: float, follow: str, interrupted: Callable[[], bool] | None) -> None:
        if follow not in ("takeoff", "touchdown", "rest", "settle"):
            raise ValueError(f"follow = {follow!r}: must be takeoff, touchdown, rest or settle")
        self.simulation = simulation
        self.brake = brake
        self.follow = follow
        self.t_brake = brake.t_start_s if brake is not None else t0
        self.t_end = t0 + simulation.hop.max_time_s
        # With the brake's stop among them, a run that waits for a take-off checks from then on whether it rests.
        stops = (*brake.breakpoints, brake.t_stop_s) if brake is not None else ()
        self._breakpoints = sorted(b for b in set(stops) if t0 < b < self.t_end)
        y = np.asarray(y0, dtype=float).copy()
        in_contact = simulation.gap(y) < 0.0
        self._run = _Progress(t=t0, y=y, in_contact=in_contact, contact_since=t0 if in_contact else None,
                              result=HopResult(ok=False, error=None), ts=[np.array([t0])],
                              ys=[np.asarray(y0, dtype=float)[:, None]],
                              brake_done_s=max(t0, brake.t_stop_s) if brake is not None else t0,
                              speed_bound_m_s=speed_bound(simulation.model, simulation.gravity, y, brake,
                                                          simulation.hull_radius_m))
        self._evaluations = _Evaluations(interrupted)
        self._events = simulation._events()
        self._result: HopResult | None = None

    # --- where the run is ---------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self._result is not None

    @property
    def t(self) -> float:
        return self._run.t

    @property
    def y(self) -> NDArray[np.float64]:
        return self._run.y

    @property
    def times(self) -> list[NDArray[np.float64]]:
        return self._run.ts

    @property
    def states(self) -> list[NDArray[np.float64]]:
        return self._run.ys

    @property
    def flights(self) -> list[tuple[float, float, FreeFlight]]:
        """The closed-form flights so far, as (start, end, flight): exact states between samples."""
        return self._run.flights

    @property
    def in_contact(self) -> bool:
        return self._run.in_contact

    @property
    def contact_since(self) -> float | None:
        """Start of the contact the rover is in (``None`` in flight)."""
        return self._run.contact_since if self._run.in_contact else None

    @property
    def contact_intervals(self) -> list[tuple[float, float]]:
        """Contacts that have ended, as (start, end) times."""
        return self._run.result.contact_intervals

    @property
    def takeoff(self) -> Takeoff | None:
        return self._run.result.takeoff

    @property
    def touchdown(self) -> Touchdown | None:
        return self._run.result.touchdown

    @property
    def candidate_time(self) -> float | None:
        """Time of the contact end that may prove to be the take-off, while that is undecided;
        whether the states after it are in the hop's flight is not known before then."""
        run = self._run
        if run.candidate is None or run.result.takeoff is not None:
            return None
        return self.t_brake + run.candidate.time_s

    # --- going on -----------------------------------------------------------------------
    def advance(self) -> bool:
        """Integrate the next segment and read the hop from where it stopped; whether the run
        has ended. ``Interrupted`` propagates with the run as it was before the call."""
        if self._result is not None:
            return True
        run, sim = self._run, self.simulation
        count = self._evaluations.count
        try:
            segment = sim._next_segment(run, self.brake, self._breakpoints, self.t_end, self.follow,
                                        self._events, self._evaluations)
        except Interrupted:
            self._evaluations.count = count
            raise
        if segment is None or sim._record(run, segment, self.follow, self.t_brake):
            self._finish()
        elif run.t >= self.t_end:
            run.result.error = (f"hop not finished within hop.max_time_s = {sim.hop.max_time_s:g} s "
                                f"(follow = {self.follow})")
            self._finish()
        return self.done

    def result(self) -> HopResult:
        """The run's ``HopResult``; only once it is ``done``."""
        if self._result is None:
            raise RuntimeError("the run has not ended")
        return self._result

    def _finish(self) -> None:
        run = self._run
        result = run.result
        if run.in_contact and run.contact_since is not None:
            result.contact_intervals.append((run.contact_since, run.t))
        result.final_state = run.y
        result.final_time_s = run.t
        result.rhs_evaluations = self._evaluations.count
        result.t = np.concatenate(run.ts)
        result.y = np.concatenate(run.ys, axis=1)
        self._result = result
