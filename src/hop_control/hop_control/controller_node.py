"""The controller node: serves /plan_hop with the trial-hop strategy of ``hop_sim.control.strategy``.

On a request it checks the target (``strategy.check_request``), and if it holds no calibration
valid where the rover is (``strategy.needs_trial``: none yet, or the rover has moved farther
than ``calibration_radius_m`` from where it was made) it commands a trial hop at
``beta_trial_rad_s2`` through the simulator's ``/simulator/execute_hop`` action, which follows
it to rest, and calibrates k = v_h / beta_trial from its take-off (eq. 30,
``planner.calibrate``). Then ``strategy.plan`` gives beta by the request's ``method`` (empty:
the ``method`` parameter): ``"paper"``, eq. 31 with the trial's theta_h and ``g_m_s2``,
beta = v_h / k; or ``"shooting"``, the beta whose ballistic flight, integrated in the gravity
field and frame the ``gravity.*`` parameters describe, lands at the target; it flies from where
the rover rests, at the trial's take-off height, along the planned heading
(``planner.choose_direction_for`` the rover's attitude, on whichever face it rests); or ``"model"``,
the beta whose hop, simulated whole from the rover's state (``GetEntityState``) with the model
that ``model_config`` names (a parameter file of the simulator's keys; empty: the defaults, the
simulator's own), first touches down at the target, corrected by the trial
(``strategy.model_predictor``, ``strategy.plan_model``). The request's ``aim`` is the first
touchdown (empty: the same) or, with ``"model"``, the rest point: then the beta is the one whose
ensemble of perturbed models (``strategy.RestUncertainty``) puts its median rest distance at the
target (``strategy.rest_predictor``, ``strategy.plan_rest``), and the response gives that median
rest point with the ensemble's 5-95 % band of the distance. With ``execute`` it commands the
real hop and reports its first-touchdown distance and, when it came to rest, its rest distance.
The request's ``ensemble`` (0: none) asks for a band on the prediction, for any method and aim:
``strategy.prediction_band`` runs the model and that many perturbed models of it (2 .. 64;
``hop_sim.sim.uncertainty``: Young's modulus, damping, v_eps, rtol, the ground's tilt; seed
``strategy.BAND_SEED``), each corrected by the trial and followed from the rover's state at the
planned beta to its first touchdown; the response gives the model's distance and the members'
5-95 % quantiles of distance, v_h and theta_h.
A request it
cannot meet comes back with success = false and the reason, and the node keeps serving. The
studies play the same functions on the simulation directly (``strategy.play``).

``/hop_to`` (action ``hop_msgs/action/HopTo``) takes a goal point and a tolerance and runs
``strategy.traverse`` with the hops commanded through the simulator: a trial hop where no
calibration holds, then hops planned by the goal's ``method`` and ``aim`` (empty: the ``method``
parameter; the rest point for ``"model"``), each re-calibrating k and theta_h from its own
take-off, until the rover rests within the tolerance or the budget (``max_hops``, else
``hop_to_max_hops``) is spent. Feedback after each hop; a cancel ends it after the hop in flight
or, while a rest-aimed leg is planned, before the rest ensemble's next member hop; a goal it
cannot take (not finite, farther than ``hop_to_range_m``, a tolerance <= 0, an unknown method or
aim) ends at once, aborted with the reason. It shares the node's calibration with
``/plan_hop``, and one request of either kind is served at a time.

Parameters: ``hop_sim.control.settings.CONTROLLER_DEFAULTS`` (``beta_trial_rad_s2`` 20,
``beta_max_rad_s2`` 1000, ``omega_f0_rad_s`` 5000 rpm, ``t_c_s`` 0.05, ``g_m_s2`` 1e-4,
``calibration_radius_m`` 1.0, ``hop_timeout_s`` (wall time allowed per commanded hop) 120,
``method`` "paper", ``hop_to_max_hops`` 10, ``hop_to_range_m`` 50), ``rest_workers`` (the
processes the rest ensemble's hops run on, ``control.pool.MemberPool``, started by the first
rest-aimed plan: 0, the default, one per core; 1, none: the node runs them itself), and the
gravity model for
``"shooting"``, named and validated as the simulator's configuration keys (``hop_sim.config``):
``gravity.model`` ("uniform": ``g_m_s2`` along -z; or "point_mass"), ``gravity.body`` ("none",
or a preset of ``hop_sim.model.gravity.BODIES``), ``gravity.gm_m3_s2``, ``gravity.radius_m``,
``gravity.spin_period_s`` and ``gravity.latitude_deg`` (90). Give the controller the
simulator's gravity for the shooting planner to aim in the simulated field, and the simulator's
parameter file as ``model_config`` for the model planner to predict the simulated hop.
"""

from __future__ import annotations

import math
import sys
import threading
import time

from hop_msgs.action import ExecuteHop, HopTo
from hop_msgs.msg import BrakeCommand
from hop_msgs.srv import PlanHop
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.action import ActionClient, ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from simulation_interfaces.msg import Result
from simulation_interfaces.srv import GetEntityState

from hop_sim import config, scenario
from hop_sim.errors import ConfigError
from hop_sim.control import strategy
from hop_sim.control.planner import Calibration, PlanError, calibrate, choose_direction_for
from hop_sim.control.pool import MemberPool, default_workers
from hop_sim.control.settings import CONTROLLER_DEFAULTS, Settings
from hop_sim.ros import standard
from hop_sim.ros.names import EXECUTE_HOP, GET_ENTITY_STATE, HOP_TO, PLAN_HOP
from hop_sim.ros.node import reject_unknown_parameters, run_node

#: The response's prediction band (request ``ensemble``): NaN unless asked and computed.
BAND_FIELDS = ("predicted_distance", "predicted_distance_low", "predicted_distance_high", "predicted_v_h_low",
               "predicted_v_h_high", "predicted_theta_h_low", "predicted_theta_h_high")
#: How long a plan waits for the simulator's GetEntityState, and how often it asks again meanwhile.
ENTITY_TIMEOUT_S = 10.0
ENTITY_RETRY_S = 1.0
GRAVITY_KEYS = ("gravity.model", "gravity.body", "gravity.gm_m3_s2", "gravity.radius_m",
                "gravity.spin_period_s", "gravity.latitude_deg")


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("controller")
        self.settings = Settings(**{key: self.declare_parameter(key, default).value
                                    for key, default in CONTROLLER_DEFAULTS.items()})
        # Typed as the simulator types them (an integer GM is a number), then validated by the
        # same code, so a bad value is the simulator's one-line message naming the key.
        dynamic = ParameterDescriptor(dynamic_typing=True)
        gravity = {key: self.declare_parameter(key, config.DEFAULTS[key], dynamic).value for key in GRAVITY_KEYS}
        self.gravity = scenario.gravity_from_config(
            config.merge({**gravity, "gravity.g_m_s2": self.settings.g_m_s2}))
        model_config = self.declare_parameter("model_config", "").value
        # The model planner's simulation, built (and its configuration checked) now.
        try:
            self.model = scenario.build(config.load(model_config or None))
        except ConfigError as exc:
            raise ConfigError("model_config", model_config, str(exc)) from None
        workers = self.declare_parameter("rest_workers", 0).value
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
            raise ConfigError("rest_workers", workers, "must be an integer >= 0 (0: one worker per core, "
                              "1: the rest ensemble in this process)")
        reject_unknown_parameters(self)
        # The rest ensemble's hops run on worker processes, started by the first rest-aimed plan
        # (a controller that makes none carries none) and held for the node's life.
        workers = workers or default_workers()
        self._rest_pool = MemberPool(self.model.config, workers) if workers > 1 else None
        # Set by run_node at SIGINT / SIGTERM: a request waiting on the simulator answers then.
        self.stopping = threading.Event()
        group = ReentrantCallbackGroup()
        self.calibration: Calibration | None = None
        self._trial: strategy.TrialStart | None = None   # the hop the model planner's correction repeats
        self._serve_lock = threading.Lock()
        # The rover's pose comes from the simulation standard's GetEntityState: the state at the
        # instant asked, not the last sample a subscription happened to have.
        self.entity_client = self.create_client(GetEntityState, GET_ENTITY_STATE, callback_group=group)
        self.hop_client = ActionClient(self, ExecuteHop, EXECUTE_HOP, callback_group=group)
        self.create_service(PlanHop, PLAN_HOP, self._plan, callback_group=group)
        self._hop_to_server = ActionServer(self, HopTo, HOP_TO, self._hop_to, callback_group=group,
                                           cancel_callback=lambda _goal: CancelResponse.ACCEPT)
        self.get_logger().info(f"controller ready: serving {PLAN_HOP} and {HOP_TO}")

    def busy(self) -> bool:
        """Whether a /plan_hop or /hop_to request is being served (``run_node`` lets it answer)."""
        return self._serve_lock.locked()

    def destroy_node(self) -> None:
        pool = getattr(self, "_rest_pool", None)   # None too when the constructor refused its parameters
        if pool is not None:
            pool.close()
        super().destroy_node()

    def _pose(self) -> tuple[float, float, tuple[float, float, float, float]]:
        """The rover's (x, y) and attitude quaternion (x, y, z, w), from the simulator."""
        pose = self._entity().pose
        q = pose.orientation
        return pose.position.x, pose.position.y, (q.x, q.y, q.z, q.w)

    def _state(self):
        """The rover's state vector (``sim.dynamics``) in the model's frame, from the simulator."""
        try:
            return standard.state_vector(self._entity(), self.model.simulation.gravity.spin_rad_s)
        except standard.Refused as exc:
            raise PlanError(f"{GET_ENTITY_STATE} gave a state the model cannot take: {exc}") from None

    def _entity(self):
        """The rover's EntityState, from the simulator's GetEntityState."""
        if not self.entity_client.wait_for_service(timeout_sec=10.0):
            raise PlanError(f"the simulator's {GET_ENTITY_STATE} service is not available")
        # The request is asked again every ENTITY_RETRY_S, and the first answer to any of them is
        # taken: a simulator started again under the same name can still be matched as the one
        # that died (its discovery lease has not run out), and a request sent before the new
        # one is matched is lost. Asking for the state is free of side effects.
        done = threading.Event()
        futures = []
        deadline = time.monotonic() + ENTITY_TIMEOUT_S
        try:
            while True:
                futures.append(self.entity_client.call_async(GetEntityState.Request(entity="rover")))
                futures[-1].add_done_callback(lambda _f: done.set())
                left = deadline - time.monotonic()
                if self._wait(done, min(ENTITY_RETRY_S, max(left, 0.0))):
                    break
                if left <= ENTITY_RETRY_S:
                    raise PlanError(f"no answer from {GET_ENTITY_STATE} within {ENTITY_TIMEOUT_S:g} s")
                self.get_logger().warning(f"no answer from {GET_ENTITY_STATE} yet; asking again")
        finally:
            for future in futures:
                if not future.done():
                    self.entity_client.remove_pending_request(future)
        reply = next(future for future in futures if future.done()).result()
        if reply.result.result != Result.RESULT_OK:
            raise PlanError(f"{GET_ENTITY_STATE}: {reply.result.error_message}")
        return reply.state

    def _wait(self, done: threading.Event, timeout_s: float) -> bool:
        """Wait for ``done`` up to ``timeout_s``; raises PlanError when the controller is
        stopping meanwhile."""
        deadline = time.monotonic() + timeout_s
        while not done.wait(timeout=min(0.1, max(deadline - time.monotonic(), 0.0))):
            if self.stopping.is_set():
                raise PlanError("the controller is shutting down")
            if time.monotonic() >= deadline:
                return False
        return True

    def _hop(self, pair: str, sign: float, beta: float) -> ExecuteHop.Result:
        """Command one hop and wait (in this service thread) for its result."""
        if not self.hop_client.wait_for_server(timeout_sec=10.0):
            raise PlanError(f"the simulator's {EXECUTE_HOP} action is not available")
        goal = ExecuteHop.Goal(command=BrakeCommand(wheel_pair=pair, omega_f0=sign * self.settings.omega_f0_rad_s,
                                                    beta=beta, t_c=self.settings.t_c_s))
        done = threading.Event()
        holder: dict = {}

        def on_result(future):
            holder["result"] = future.result()
            done.set()

        def on_goal(future):
            handle = future.result()
            if not handle.accepted:
                holder["rejected"] = True
                done.set()
                return
            handle.get_result_async().add_done_callback(on_result)

        self.hop_client.send_goal_async(goal).add_done_callback(on_goal)
        if not self._wait(done, self.settings.hop_timeout_s):
            raise PlanError(f"the hop did not finish within hop_timeout_s = {self.settings.hop_timeout_s:g} s")
        if holder.get("rejected"):
            raise PlanError("the simulator rejected the hop (another hop is running)")
        result = holder["result"].result
        if result.takeoff.v_h <= 0.0:
            raise PlanError(f"the hop did not take off: {result.message or 'no take-off'}")
        return result

    def _plan(self, request: PlanHop.Request, response: PlanHop.Response) -> PlanHop.Response:
        response.achieved_distance = response.achieved_rest_distance = math.nan
        response.predicted_rest_distance = math.nan
        response.predicted_rest_distance_low = response.predicted_rest_distance_high = math.nan
        response.predicted_rest.x = response.predicted_rest.y = response.predicted_rest.z = math.nan
        for name in BAND_FIELDS:
            setattr(response, name, math.nan)
        if not self._serve_lock.acquire(blocking=False):
            response.success, response.reason = False, f"busy with another {PLAN_HOP} request"
            return response
        try:
            method = request.method or self.settings.method
            self.get_logger().info(f"{PLAN_HOP}: {request.target_distance!r} m by {method}"
                                   f"{', executing' if request.execute else ''}"
                                   f"{f', band of {request.ensemble}' if request.ensemble else ''}")
            strategy.check_request(method, request.target_distance)
            aim = strategy.check_aim(request.aim, method)
            members = strategy.check_ensemble(request.ensemble, self.model.simulation.gravity)
            x, y, quaternion = self._pose()
            pair, sign, heading = choose_direction_for(request.heading, quaternion)
            if strategy.needs_trial(self.calibration, x, y, self.settings):
                self._trial = strategy.TrialStart(self._state(), pair, sign)
                trial = self._hop(pair, sign, self.settings.beta_trial_rad_s2)
                t = trial.takeoff
                self.calibration = calibrate(t.v_h, self.settings.beta_trial_rad_s2, t.theta_h,
                                             t.position.x, t.position.y, t.position.z)
                response.trial_hop_performed = True
                # The real hop starts where the trial came to rest, on whichever face it rests:
                # the pair that hops along the heading is chosen again there.
                x, y, quaternion = self._pose()
                pair, sign, heading = choose_direction_for(request.heading, quaternion)
            state = self._state() if method == "model" or members else None
            predict = None
            if method == "model":
                predict = strategy.model_predictor(self.model.simulation, state, pair, sign, self.settings,
                                                   self.calibration, trial=self._trial)
                if aim == "rest":
                    uncertainty = strategy.RestUncertainty()
                    self.get_logger().info(f"{PLAN_HOP}: predicting the rest by {uncertainty.members} perturbed models")
                    rest_of = strategy.rest_predictor(self.model.simulation, state, pair, sign, self.settings,
                                                      self.calibration, uncertainty, trial=self._trial,
                                                      pool=self._rest_pool, stopping=self.stopping.is_set)
                    plan, rest = strategy.plan_rest(request.target_distance, self.calibration, predict, rest_of,
                                                    self.settings)
                    response.predicted_rest_distance = rest.median_m
                    response.predicted_rest_distance_low, response.predicted_rest_distance_high = rest.band_m
                    response.predicted_rest.x, response.predicted_rest.y, response.predicted_rest.z = rest.point
                else:
                    plan = strategy.plan_model(request.target_distance, self.calibration, predict, self.settings)
            else:
                plan = strategy.plan(method, request.target_distance, self.calibration, self.gravity, self.settings,
                                     heading, (x, y))
            response.beta, response.k = plan.beta_rad_s2, self.calibration.k_m_s
            response.predicted_v_h, response.predicted_theta_h = plan.v_h_m_s, plan.theta_h_rad
            response.predicted_flight_time, response.planned_heading = plan.flight_time_s, heading
            if members:
                self._band(response, strategy.prediction_band(
                    self.model.simulation, state, pair, sign, self.settings, self.calibration, plan.beta_rad_s2,
                    members, trial=self._trial, predict=predict, stopping=self.stopping.is_set))
            if request.execute:
                real = self._hop(pair, sign, plan.beta_rad_s2)
                response.achieved_distance = real.touchdown.distance
                if real.success:
                    response.achieved_rest_distance = real.settled.distance
            response.success = True
        except strategy.Stopped:
            response.success, response.reason = False, "the controller is shutting down"
        except PlanError as exc:
            response.success, response.reason = False, str(exc)
        finally:
            self._serve_lock.release()
        return response

    @staticmethod
    def _band(response: PlanHop.Response, band: strategy.PredictionBand) -> None:
        """The band's central distance and its 5-95 % quantiles into ``response``."""
        if band.central is not None:
            response.predicted_distance = band.central.distance_m
        response.predicted_distance_low, response.predicted_distance_high = band.band("distance_m")
        response.predicted_v_h_low, response.predicted_v_h_high = band.band("v_h_m_s")
        response.predicted_theta_h_low, response.predicted_theta_h_high = band.band("theta_h_rad")

    def _landed(self, pair: str, sign: float, beta: float) -> strategy.Landed:
        """A hop commanded through the simulator, as ``strategy.traverse`` takes it."""
        try:
            result = self._hop(pair, sign, beta)
        except PlanError as exc:
            if self.stopping.is_set():
                raise
            return strategy.Landed(0.0, 0.0, (0.0, 0.0, 0.0), None, str(exc))
        t = result.takeoff
        rest = self._state() if result.success else None
        return strategy.Landed(t.v_h, t.theta_h, (t.position.x, t.position.y, t.position.z), rest,
                               result.message or ("" if result.success else "it did not come to rest"))

    def _hop_to(self, goal_handle) -> HopTo.Result:
        """/hop_to: ``strategy.traverse`` with the hops commanded through the simulator; feedback
        after each hop; cancel ends it after the hop in flight (or the rest ensemble's member hop)."""
        goal = goal_handle.request
        result = HopTo.Result(final_distance=math.nan)
        result.final_position.x = result.final_position.y = result.final_position.z = math.nan
        if not self._serve_lock.acquire(blocking=False):
            result.reason = f"busy with another {PLAN_HOP} or {HOP_TO} request"
            goal_handle.abort()
            return result
        try:
            method = goal.method or self.settings.method
            aim = goal.aim or ("rest" if method == "model" else "touchdown")
            budget = int(goal.max_hops) or self.settings.hop_to_max_hops
            self.get_logger().info(f"{HOP_TO}: ({goal.x!r}, {goal.y!r}) m within {goal.tolerance!r} m by {method}, "
                                   f"aim {aim}, at most {budget} hops")
            state = self._state()

            def on_leg(leg: strategy.Leg) -> None:
                feedback = HopTo.Feedback(hop=len(legs) + 1, trial=leg.trial, beta=leg.beta_rad_s2,
                                          aimed_distance=leg.aimed_m, distance_to_goal=leg.distance_to_goal_m)
                feedback.position.x, feedback.position.y = leg.rest_xy
                legs.append(leg)
                goal_handle.publish_feedback(feedback)

            legs: list[strategy.Leg] = []
            ended = strategy.traverse(
                self.model.simulation, self.gravity, state, lambda _state, pair, sign, beta: self._landed(pair, sign, beta),
                (goal.x, goal.y), goal.tolerance, budget, method, aim, self.settings, on_leg=on_leg,
                stopping=lambda: self.stopping.is_set() or goal_handle.is_cancel_requested,
                calibration=self.calibration, calibrated_from=self._trial, pool=self._rest_pool)
            self.calibration, self._trial = ended.calibration, ended.calibrated_from
            rest = self._entity().pose.position
            result.success, result.reason = ended.success, ended.reason
            result.hops, result.trial_hops = len(ended.legs), ended.trial_hops
            result.final_distance = math.hypot(goal.x - rest.x, goal.y - rest.y)
            result.final_position.x, result.final_position.y, result.final_position.z = rest.x, rest.y, rest.z
        except PlanError as exc:
            result.success, result.reason = False, str(exc)
        finally:
            self._serve_lock.release()
        if goal_handle.is_cancel_requested and not result.success:
            goal_handle.canceled()
        elif result.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result


def main(args: list[str] | None = None) -> int:
    return run_node(ControllerNode, "controller", args)


if __name__ == "__main__":
    sys.exit(main())
