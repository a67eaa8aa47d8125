"""The controller node: serves /plan_hop with the paper's trial-hop strategy (SPEC §6).

On a request it checks the target, and if it holds no calibration valid where the rover is
(none yet, or the rover has moved farther than ``calibration_radius_m`` from where it was
made) it commands a trial hop at ``beta_trial_rad_s2`` through the simulator's
``/simulator/execute_hop`` action, waits for its take-off, and calibrates k = v_h / beta_trial
(eq. 30). Then the request's ``method`` (empty: the ``method`` parameter) gives beta:
``"paper"``, eq. 31 with the trial's theta_h and ``g_m_s2``, beta = v_h / k; or
``"shooting"``, the beta whose ballistic flight, integrated in the gravity field and frame the
``gravity.*`` parameters describe, lands at the target (``planner.plan_hop_shooting``; it flies
from where the rover rests, at the trial's take-off height, along the planned heading). With
``execute`` it commands the real hop and reports the first-touchdown distance. A request it
cannot meet comes back with success = false and the reason, and the node keeps serving.

Parameters: ``beta_trial_rad_s2`` (20), ``beta_max_rad_s2`` (1000), ``omega_f0_rad_s``
(5000 rpm), ``t_c_s`` (0.05), ``g_m_s2`` (1e-4), ``calibration_radius_m`` (1.0),
``hop_timeout_s`` (wall time allowed per commanded hop, 120), ``method`` ("paper"), and the
gravity model for ``"shooting"``, named and validated as the simulator's configuration keys
(``hop_sim.config``): ``gravity.model`` ("uniform": ``g_m_s2`` along -z; or "point_mass"),
``gravity.body`` ("none", or a preset of ``hop_sim.model.gravity.BODIES``), ``gravity.gm_m3_s2``,
``gravity.radius_m``, ``gravity.spin_period_s`` and ``gravity.latitude_deg`` (90). Give the
controller the simulator's gravity for the shooting planner to aim in the simulated field.
"""

from __future__ import annotations

import math
import sys
import threading

from rclpy.action import ActionClient
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import ParameterDescriptor

from hop_msgs.action import ExecuteHop
from hop_msgs.msg import BrakeCommand, RoverState
from hop_msgs.srv import PlanHop

from hop_sim import config, scenario
from hop_sim.model.attitude import rotation_matrix
from hop_sim.ros.node import reject_unknown_parameters, run_node

from hop_sim.control.planner import METHODS, Calibration, PlanError, calibrate, choose_direction, plan_hop, plan_hop_shooting

STATE_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
PARAMETERS = {"beta_trial_rad_s2": 20.0, "beta_max_rad_s2": 1000.0,
              "omega_f0_rad_s": 5000.0 * 2.0 * math.pi / 60.0, "t_c_s": 0.05, "g_m_s2": 1.0e-4,
              "calibration_radius_m": 1.0, "hop_timeout_s": 120.0}
GRAVITY_KEYS = ("gravity.model", "gravity.body", "gravity.gm_m3_s2", "gravity.radius_m",
                "gravity.spin_period_s", "gravity.latitude_deg")


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("controller")
        self.p = {key: float(self.declare_parameter(key, value).value) for key, value in PARAMETERS.items()}
        self.default_method = self.declare_parameter("method", "paper").value
        for key in ("beta_trial_rad_s2", "beta_max_rad_s2", "t_c_s", "g_m_s2", "calibration_radius_m",
                    "hop_timeout_s"):
            if not (math.isfinite(self.p[key]) and self.p[key] > 0):
                raise ValueError(f"{key} = {self.p[key]!r}: must be a finite number > 0")
        if self.default_method not in METHODS:
            raise ValueError(f"method = {self.default_method!r}: must be one of {', '.join(METHODS)}")
        # Typed as the simulator types them (an integer GM is a number), then validated by the
        # same code, so a bad value is the simulator's one-line message naming the key.
        dynamic = ParameterDescriptor(dynamic_typing=True)
        gravity = {key: self.declare_parameter(key, config.DEFAULTS[key], dynamic).value for key in GRAVITY_KEYS}
        self.gravity = scenario.gravity_from_config(
            config.merge({**gravity, "gravity.g_m_s2": self.p["g_m_s2"]}))
        reject_unknown_parameters(self)
        group = ReentrantCallbackGroup()
        self.calibration: Calibration | None = None
        self.state: RoverState | None = None
        self._state_seen = threading.Event()
        self._serve_lock = threading.Lock()
        self.create_subscription(RoverState, "/rover/state", self._on_state, STATE_QOS, callback_group=group)
        self.hop_client = ActionClient(self, ExecuteHop, "/simulator/execute_hop", callback_group=group)
        self.create_service(PlanHop, "/plan_hop", self._plan, callback_group=group)
        self.get_logger().info("controller ready: serving /plan_hop")

    def _on_state(self, msg: RoverState) -> None:
        self.state = msg
        self._state_seen.set()

    def _pose(self) -> tuple[float, float, float]:
        if not self._state_seen.wait(timeout=10.0):
            raise PlanError("no /rover/state from the simulator within 10 s")
        pose = self.state.pose
        q = pose.orientation
        rot = rotation_matrix([q.x, q.y, q.z, q.w])
        return pose.position.x, pose.position.y, math.atan2(rot[1, 0], rot[0, 0])

    def _hop(self, pair: str, sign: float, beta: float) -> ExecuteHop.Result:
        """Command one hop and wait (in this service thread) for its result."""
        if not self.hop_client.wait_for_server(timeout_sec=10.0):
            raise PlanError("the simulator's /simulator/execute_hop action is not available")
        goal = ExecuteHop.Goal(command=BrakeCommand(wheel_pair=pair, omega_f0=sign * self.p["omega_f0_rad_s"],
                                                    beta=beta, t_c=self.p["t_c_s"]))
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
        if not done.wait(timeout=self.p["hop_timeout_s"]):
            raise PlanError(f"the hop did not finish within hop_timeout_s = {self.p['hop_timeout_s']:g} s")
        if holder.get("rejected"):
            raise PlanError("the simulator rejected the hop (another hop is running)")
        result = holder["result"].result
        if result.takeoff.v_h <= 0.0:
            raise PlanError(f"the hop did not take off: {result.message or 'no take-off'}")
        return result

    def _plan(self, request: PlanHop.Request, response: PlanHop.Response) -> PlanHop.Response:
        response.achieved_distance = math.nan
        if not self._serve_lock.acquire(blocking=False):
            response.success, response.reason = False, "busy with another /plan_hop request"
            return response
        try:
            method = request.method or self.default_method
            if method not in METHODS:
                raise PlanError(f"method = {method!r}: available methods are {', '.join(METHODS)}")
            if not (math.isfinite(request.target_distance) and request.target_distance > 0):
                raise PlanError(f"target_distance = {request.target_distance!r} m: must be a finite number > 0")
            x, y, yaw = self._pose()
            pair, sign, heading = choose_direction(request.heading, yaw)
            if self.calibration is None or not self.calibration.valid_at(x, y, self.p["calibration_radius_m"]):
                trial = self._hop(pair, sign, self.p["beta_trial_rad_s2"])
                t = trial.takeoff
                self.calibration = calibrate(t.v_h, self.p["beta_trial_rad_s2"], t.theta_h,
                                             t.position.x, t.position.y, t.position.z)
                response.trial_hop_performed = True
                if trial.success:
                    # The rover now rests where the trial hop settled: the real hop starts there.
                    x, y = trial.settled.position.x, trial.settled.position.y
            cal = self.calibration
            if method == "shooting":
                plan = plan_hop_shooting(request.target_distance, cal, self.gravity, self.p["beta_max_rad_s2"],
                                         self.p["omega_f0_rad_s"], self.p["t_c_s"], heading,
                                         position_m=(x, y, cal.z_m))
            else:
                plan = plan_hop(request.target_distance, cal, self.p["g_m_s2"], self.p["beta_max_rad_s2"],
                                self.p["omega_f0_rad_s"], self.p["t_c_s"])
            response.beta, response.k = plan.beta_rad_s2, cal.k_m_s
            response.predicted_v_h, response.predicted_theta_h = plan.v_h_m_s, plan.theta_h_rad
            response.predicted_flight_time, response.planned_heading = plan.flight_time_s, heading
            if request.execute:
                real = self._hop(pair, sign, plan.beta_rad_s2)
                response.achieved_distance = real.touchdown.distance
            response.success = True
        except PlanError as exc:
            response.success, response.reason = False, str(exc)
        finally:
            self._serve_lock.release()
        return response


def main(args: list[str] | None = None) -> int:
    return run_node(ControllerNode, "controller", args)


if __name__ == "__main__":
    sys.exit(main())
