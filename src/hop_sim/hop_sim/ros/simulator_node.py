"""The simulator node: the hop core behind ROS topics, a service and an action (SPEC §7).

Parameters: ``config_file`` (a ROS 2 parameter file in the project's format; empty: the paper's
defaults) and every configuration key of ``config.DEFAULTS`` by its dotted name
(``contact.friction_mu``), so ``--ros-args -p contact.friction_mu:=0.75`` or a
``--params-file`` overrides the file; plus

- ``state_rate_hz`` (20): rover state samples per simulated second while in contact;
- ``flight_state_rate_hz`` (1): the same in flight;
- ``real_time_factor`` (0): simulated seconds per wall second; 0 publishes as fast as the
  simulation computes, never sleeping to pace itself.

Publishes (stamps are simulation time; ``/clock`` carries it, repeated twice a second while
idle): ``/clock``, ``/rover/state``
(hop_msgs/RoverState), ``/rover/odom`` (nav_msgs/Odometry), ``/rover/contacts``
(hop_msgs/ContactArray, while in contact and once when contact ends), ``/rover/marker``,
``/hop/takeoff``, ``/hop/touchdown`` (first touchdown and settled) and ``/terrain/markers``;
events and the terrain are reliable + transient_local, so late subscribers get them.

Serves ``/simulator/place_rover`` (hop_msgs/PlaceRover) and the action
``/simulator/execute_hop`` (hop_msgs/ExecuteHop): the hop is integrated to rest by the same
``HopSimulation.run`` every front end uses, then published sample by sample with the
action's feedback. One hop at a time: a goal that arrives during a hop is rejected.
"""

from __future__ import annotations

import dataclasses
import sys
import threading
import time

import numpy as np
from hop_msgs.action import ExecuteHop
from hop_msgs.msg import ContactArray, RoverState, TakeoffEvent, TouchdownEvent
from hop_msgs.srv import PlaceRover
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import Marker, MarkerArray

from hop_sim import config, scenario
from hop_sim.errors import ConfigError
from hop_sim.ros import convert, names
from hop_sim.ros.node import reject_unknown_parameters, run_node
from hop_sim.sim.hop import HopResult, HopSimulation

NODE_PARAMETERS = {"state_rate_hz": 20.0, "flight_state_rate_hz": 1.0, "real_time_factor": 0.0}


def sample_times(result: HopResult, t_brake: float, contact_rate_hz: float,
                 flight_rate_hz: float) -> np.ndarray:
    """Publication times of a hop: a coarse grid over the run, a fine one in each contact
    interval, and the instants of its events."""
    t0, t1 = float(result.t[0]), float(result.t[-1])
    parts = [np.arange(t0, t1, 1.0 / flight_rate_hz), [t1]]
    for a, b in result.contact_intervals:
        parts += [np.arange(a, b, 1.0 / contact_rate_hz), [b]]
    for event in (result.takeoff, result.touchdown, result.settled):
        if event is not None:
            parts.append([t_brake + event.time_s])
    return np.unique(np.clip(np.concatenate(parts), t0, t1))


def interpolate(result: HopResult, times: np.ndarray) -> np.ndarray:
    """States at ``times`` by linear interpolation between solver steps (unit quaternions)."""
    y = np.vstack([np.interp(times, result.t, row) for row in result.y])
    y[6:10] /= np.linalg.norm(y[6:10], axis=0)
    return y


class SimulatorNode(Node):
    def __init__(self) -> None:
        super().__init__("simulator")
        dynamic = ParameterDescriptor(dynamic_typing=True)
        config_file = self.declare_parameter("config_file", "").value
        file_layer = config.parameters_from_file(config_file) if config_file else {}
        base = config.merge(file_layer)
        values = {key: self.declare_parameter(key, base[key], dynamic).value for key in config.DEFAULTS}
        # Array parameters come back as array.array or tuples; the config layer takes lists.
        self.cfg = config.merge({k: v.tolist() if hasattr(v, "tolist") else list(v) if isinstance(v, tuple) else v
                                 for k, v in values.items()})
        node_params = {key: float(self.declare_parameter(key, default, dynamic).value)
                       for key, default in NODE_PARAMETERS.items()}
        for key in ("state_rate_hz", "flight_state_rate_hz"):
            if not node_params[key] > 0:
                raise ConfigError(key, node_params[key], "must be > 0")
        if not node_params["real_time_factor"] >= 0:
            raise ConfigError("real_time_factor", node_params["real_time_factor"], "must be >= 0")
        self.rates = node_params
        reject_unknown_parameters(self)
        self.scenario = scenario.build(self.cfg)
        self.simulation = self.scenario.simulation
        self.t = 0.0
        self.y = self.scenario.start_state()
        self.wheels = np.zeros(6)
        self.hop_id = 0
        self._busy = threading.Lock()

        self.pub_clock = self.create_publisher(Clock, names.CLOCK, names.CLOCK_DEPTH)
        self.pub_state = self.create_publisher(RoverState, names.ROVER_STATE, names.STATE_QOS)
        self.pub_odom = self.create_publisher(Odometry, names.ROVER_ODOM, names.STREAM_DEPTH)
        self.pub_contacts = self.create_publisher(ContactArray, names.ROVER_CONTACTS, names.STREAM_DEPTH)
        self.pub_marker = self.create_publisher(Marker, names.ROVER_MARKER, names.STATE_QOS)
        self.pub_takeoff = self.create_publisher(TakeoffEvent, names.HOP_TAKEOFF, names.EVENT_QOS)
        self.pub_touchdown = self.create_publisher(TouchdownEvent, names.HOP_TOUCHDOWN, names.EVENT_QOS)
        self.pub_terrain = self.create_publisher(MarkerArray, names.TERRAIN_MARKERS, names.EVENT_QOS)

        hop_group = MutuallyExclusiveCallbackGroup()
        self.create_service(PlaceRover, names.PLACE_ROVER, self._place, callback_group=hop_group)
        self._action = ActionServer(
            self, ExecuteHop, names.EXECUTE_HOP, execute_callback=self._execute,
            goal_callback=self._accept_goal, cancel_callback=lambda _goal: CancelResponse.REJECT,
            callback_group=ReentrantCallbackGroup())

        # While idle, simulation time stands still; /clock repeats it so nodes and recorders
        # that start later learn the current time.
        self.create_timer(0.5, self._idle_clock, callback_group=hop_group)
        self.pub_terrain.publish(convert.terrain_markers(self.simulation.terrain))
        self._publish_state(self.t, self.y, RoverState.PHASE_RESTING)
        self.get_logger().info(
            f"simulator ready: terrain {self.cfg['terrain.preset']}, mu {self.cfg['contact.friction_mu']}, "
            f"rover at ({self.y[0]:.3f}, {self.y[1]:.3f}, {self.y[2]:.4f}) m")

    # --- publishing ----------------------------------------------------------------------
    def _publish_state(self, t: float, y: np.ndarray, phase: int, element_count: int | None = None) -> RoverState:
        if element_count is None:
            element_count = len(self.simulation.contact_state(y)[0])
        self.pub_clock.publish(Clock(clock=convert.stamp(t)))
        state = convert.rover_state(t, y, self.wheels, element_count, phase,
                                    self.simulation.gravity.spin_rad_s)
        self.pub_state.publish(state)
        self.pub_odom.publish(convert.odometry(state))
        self.pub_marker.publish(convert.hull_marker(t, y, self.simulation.hull))
        return state

    def _stream(self, result: HopResult, brake, goal_handle) -> None:
        """Publish the computed hop in simulation-time order, with its events and feedback."""
        times = sample_times(result, brake.t_start_s, self.rates["state_rate_hz"],
                             self.rates["flight_state_rate_hz"])
        states = interpolate(result, times)
        events = []
        if result.takeoff is not None:
            events.append((brake.t_start_s + result.takeoff.time_s, lambda: self.pub_takeoff.publish(
                convert.takeoff_event(self.hop_id, brake, result.takeoff))))
        if result.touchdown is not None:
            events.append((brake.t_start_s + result.touchdown.time_s, lambda: self.pub_touchdown.publish(
                convert.touchdown_event(self.hop_id, TouchdownEvent.KIND_TOUCHDOWN, brake,
                                        result.touchdown, result.takeoff, 1))))
        if result.settled is not None:
            events.append((brake.t_start_s + result.settled.time_s, lambda: self.pub_touchdown.publish(
                convert.touchdown_event(self.hop_id, TouchdownEvent.KIND_SETTLED, brake,
                                        result.settled, result.takeoff, result.bounces))))
        takeoff_t = brake.t_start_s + result.takeoff.time_s if result.takeoff is not None else np.inf
        rtf = self.rates["real_time_factor"]
        wall0, t0 = time.monotonic(), float(times[0])
        was_in_contact = True
        for t, y in zip(times, states.T):
            if rtf > 0:
                delay = wall0 + (t - t0) / rtf - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            self.wheels = brake.relative_speeds(t)
            elements, force, moment, fn, ft = self.simulation.contact_state(y)
            in_contact = len(elements) > 0
            if t < takeoff_t:
                phase = RoverState.PHASE_BRAKING if t < brake.t_end_s else (
                    RoverState.PHASE_CONTACT if in_contact else RoverState.PHASE_FLIGHT)
            else:
                phase = RoverState.PHASE_CONTACT if in_contact else RoverState.PHASE_FLIGHT
            if result.settled is not None and t >= brake.t_start_s + result.settled.time_s:
                phase = RoverState.PHASE_SETTLED
            self._publish_state(t, y, phase, len(elements))
            if in_contact or was_in_contact:
                self.pub_contacts.publish(convert.contact_array(t, elements, force, moment, fn, ft))
            was_in_contact = in_contact
            while events and events[0][0] <= t:
                events.pop(0)[1]()
            feedback = ExecuteHop.Feedback(phase=phase, sim_time=float(t), position=convert.point(y[0:3]),
                                           speed=float(np.linalg.norm(y[3:6])),
                                           contact_element_count=len(elements))
            goal_handle.publish_feedback(feedback)
        # An event at the very end (settling) can round past the last sample time.
        for _, publish in events:
            publish()

    def _idle_clock(self) -> None:
        if not self._busy.locked():
            self.pub_clock.publish(Clock(clock=convert.stamp(self.t)))

    # --- services and actions --------------------------------------------------------------
    def _hop_simulation(self, max_sim_time: float) -> HopSimulation:
        """The configured simulation with the goal's time limit (``max_sim_time`` > 0, else
        ``hop.max_time_s``), a new object when it differs: the configured one stays as built."""
        configured = self.simulation
        max_time = max_sim_time if max_sim_time > 0 else self.cfg["hop.max_time_s"]
        hop = dataclasses.replace(configured.hop, max_time_s=max_time)
        if hop == configured.hop:
            return configured
        return HopSimulation(configured.model, configured.contact, configured.terrain,
                             configured.gravity, configured.integrator, hop)

    def _accept_goal(self, _goal) -> GoalResponse:
        return GoalResponse.REJECT if self._busy.locked() else GoalResponse.ACCEPT

    def _execute(self, goal_handle):
        goal = goal_handle.request
        response = ExecuteHop.Result()
        if not self._busy.acquire(blocking=False):
            goal_handle.abort()
            response.message = "a hop is already running"
            return response
        try:
            try:
                brake = convert.brake_command(goal.command, t_start_s=self.t)
            except ValueError as exc:
                goal_handle.abort()
                response.message = str(exc).splitlines()[0]
                return response
            simulation = self._hop_simulation(goal.max_sim_time)
            self.hop_id += 1
            result = simulation.run(self.y, brake, t0=self.t, follow="rest")
            self._stream(result, brake, goal_handle)
            self.t, self.y = result.final_time_s, result.final_state
            if result.takeoff is not None:
                response.takeoff = convert.takeoff_event(self.hop_id, brake, result.takeoff)
            if result.touchdown is not None:
                response.touchdown = convert.touchdown_event(
                    self.hop_id, TouchdownEvent.KIND_TOUCHDOWN, brake, result.touchdown, result.takeoff, 1)
            if result.settled is not None:
                response.settled = convert.touchdown_event(
                    self.hop_id, TouchdownEvent.KIND_SETTLED, brake, result.settled, result.takeoff,
                    result.bounces)
            response.success = result.ok
            response.message = "" if result.ok else result.error
            if result.ok:
                goal_handle.succeed()
            else:
                goal_handle.abort()
            return response
        finally:
            self._busy.release()

    def _place(self, request: PlaceRover.Request, response: PlaceRover.Response) -> PlaceRover.Response:
        if not self._busy.acquire(blocking=False):
            response.success, response.message = False, "a hop is running"
            return response
        try:
            if request.reset:
                y = self.scenario.start_state()
            else:
                x, y_m, yaw = request.position.x, request.position.y, request.yaw
                if not all(np.isfinite([x, y_m, yaw])):
                    response.success, response.message = False, "position and yaw must be finite"
                    return response
                try:
                    y = self.scenario.resting_state(x, y_m, yaw)
                except ValueError as exc:
                    response.success, response.message = False, str(exc).splitlines()[0]
                    return response
                if not request.settle:
                    y[2] = request.position.z
            self.y = y
            self.wheels = np.zeros(6)
            response.state = self._publish_state(self.t, self.y, RoverState.PHASE_RESTING)
            response.success = True
            return response
        finally:
            self._busy.release()


def main(args: list[str] | None = None) -> int:
    return run_node(SimulatorNode, "simulator", args)


if __name__ == "__main__":
    sys.exit(main())
