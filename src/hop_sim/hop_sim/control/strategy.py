"""The trial-hop strategy (paper §3.2, SPEC §6): its decisions, and its play on a simulation.

The decisions are pure functions that the controller node (``hop_control``) and the studies
both call, so a study measures the node's code: ``check_request`` (before a trial hop is spent),
``needs_trial`` (no calibration valid where the rover is), ``planner.choose_direction`` with
``planner.yaw_of`` (which way to hop), ``planner.calibrate`` (eq. 30 from the trial's take-off)
and ``plan`` (beta by eq. 31 or by shooting). The node sends the hops through the simulator's
action; ``play`` runs them on a ``hop_sim.sim.hop.HopSimulation`` directly, for studies
(``hop study`` with ``analysis: control``). It knows these ways to choose beta for a target
(``METHODS``):

- ``flat``: no trial hop; k and theta_h from a trial hop on flat ground (a calibration made
  once, elsewhere, passed in), beta by eq. 31;
- ``paper``: the paper's strategy: a trial hop at ``beta_trial`` from the start, eq. 30, eq. 31;
- ``repeated``: after the paper's real hop, k and theta_h again from that hop's own take-off
  (``k2 = v_h / beta``, eq. 30 at the real beta), a second hop planned by eq. 31 to the same
  target from the same start: what a refined next hop achieves;
- ``shooting``: the trial's calibration, beta by ``plan_hop_shooting`` (the ballistic flight
  integrated in the actual field and frame), flying from the rover's (x, y) at the trial's
  take-off height, as the node does;
- ``model``: beta by ``plan_hop_model`` on the hop the model predicts (``model_predictor``:
  the simulation of the rover from its resting state, to its first touchdown), corrected by the
  trial: a rover whose trial gave k below the model's trial is taken to brake as the model
  would at beta scaled by that ratio. In a study the model is the simulation itself, so the
  correction is 1 and the method measures the best a model-based planner can do when it knows
  the rover, its contact and the terrain: what remains is root-finding and chaos in beta;
- ``model_rest``: the model planner aimed at the rest point (below), the ``/plan_hop``
  request with ``method: model`` and ``aim: rest``.

Every hop starts from the same state (the rover at rest at its start; the trial's rover is put
back). The paper's strategy assumes the trial's take-off represents the spot the real hop
leaves from; one start measures exactly that (and the planner) and pairs the methods' hops:
same spot, same heading. The node hops again from where the trial came to rest, which adds the
spot-to-spot scatter of the take-off that a study's positions already sample.

Aiming at the rest point (``aim: rest``, ``plan_rest``; the study's method ``model_rest``).
Where the rover comes to rest is not a function a planner can invert: after its first touchdown
it bounces 60-130 times on the elastic layer, and the rest point jumps by metres for changes of
beta below 1 % (docs/control.md). It is a distribution, over beta and over what the model does
not know: an ensemble (``RestUncertainty``) predicts it, and the plan puts the ensemble's median
rest distance on the target.

The uncertainty model: each member is the planner's model with three contact parameters the
rover cannot measure on board multiplied by factors drawn log-uniformly and independently:
the friction coefficient ``contact.friction_mu`` in 1/1.2 .. 1.2, the damping
``contact.damping_n_s_m3`` in 1/1.5 .. 1.5 and the regularisation speed ``contact.v_eps_m_s``
in 1/2 .. 2 (the bands of the take-off ensemble, ``hop_sim.sim.uncertainty``, with friction
added: it decides how far the rover rolls). None of them moves a resting state (zero velocity),
so every member starts from the rover's state as it is. Each member is corrected by the trial
hop as the model planner corrects its single model (``strategy.model_predictor``): the member's
own trial at ``beta_trial`` from where the real trial started gives its k, and the member brakes
at beta times the measured k over that one. What the trial tells about the contact (a friction
that changes k) therefore leaves the take-off; what stays uncertain is the bounce and roll.
Not in the ensemble: the terrain beyond the spot (on a 2 m rock preset, hops longer than about
a metre come to rest on the flat plane around it, which the model knows). Member i draws from
``numpy.random.default_rng([seed, i])``: reproducible for a seed, and the first members of a
larger ensemble are those of a smaller one.

How the median is put on the target (``plan_rest``): the median rest distance grows smoothly
with the first touchdown's distance, while each member's rest does not. The model planner aims
the first touchdown at the target, the ensemble at that beta gives a median rest, the aim is
scaled by target / median; after a few rounds the plan whose median came nearest is reported.
Distances are horizontal, from the take-off point, as the first touchdown's.

The band of a prediction (``prediction_band``; ``/plan_hop``'s ``ensemble``, any method and
aim): the hop at the planned beta, to its first touchdown, by the model corrected by the trial
(as ``model_predictor``: for ``model`` the distance it aimed, for ``paper`` and ``shooting`` the
model's opinion of their plan) and by N perturbed models of it, each corrected by its own trial
the same way. The perturbations are the issue-18 uncertainty model (``hop_sim.sim.uncertainty``,
member i drawn as member i of ``hop takeoff --ensemble`` with the same seed): Young's modulus,
damping, v_eps, rtol and the ground's tilt, not the start moves (the rover's state is measured;
a member's other Young's modulus sinks the resting rover by a fraction of its nanometre-deep
rest). The band is the 5 % and 95 % quantiles over the members that touched down. On flat
ground the trial's correction leaves v_h within about 0.5 % (how far v_h is from proportional
to beta), theta_h within 0.05 deg (the tilt) and the distance within 1.5 % (64 members).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from hop_sim.control import planner
from hop_sim.control.planner import Calibration, Plan, PlanError, Stopped, calibrate, choose_direction_for
from hop_sim.control.settings import Settings
from hop_sim.errors import ConfigError
from hop_sim.model.flywheel import BrakeCommand
from hop_sim.model.gravity import GravityModel, UniformGravity
from hop_sim.sim.hop import HopResult, HopSimulation
from hop_sim.sim.uncertainty import UNCERTAINTY, Band, Uncertainty, draws, perturbed

METHODS = ("flat", "paper", "repeated", "shooting", "model", "model_rest")


@dataclass(frozen=True)
class Hop:
    beta_rad_s2: float
    result: HopResult
    wall_time_s: float


@dataclass(frozen=True)
class Outcome:
    """One method's hop to one target. ``calibration``: what the plan used; ``plan``; ``hop``:
    the hop executed (the second one for ``repeated``, whose first is ``first``). ``error``:
    why there is no hop (a refused plan, a trial or hop that failed). ``rest``: the rest
    ensemble's prediction at the plan's beta (``model_rest`` only)."""

    method: str
    target_m: float
    calibration: Calibration | None = None
    plan: Plan | None = None
    hop: Hop | None = None
    first: Hop | None = None
    plan_wall_time_s: float = 0.0
    error: str | None = None
    rest: RestPrediction | None = None


@dataclass(frozen=True, eq=False)
class TrialStart:
    """How the hop behind a calibration was made: the rover's state before it and the wheel
    pair and sign it braked. A model corrects itself by making that hop again: the same pair
    from a rover resting on another face would hop another way, or not at all."""

    state: np.ndarray
    pair: str
    sign: float


def run_hop(sim: HopSimulation, state: np.ndarray, pair: str, sign: float, beta: float, settings: Settings,
            follow: str) -> Hop:
    """One hop from ``state`` at ``beta``, the brake starting at t = 0."""
    brake = BrakeCommand(pair=pair, omega_f0_rad_s=sign * settings.omega_f0_rad_s, beta_rad_s2=beta,
                         t_c_s=settings.t_c_s, t_start_s=0.0)
    started = time.perf_counter()
    result = sim.run(state, brake, t0=0.0, follow=follow)
    return Hop(beta, result, time.perf_counter() - started)


def _calibration(hop: Hop) -> Calibration:
    """Eq. 30 from a hop's take-off, as the node calibrates from its trial hop's."""
    if hop.result.takeoff is None:
        raise PlanError(f"the hop at beta = {hop.beta_rad_s2:.4g} rad/s^2 did not take off: "
                        f"{hop.result.error or 'no take-off'}")
    t = hop.result.takeoff
    return calibrate(t.v_h_m_s, hop.beta_rad_s2, t.theta_h_rad, *t.position_m)


def trial(sim: HopSimulation, state: np.ndarray, pair: str, sign: float, settings: Settings) -> tuple[Calibration, Hop]:
    """The trial hop at ``beta_trial`` (followed to take-off) and its calibration."""
    hop = run_hop(sim, state, pair, sign, settings.beta_trial_rad_s2, settings, "takeoff")
    return _calibration(hop), hop


def check_method(method: str) -> None:
    """``method`` is one of ``planner.METHODS``; raises PlanError naming them."""
    if method not in planner.METHODS:
        raise PlanError(f"method = {method!r}: available methods are {', '.join(planner.METHODS)}")


def check_request(method: str, target_m: float) -> None:
    """A request the planner can take: ``method`` of ``planner.METHODS`` and a finite target
    distance > 0; raises PlanError with the reason, before any trial hop is spent on it."""
    check_method(method)
    if not (math.isfinite(target_m) and target_m > 0):
        raise PlanError(f"target_distance = {target_m!r} m: must be a finite number > 0")


def needs_trial(calibration: Calibration | None, x_m: float, y_m: float, settings: Settings) -> bool:
    """Whether a trial hop must calibrate first: no calibration yet, or the rover at (x, y) is
    farther than ``calibration_radius_m`` from where it was made."""
    return calibration is None or not calibration.valid_at(x_m, y_m, settings.calibration_radius_m)


def plan(method: str, target_m: float, calibration: Calibration, gravity: GravityModel, settings: Settings,
         heading_rad: float, position_xy) -> Plan:
    """Beta for ``target_m`` by ``method`` of ``planner.METHODS``: eqs. 31 and 30
    (``plan_hop``, with ``settings.g_m_s2``) or shooting (``plan_hop_shooting`` in ``gravity``,
    along ``heading_rad``, from ``position_xy`` at the calibration's take-off height). The
    ``model`` method needs a model of the hop: ``plan_model``."""
    if method == "model":
        raise PlanError("method = 'model' plans with a model of the hop: plan_model")
    if method == "shooting":
        return planner.plan_hop_shooting(target_m, calibration, gravity, settings.beta_max_rad_s2,
                                         settings.omega_f0_rad_s, settings.t_c_s, heading_rad,
                                         position_m=(position_xy[0], position_xy[1], calibration.z_m))
    return planner.plan_hop(target_m, calibration, settings.g_m_s2, settings.beta_max_rad_s2,
                            settings.omega_f0_rad_s, settings.t_c_s)


def model_predictor(sim: HopSimulation, state: np.ndarray, pair: str, sign: float, settings: Settings,
                    calibration: Calibration, hop_at=None, trial: TrialStart | None = None):
    """``predict(beta) -> planner.Prediction | None`` for ``plan_hop_model``: the model's hop
    (``sim`` from ``state``, followed to its first touchdown) at ``beta`` times the trial's
    correction, the measured trial's k over the model's own trial's (``calibration`` is the
    measured one; the model's trial is ``trial`` made again, by default from ``state`` with
    ``pair`` and ``sign``). ``hop_at(beta, follow)``, when given, runs (and may cache) the
    model's hops from ``state``."""
    def run(beta: float, follow: str) -> Hop:
        return hop_at(beta, follow) if hop_at is not None else run_hop(sim, state, pair, sign, beta, settings, follow)

    beta_trial = calibration.beta_trial_rad_s2
    model_trial = _calibration(run(beta_trial, "takeoff") if trial is None else
                               run_hop(sim, trial.state, trial.pair, trial.sign, beta_trial, settings, "takeoff"))
    ratio = calibration.k_m_s / model_trial.k_m_s

    def predict(beta: float) -> planner.Prediction | None:
        result = run(beta * ratio, "touchdown").result
        if result.takeoff is None or result.touchdown is None:
            return None
        return planner.Prediction(result.touchdown.distance_m, result.takeoff.v_h_m_s, result.takeoff.theta_h_rad,
                                  result.touchdown.time_s - result.takeoff.time_s)
    return predict


def plan_model(target_m: float, calibration: Calibration, predict, settings: Settings) -> Plan:
    """``plan_hop_model`` for ``target_m``, from eqs. 30-31's beta (or, where those refuse,
    half of ``beta_max``)."""
    try:
        guess = planner.plan_hop(target_m, calibration, settings.g_m_s2, math.inf, math.inf, 0.0).beta_rad_s2
    except PlanError:
        guess = 0.5 * settings.beta_max_rad_s2
    return planner.plan_hop_model(target_m, predict, guess, settings.beta_max_rad_s2, settings.omega_f0_rad_s,
                                  settings.t_c_s)


AIMS = ("touchdown", "rest")


@dataclass(frozen=True)
class RestUncertainty:
    """The rest ensemble: ``members`` perturbed models (module docstring), each factor drawn
    log-uniformly in 1/f .. f."""

    members: int = 12
    seed: int = 0
    friction_factor: float = 1.2
    damping_factor: float = 1.5
    v_eps_factor: float = 2.0

    def __post_init__(self) -> None:
        if not (isinstance(self.members, int) and self.members >= 2):
            raise PlanError(f"rest ensemble members = {self.members!r}: must be an integer >= 2")
        for name in ("friction_factor", "damping_factor", "v_eps_factor"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 1.0):
                raise PlanError(f"rest ensemble {name} = {value!r}: must be a finite number >= 1")


def member_simulations(sim: HopSimulation, uncertainty: RestUncertainty) -> list[HopSimulation]:
    """The ensemble's perturbed models of ``sim`` (module docstring)."""
    def factor(rng: np.random.Generator, f: float) -> float:
        return float(np.exp(rng.uniform(-math.log(f), math.log(f))))

    members = []
    for i in range(uncertainty.members):
        rng = np.random.default_rng([uncertainty.seed, i])
        c = sim.contact
        contact = dataclasses.replace(
            c, friction_mu=c.friction_mu * factor(rng, uncertainty.friction_factor),
            damping_n_s_m3=c.damping_n_s_m3 * factor(rng, uncertainty.damping_factor),
            v_eps_m_s=c.v_eps_m_s * factor(rng, uncertainty.v_eps_factor))
        members.append(HopSimulation(sim.model, contact, sim.terrain, sim.gravity, sim.integrator, sim.hop))
    return members


@dataclass(frozen=True)
class RestPrediction:
    """The ensemble's hops at ``beta_rad_s2``: per member that came to rest, its first-touchdown
    and rest distances (m) and rest point (x, y, z in the terrain frame); ``unsettled``: members
    that did not take off, touch down or come to rest within the hop's time limit."""

    beta_rad_s2: float
    touchdown_m: tuple[float, ...]
    rest_m: tuple[float, ...]
    rest_points: tuple[tuple[float, float, float], ...]
    unsettled: int

    @property
    def median_m(self) -> float:
        return float(np.median(self.rest_m))

    @property
    def band_m(self) -> tuple[float, float]:
        """The rest distance's band (``uncertainty.Band``: its 5 % and 95 % quantiles)."""
        band = Band.of(self.rest_m)
        return band.low, band.high

    @property
    def point(self) -> tuple[float, float, float]:
        """The median rest point, coordinate by coordinate."""
        return tuple(float(v) for v in np.median(np.asarray(self.rest_points), axis=0))


def member_k(member: HopSimulation, again: TrialStart, beta_trial: float, settings: Settings) -> float:
    """A rest-ensemble member's own k from the trial ``again`` at ``beta_trial``; NaN when its
    trial does not take off (that member is no model of this rover)."""
    try:
        return _calibration(run_hop(member, again.state, again.pair, again.sign, beta_trial, settings,
                                    "takeoff")).k_m_s
    except PlanError:
        return math.nan


def member_rest(member: HopSimulation, state: np.ndarray, pair: str, sign: float, beta: float,
                settings: Settings) -> tuple[float, float, tuple[float, float, float]] | None:
    """A rest-ensemble member's hop at ``beta`` followed to rest: (first-touchdown distance,
    rest distance, rest point), or None when it did not touch down or come to rest."""
    result = run_hop(member, state, pair, sign, beta, settings, "rest").result
    if result.touchdown is None or result.settled is None:
        return None
    return (result.touchdown.distance_m, result.settled.distance_m,
            tuple(float(v) for v in result.settled.position_m))


def rest_predictor(sim: HopSimulation, state: np.ndarray, pair: str, sign: float, settings: Settings,
                   calibration: Calibration, uncertainty: RestUncertainty = RestUncertainty(),
                   trial: TrialStart | None = None, pool=None, stopping=None):
    """``predict(beta) -> RestPrediction``: the ensemble of ``uncertainty`` around ``sim``, each
    member corrected by the trial (``calibration``, measured; each member makes ``trial`` again,
    by default from ``state`` with ``pair`` and ``sign``) and followed from ``state`` to rest.
    ``pool``: a ``control.pool.MemberPool`` of ``sim``'s configuration to run the members' hops
    on (the same results); None: one after the other, here. ``stopping()``: true raises
    ``Stopped`` before the next member's hop (on a pool: before the next round of them)."""
    beta_trial = calibration.beta_trial_rad_s2
    again = trial or TrialStart(state, pair, sign)
    if pool is None:
        members = member_simulations(sim, uncertainty)

        def each(job, jobs: list[tuple | None]) -> list:
            """``job(member i, *jobs[i])`` for every member (None where ``jobs[i]`` is None)."""
            out = []
            for member, args in zip(members, jobs):
                Stopped.check(stopping)
                out.append(None if args is None else job(member, *args))
            return out
    else:
        def each(job, jobs: list[tuple | None]) -> list:
            Stopped.check(stopping)
            return pool.map(uncertainty, job, jobs)
    ratios = [calibration.k_m_s / own for own in each(member_k, [(again, beta_trial, settings)] * uncertainty.members)]

    def predict(beta: float) -> RestPrediction:
        outcomes = each(member_rest, [None if math.isnan(ratio) else (state, pair, sign, beta * ratio, settings)
                                      for ratio in ratios])
        held = [o for o in outcomes if o is not None]
        touchdown, rest, points = [o[0] for o in held], [o[1] for o in held], [o[2] for o in held]
        unsettled = len(outcomes) - len(held)
        if len(rest) < (len(outcomes) + 1) // 2:
            raise PlanError(f"only {len(rest)} of {len(outcomes)} predicted hops at beta = {beta:.4g} rad/s^2 "
                            f"came to rest within hop.max_time_s")
        return RestPrediction(beta, tuple(touchdown), tuple(rest), tuple(points), unsettled)
    return predict


#: ``plan_rest``: at most this many ensembles, stopping once the median is this close to the target.
REST_ENSEMBLES = 3
REST_TOLERANCE = 0.05


def plan_rest(target_m: float, calibration: Calibration, predict_touchdown, predict_rest,
              settings: Settings) -> tuple[Plan, RestPrediction]:
    """The beta whose ensemble puts the median rest distance nearest ``target_m``, and the
    ensemble's prediction there. The first touchdown is aimed at the target, then at the
    target times aim / median rest of the last ensemble (the rest scales with the first
    touchdown), for at most ``REST_ENSEMBLES`` ensembles or until the median is within
    ``REST_TOLERANCE`` of the target. ``predict_touchdown``: ``model_predictor``;
    ``predict_rest``: ``rest_predictor``."""
    aim = target_m
    tried: list[tuple[Plan, RestPrediction]] = []
    for _ in range(REST_ENSEMBLES):
        plan = plan_model(aim, calibration, predict_touchdown, settings)
        prediction = predict_rest(plan.beta_rad_s2)
        tried.append((plan, prediction))
        if abs(prediction.median_m - target_m) <= REST_TOLERANCE * target_m or prediction.median_m <= 0.0:
            break
        aim *= target_m / prediction.median_m
    return min(tried, key=lambda t: abs(t[1].median_m - target_m))


def check_aim(aim: str, method: str) -> str:
    """The aim of a request (empty: ``"touchdown"``); ``"rest"`` needs the model planner."""
    aim = aim or "touchdown"
    if aim not in AIMS:
        raise PlanError(f"aim = {aim!r}: must be {' or '.join(AIMS)}")
    if aim == "rest" and method != "model":
        raise PlanError(f"aim = 'rest' needs method = 'model' (the rest is predicted by the model), not {method!r}")
    return aim


# --- the band of a prediction (/plan_hop's ensemble) -------------------------------------------

#: ``/plan_hop``'s ``ensemble``: 0 (no band) or from 2 to this many members.
MAX_BAND_MEMBERS = 64
#: The node's bands draw member i from ``default_rng([BAND_SEED, i])``.
BAND_SEED = 0


def check_ensemble(members: int, gravity: GravityModel | None = None) -> int:
    """A request's band size: 0 (no band) or 2 .. ``MAX_BAND_MEMBERS``, a band only in the
    model's uniform ``gravity`` (its members tilt it); raises PlanError, before any hop."""
    if members != 0 and not 2 <= members <= MAX_BAND_MEMBERS:
        raise PlanError(f"ensemble = {members!r}: must be 0 (no band) or 2 .. {MAX_BAND_MEMBERS} members")
    if members and gravity is not None and not isinstance(gravity, UniformGravity):
        raise PlanError(f"ensemble = {members}: the band tilts the model's gravity, which must be uniform "
                        "(model_config's gravity.model = uniform)")
    return int(members)


@dataclass(frozen=True)
class PredictionBand:
    """The hop at ``beta_rad_s2`` to its first touchdown as the model predicts it (``central``)
    and as each member does (``members``, in the order drawn); ``None``: that model's trial or
    hop gave no take-off or no touchdown."""

    beta_rad_s2: float
    central: planner.Prediction | None
    members: tuple[planner.Prediction | None, ...]

    @property
    def touched_down(self) -> list[planner.Prediction]:
        return [m for m in self.members if m is not None]

    def band(self, name: str) -> tuple[float, float]:
        """The band (``uncertainty.Band``: 5 % and 95 % quantiles) of ``name`` (a
        ``planner.Prediction`` field) over the members that touched down; NaN for fewer than two."""
        values = [getattr(m, name) for m in self.touched_down]
        if len(values) < 2:
            return math.nan, math.nan
        band = Band.of(values)
        return band.low, band.high


def prediction_band(sim: HopSimulation, state: np.ndarray, pair: str, sign: float, settings: Settings,
                    calibration: Calibration, beta: float, members: int, seed: int = BAND_SEED,
                    trial: TrialStart | None = None, predict=None,
                    uncertainty: Uncertainty = UNCERTAINTY, stopping=None) -> PredictionBand:
    """The hop at ``beta`` from ``state`` by ``sim`` and by ``members`` perturbed models of it,
    each corrected by the trial as ``model_predictor`` corrects ``sim`` (each makes ``trial``
    again, by default from ``state``, and brakes at beta times the measured k over its own).
    Member i is ``sim`` perturbed by draw i of ``seed`` (``hop_sim.sim.uncertainty``: Young's
    modulus, damping, v_eps, rtol and the ground's tilt; no start moves, ``state`` is measured).
    ``predict``: ``sim``'s ``model_predictor`` when there is one already (it is the central
    prediction). PlanError for fewer than two members or a gravity field that is not uniform;
    ``Stopped`` when ``stopping()`` turns true before a member's hops."""
    if not (isinstance(members, int) and members >= 2):
        raise PlanError(f"ensemble = {members!r}: a band needs at least 2 members")
    try:
        models = [perturbed(sim, draws(seed, i), uncertainty) for i in range(members)]
    except ConfigError as exc:
        raise PlanError(f"ensemble: the band tilts the model's gravity, which must be uniform ({exc})") from None

    def corrected(model: HopSimulation, known=None) -> planner.Prediction | None:
        Stopped.check(stopping)
        try:
            return (known or model_predictor(model, state, pair, sign, settings, calibration, trial=trial))(beta)
        except PlanError:     # its trial did not take off: no model of this rover
            return None
    return PredictionBand(beta, corrected(sim, predict), tuple(corrected(m) for m in models))


def direction(heading_rad: float, state: np.ndarray) -> tuple[str, float, float]:
    """(wheel pair, sign of omega_f0, planned heading) for ``heading_rad`` from ``state``."""
    return choose_direction_for(heading_rad, state[6:10])


def play(sim: HopSimulation, state: np.ndarray, heading_rad: float, targets_m, methods, settings: Settings,
         flat: Calibration | None = None, uncertainty: RestUncertainty = RestUncertainty(),
         flat_error: str | None = None) -> tuple[Hop | None, list[Outcome]]:
    """Every method of ``methods`` to every target, all from ``state``; returns the trial hop
    (None if no method needs it) and one ``Outcome`` per target and method, in that order.
    ``flat``: the flat-ground calibration, needed by ``"flat"`` (``flat_error``: why there is
    none); ``uncertainty``: the rest ensemble of ``"model_rest"``. Hops at the same beta are
    simulated once (the flat-ground baseline on flat ground is the paper's hop)."""
    pair, sign, heading = direction(heading_rad, state)
    start_xy = (float(state[0]), float(state[1]))
    hops: dict[tuple[float, str], Hop] = {}

    def hop_at(beta: float, follow: str = settings.follow) -> Hop:
        if (beta, follow) not in hops:
            hops[beta, follow] = run_hop(sim, state, pair, sign, beta, settings, follow)
        return hops[beta, follow]

    cal: Calibration | None = None
    trial_hop: Hop | None = None
    trial_error: str | None = None
    if set(methods) - {"flat"}:
        try:
            cal, trial_hop = trial(sim, state, pair, sign, settings)
        except PlanError as exc:
            trial_error = f"trial hop: {exc}"
    outcomes = []
    for target in targets_m:
        for method in methods:
            if method != "flat" and cal is None:
                outcomes.append(Outcome(method, target, error=trial_error))
                continue
            used = flat if method == "flat" else cal
            started = time.perf_counter()
            try:
                if used is None:
                    raise PlanError(flat_error or "no flat-ground calibration given")
                predicted_rest = None
                if method in ("model", "model_rest"):
                    touchdown = model_predictor(sim, state, pair, sign, settings, used, hop_at)
                    if method == "model":
                        chosen = plan_model(target, used, touchdown, settings)
                    else:
                        rest_of = rest_predictor(sim, state, pair, sign, settings, used, uncertainty)
                        chosen, predicted_rest = plan_rest(target, used, touchdown, rest_of, settings)
                else:
                    chosen = plan("shooting" if method == "shooting" else "paper", target, used, sim.gravity,
                                  settings, heading, start_xy)
                planned = time.perf_counter() - started
                if method != "repeated":
                    outcomes.append(Outcome(method, target, used, chosen, hop_at(chosen.beta_rad_s2),
                                            plan_wall_time_s=planned, rest=predicted_rest))
                    continue
                first = hop_at(chosen.beta_rad_s2)
                refined = _calibration(first)
                again = time.perf_counter()
                second = plan("paper", target, refined, sim.gravity, settings, heading, start_xy)
                outcomes.append(Outcome(method, target, refined, second, hop_at(second.beta_rad_s2), first,
                                        plan_wall_time_s=planned + time.perf_counter() - again))
            except PlanError as exc:
                outcomes.append(Outcome(method, target, used, error=str(exc)))
    return trial_hop, outcomes


# --- traverse to a goal (/hop_to; the study's analysis: traverse) ------------------------------

@dataclass(frozen=True)
class Landed:
    """What a commanded hop tells a traverse: its take-off (v_h, theta_h, the centre of mass's
    position) and the state the rover rests in after it (``None``: it did not come to rest;
    ``reason`` says why)."""

    v_h_m_s: float
    theta_h_rad: float
    takeoff_m: tuple[float, float, float]
    rest_state: np.ndarray | None
    reason: str = ""


@dataclass(frozen=True)
class Leg:
    """One hop of a traverse: a trial (at ``beta_trial``, ``aimed_m`` NaN) or a planned hop,
    and where the rover rests after it."""

    trial: bool
    beta_rad_s2: float
    aimed_m: float
    rest_xy: tuple[float, float]
    distance_to_goal_m: float


@dataclass(frozen=True)
class Traverse:
    """How a traverse ended: at the goal (``success``) or why not, its hops, where the rover
    rests, and the calibration it ended with (``calibrated_from``: how its hop was made), for
    the next traverse to start with."""

    success: bool
    reason: str
    legs: tuple[Leg, ...]
    final_xy: tuple[float, float]
    final_distance_m: float
    calibration: Calibration | None = None
    calibrated_from: TrialStart | None = None

    @property
    def trial_hops(self) -> int:
        return sum(leg.trial for leg in self.legs)


def check_goal(x_m: float, y_m: float, tolerance_m: float, max_hops: int, from_xy, settings: Settings) -> None:
    """A goal a traverse can take: a finite point within ``hop_to_range_m`` of ``from_xy``, a
    finite tolerance > 0 and a budget of at least one hop; raises PlanError with the reason."""
    if not (math.isfinite(x_m) and math.isfinite(y_m)):
        raise PlanError(f"goal ({x_m!r}, {y_m!r}) m: must be finite numbers")
    if not (math.isfinite(tolerance_m) and tolerance_m > 0.0):
        raise PlanError(f"tolerance = {tolerance_m!r} m: must be a finite number > 0")
    if not (isinstance(max_hops, int) and max_hops >= 1):
        raise PlanError(f"max_hops = {max_hops!r}: must be an integer >= 1")
    far = math.hypot(x_m - from_xy[0], y_m - from_xy[1])
    if far > settings.hop_to_range_m:
        raise PlanError(f"goal {far:.4g} m away is beyond range (hop_to_range_m = {settings.hop_to_range_m:g} m)")


def traverse(model: HopSimulation, gravity: GravityModel, state: np.ndarray, hop, goal_xy, tolerance_m: float,
             max_hops: int, method: str, aim: str, settings: Settings,
             uncertainty: RestUncertainty = RestUncertainty(), on_leg=None, stopping=None,
             calibration: Calibration | None = None, calibrated_from: TrialStart | None = None, pool=None) -> Traverse:
    """Hop from ``state`` (the rover at rest) towards ``goal_xy`` until it rests within
    ``tolerance_m`` of it or ``max_hops`` hops (trials included) are spent.

    Each leg aims at the goal's distance along its direction (the body direction nearest it,
    ``direction``). Without a calibration valid where the rover rests (``needs_trial``) the leg
    is a trial hop at ``beta_trial``; otherwise beta comes from ``method`` and ``aim``
    (``plan``, ``plan_model`` or ``plan_rest``, the ``/plan_hop`` code). Every hop re-calibrates:
    k = v_h / beta and theta_h from its own take-off (eq. 30 at its beta), valid around where
    it took off, and the model planners correct their model by that hop, made from where it
    started. ``hop(state, pair, sign, beta) -> Landed`` commands a hop from the rover's
    ``state`` (``simulated_hop`` in a study; the simulator's action in the node, where the
    simulator holds the state); ``model`` and ``gravity`` are the planners'. ``on_leg(leg)``:
    called after each hop; ``stopping()``: true ends the traverse unfinished, between hops and
    the rest ensemble's hops; ``pool``: where that ensemble runs. A plan refused on a real hop's
    calibration makes the next leg a trial hop; on a trial's, it ends the traverse.
    ``calibration`` (made by a hop from ``calibrated_from``): one to start with, where valid."""
    check_method(method)
    aim = check_aim(aim, method)
    goal = (float(goal_xy[0]), float(goal_xy[1]))
    check_goal(goal[0], goal[1], tolerance_m, max_hops, state[0:2], settings)
    legs: list[Leg] = []

    def ended(success: bool, reason: str) -> Traverse:
        x, y = float(state[0]), float(state[1])
        return Traverse(success, reason, tuple(legs), (x, y), math.hypot(goal[0] - x, goal[1] - y),
                        calibration, calibrated_from)

    while True:
        x, y = float(state[0]), float(state[1])
        distance = math.hypot(goal[0] - x, goal[1] - y)
        if distance <= tolerance_m:
            return ended(True, "")
        if len(legs) >= max_hops:
            return ended(False, f"the budget of {max_hops} hops is spent {distance:.3g} m from the goal")
        if stopping is not None and stopping():
            return ended(False, "stopped")
        pair, sign, heading = direction(math.atan2(goal[1] - y, goal[0] - x), state)
        trial = needs_trial(calibration, x, y, settings)
        aimed = math.nan if trial else distance
        try:
            beta = settings.beta_trial_rad_s2 if trial else _leg_beta(
                model, gravity, state, pair, sign, heading, distance, method, aim, settings, calibration,
                calibrated_from, uncertainty, pool, stopping)
        except Stopped:
            return ended(False, "stopped")
        except PlanError as exc:
            if calibration.beta_trial_rad_s2 != settings.beta_trial_rad_s2:
                # The calibration is a real hop's, which can be far from eq. 30's line (a hop
                # that barely left a rock gives a k 30-100 times low): a trial hop calibrates anew.
                calibration = None
                continue
            return ended(False, f"hop {len(legs) + 1}: {exc}")
        if stopping is not None and stopping():
            return ended(False, "stopped")
        landed = hop(state, pair, sign, beta)
        start = state
        if landed.rest_state is None:
            return ended(False, f"hop {len(legs) + 1} failed: {landed.reason or 'it did not come to rest'}")
        state = np.asarray(landed.rest_state, dtype=float)
        try:
            calibration = calibrate(landed.v_h_m_s, beta, landed.theta_h_rad, *landed.takeoff_m)
            calibrated_from = TrialStart(start, pair, sign)
        except PlanError as exc:
            legs.append(Leg(trial, beta, aimed, (float(state[0]), float(state[1])), math.nan))
            return ended(False, f"hop {len(legs)}: {exc}")
        rest_xy = (float(state[0]), float(state[1]))
        legs.append(Leg(trial, beta, aimed, rest_xy, math.hypot(goal[0] - rest_xy[0], goal[1] - rest_xy[1])))
        if on_leg is not None:
            on_leg(legs[-1])


def _leg_beta(model: HopSimulation, gravity: GravityModel, state: np.ndarray, pair: str, sign: float,
              heading: float, distance: float, method: str, aim: str, settings: Settings, calibration: Calibration,
              calibrated_from: TrialStart | None, uncertainty: RestUncertainty, pool, stopping) -> float:
    """A traverse leg's beta for ``distance`` along ``heading`` by ``method`` and ``aim``."""
    if method != "model":
        return plan(method, distance, calibration, gravity, settings, heading,
                    (float(state[0]), float(state[1]))).beta_rad_s2
    touchdown = model_predictor(model, state, pair, sign, settings, calibration, trial=calibrated_from)
    if aim != "rest":
        return plan_model(distance, calibration, touchdown, settings).beta_rad_s2
    rest_of = rest_predictor(model, state, pair, sign, settings, calibration, uncertainty, trial=calibrated_from,
                             pool=pool, stopping=stopping)
    return plan_rest(distance, calibration, touchdown, rest_of, settings)[0].beta_rad_s2


def simulated_hop(sim: HopSimulation, settings: Settings):
    """``hop`` for ``traverse`` on a simulation: the hop from ``state``, followed to rest."""
    def hop(state: np.ndarray, pair: str, sign: float, beta: float) -> Landed:
        result = run_hop(sim, state, pair, sign, beta, settings, "rest").result
        if result.takeoff is None:
            return Landed(0.0, 0.0, (0.0, 0.0, 0.0), None, f"no take-off ({result.error or 'the rover stayed'})")
        t = result.takeoff
        if result.settled is None:
            return Landed(t.v_h_m_s, t.theta_h_rad, tuple(t.position_m), None,
                          result.error or "not at rest within hop.max_time_s")
        return Landed(t.v_h_m_s, t.theta_h_rad, tuple(t.position_m), result.final_state)
    return hop
