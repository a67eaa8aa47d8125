"""A client of the simulator written only against the ROS 2 simulation standard
(simulation_interfaces) and the common message packages (rosgraph_msgs, nav_msgs, tf2_msgs):
no hop_msgs import. Runs one scripted session and prints one JSON line per call.

    standard_client.py session     reset, pause, step, read and set the rover, play, bad requests
    standard_client.py steps N     pause, SimulateSteps(N) with feedback, then the same again cancelled
    standard_client.py tf          wait for /tf and /rover/odom at one instant and compare them
    standard_client.py count_tf S  count /tf messages until none has come for S seconds (after one)
    standard_client.py params      the simulator's parameter descriptors; set a run-time and a
                                   read-only parameter (rcl_interfaces services)
"""

import json
import math
import sys
import time

import rclpy
from nav_msgs.msg import Odometry
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import EntityCategory, EntityState, SimulationState
from simulation_interfaces.srv import (GetEntities, GetEntityState, GetSimulationState, GetSimulatorFeatures,
                                       ResetSimulation, SetEntityState, SetSimulationState, StepSimulation)
from tf2_msgs.msg import TFMessage

NS = "/simulator"


def seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


class Client(Node):
    def __init__(self) -> None:
        super().__init__("standard_client")
        self.clock: list[float] = []
        self.odom: list[Odometry] = []
        self.tf: list[TFMessage] = []
        self.create_subscription(Clock, "/clock", lambda m: self.clock.append(seconds(m.clock)), 1000)
        self.create_subscription(Odometry, "/rover/odom", self.odom.append, 1000)
        self.create_subscription(TFMessage, "/tf", self.tf.append, 1000)
        self.static: list[TFMessage] = []
        self.create_subscription(TFMessage, "/tf_static", self.static.append, QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.clients_ = {}

    def call(self, kind, name: str, request, timeout_s: float = 60.0):
        client = self.clients_.get(name)
        if client is None:
            client = self.clients_[name] = self.create_client(kind, name if name.startswith("/") else f"{NS}/{name}")
            if not client.wait_for_service(timeout_sec=30.0):
                raise SystemExit(f"{NS}/{name} not available")
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self, future, timeout_sec=timeout_s)
        if future.result() is None:
            raise SystemExit(f"no answer from {NS}/{name} within {timeout_s} s")
        return future.result()

    def settle_topics(self, seconds_: float = 0.5) -> None:
        """Take in what is in flight on the subscriptions."""
        end = time.monotonic() + seconds_
        while time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.05)

    def entity(self, name: str = "rover") -> dict:
        r = self.call(GetEntityState, "get_entity_state", GetEntityState.Request(entity=name))
        s = r.state
        return {"result": r.result.result, "message": r.result.error_message, "stamp": seconds(s.header.stamp),
                "frame": s.header.frame_id,
                "position": [s.pose.position.x, s.pose.position.y, s.pose.position.z],
                "orientation": [s.pose.orientation.x, s.pose.orientation.y, s.pose.orientation.z, s.pose.orientation.w],
                "linear": [s.twist.linear.x, s.twist.linear.y, s.twist.linear.z],
                "angular": [s.twist.angular.x, s.twist.angular.y, s.twist.angular.z],
                "acceleration": [s.acceleration.linear.x, s.acceleration.linear.y, s.acceleration.linear.z]}


def result(r) -> dict:
    return {"result": r.result.result, "message": r.result.error_message}


def state_request(value: int) -> SetSimulationState.Request:
    request = SetSimulationState.Request()
    request.state.state = value
    return request


def emit(step: str, **values) -> None:
    print(json.dumps({"step": step, **values}, default=lambda v: str(v)), flush=True)


def session(node: Client) -> None:
    features = node.call(GetSimulatorFeatures, "get_simulator_features", GetSimulatorFeatures.Request())
    emit("features", features=list(features.features.features), info=features.features.custom_info)
    emit("reset", **result(node.call(ResetSimulation, "reset_simulation", ResetSimulation.Request())))
    emit("pause", **result(node.call(SetSimulationState, "set_simulation_state",
                                     state_request(SimulationState.STATE_PAUSED))))
    emit("pause_again", **result(node.call(SetSimulationState, "set_simulation_state",
                                           state_request(SimulationState.STATE_PAUSED))))
    got = node.call(GetSimulationState, "get_simulation_state", GetSimulationState.Request())
    emit("state", state=got.state.state, **result(got))
    node.settle_topics()
    before_odom, before = len(node.odom), node.entity()
    r = node.call(StepSimulation, "step_simulation", StepSimulation.Request(steps=5))
    node.settle_topics()
    emit("step5", **result(r), clock=node.clock[-1], odom_new=len(node.odom) - before_odom,
         entity_before=before, entity=node.entity())
    # A state in the air at rest: it falls under the configured gravity while stepped.
    request = SetEntityState.Request(entity="rover")
    request.state.header.frame_id = "terrain"
    request.state.pose.position.x, request.state.pose.position.y, request.state.pose.position.z = 0.5, -0.25, 0.3
    request.state.pose.orientation.w = 1.0
    emit("set", **result(node.call(SetEntityState, "set_entity_state", request)), entity=node.entity())
    r = node.call(StepSimulation, "step_simulation", StepSimulation.Request(steps=10))
    node.settle_topics()
    emit("step10", **result(r), clock=node.clock[-1], entity=node.entity(),
         odom_z=node.odom[-1].pose.pose.position.z, odom_stamp=seconds(node.odom[-1].header.stamp))
    # Bad requests: the standard's error results, and the node keeps serving.
    bad = {}
    bad["unknown_entity"] = node.entity("wheelbarrow")
    nan = SetEntityState.Request(entity="rover")
    nan.state.pose.position.z = math.nan
    nan.state.pose.orientation.w = 1.0
    bad["nan_pose"] = result(node.call(SetEntityState, "set_entity_state", nan))
    zero_q = SetEntityState.Request(entity="rover")
    zero_q.state.pose.position.z = 0.5
    zero_q.state.pose.orientation.w = 0.0
    bad["zero_quaternion"] = result(node.call(SetEntityState, "set_entity_state", zero_q))
    wrong_frame = SetEntityState.Request(entity="rover")
    wrong_frame.state.header.frame_id = "map"
    wrong_frame.state.pose.position.z = 0.5
    bad["other_frame"] = result(node.call(SetEntityState, "set_entity_state", wrong_frame))
    buried = SetEntityState.Request(entity="rover")
    bad["inside_the_ground"] = result(node.call(SetEntityState, "set_entity_state", buried))
    bad["set_terrain"] = result(node.call(SetEntityState, "set_entity_state",
                                          SetEntityState.Request(entity="terrain", state=EntityState())))
    bad["zero_steps"] = result(node.call(StepSimulation, "step_simulation", StepSimulation.Request(steps=0)))
    bad["bad_scope"] = result(node.call(ResetSimulation, "reset_simulation", ResetSimulation.Request(scope=8)))
    bad["bad_state"] = result(node.call(SetSimulationState, "set_simulation_state", state_request(42)))
    filters = GetEntities.Request()
    filters.filters.filter = "("
    bad["bad_regex"] = result(node.call(GetEntities, "get_entities", filters))
    emit("bad", **bad, entity_after=node.entity())
    listed = {}
    for label, pattern, categories in (("all", "", []), ("rov", "^rov", []),
                                       ("robots", "", [EntityCategory.CATEGORY_ROBOT]),
                                       ("static", "", [EntityCategory.CATEGORY_STATIC_OBJECT])):
        req = GetEntities.Request()
        req.filters.filter = pattern
        req.filters.categories = [EntityCategory(category=c) for c in categories]
        listed[label] = list(node.call(GetEntities, "get_entities", req).entities)
    emit("entities", **listed)
    # Play: the rover falls from where it was stepped to, lands and comes to rest; time moves.
    clock_before = node.clock[-1]
    emit("play", **result(node.call(SetSimulationState, "set_simulation_state",
                                    state_request(SimulationState.STATE_PLAYING))))
    steps_while_playing = result(node.call(StepSimulation, "step_simulation", StepSimulation.Request(steps=1)))
    deadline = time.monotonic() + 60.0
    rested = None
    while time.monotonic() < deadline:
        node.settle_topics(0.5)
        e = node.entity()
        if e["position"][2] < 0.11 and max(abs(v) for v in e["linear"]) < 1e-4:
            rested = e
            break
    emit("played", clock_before=clock_before, clock=node.clock[-1], steps_while_playing=steps_while_playing,
         rested=rested)
    stop = node.call(SetSimulationState, "set_simulation_state", state_request(SimulationState.STATE_STOPPED))
    node.settle_topics()
    emit("stopped", **result(stop), entity=node.entity(),
         state=node.call(GetSimulationState, "get_simulation_state", GetSimulationState.Request()).state.state)


def steps(node: Client, n: int) -> None:
    node.call(SetSimulationState, "set_simulation_state", state_request(SimulationState.STATE_PAUSED))
    client = ActionClient(node, SimulateSteps, f"{NS}/simulate_steps")
    if not client.wait_for_server(timeout_sec=30.0):
        raise SystemExit("simulate_steps not available")
    node.settle_topics()
    end = time.monotonic() + 10.0                # a paused simulator repeats its /clock every 0.5 s
    while not node.clock and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    clock0 = node.clock[-1] if node.clock else None
    feedback: list[int] = []
    goal = client.send_goal_async(SimulateSteps.Goal(steps=n),
                                  feedback_callback=lambda f: feedback.append(f.feedback.completed_steps))
    rclpy.spin_until_future_complete(node, goal, timeout_sec=30.0)
    handle = goal.result()
    done = handle.get_result_async()
    rclpy.spin_until_future_complete(node, done, timeout_sec=120.0)
    node.settle_topics()
    emit("simulate", accepted=handle.accepted, status=done.result().status,
         result=done.result().result.result.result, feedback=list(feedback),
         clock0=clock0, clock=node.clock[-1])
    big = client.send_goal_async(SimulateSteps.Goal(steps=10_000_000),
                                 feedback_callback=lambda f: feedback.append(f.feedback.completed_steps))
    rclpy.spin_until_future_complete(node, big, timeout_sec=30.0)
    handle = big.result()
    node.settle_topics(1.0)
    asked = time.monotonic()
    cancel = handle.cancel_goal_async()
    rclpy.spin_until_future_complete(node, cancel, timeout_sec=30.0)
    done = handle.get_result_async()
    rclpy.spin_until_future_complete(node, done, timeout_sec=30.0)
    emit("cancelled", status=done.result().status, seconds=time.monotonic() - asked,
         completed=feedback[-1], message=done.result().result.result.error_message)


def tf(node: Client) -> None:
    node.call(SetSimulationState, "set_simulation_state", state_request(SimulationState.STATE_PAUSED))
    node.call(StepSimulation, "step_simulation", StepSimulation.Request(steps=3))
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and not (node.tf and node.odom and node.static):
        rclpy.spin_once(node, timeout_sec=0.1)
    node.settle_topics()
    odom = {seconds(o.header.stamp): o for o in node.odom}
    pairs = []
    for message in node.tf:
        for t in message.transforms:
            o = odom.get(seconds(t.header.stamp))
            if o is None:
                continue
            p, q = o.pose.pose.position, o.pose.pose.orientation
            tr, rot = t.transform.translation, t.transform.rotation
            pairs.append({"frame": t.header.frame_id, "child": t.child_frame_id,
                          "odom_frames": [o.header.frame_id, o.child_frame_id],
                          "difference": max(abs(tr.x - p.x), abs(tr.y - p.y), abs(tr.z - p.z), abs(rot.x - q.x),
                                            abs(rot.y - q.y), abs(rot.z - q.z), abs(rot.w - q.w))})
    static = sorted((t.header.frame_id, t.child_frame_id) for m in node.static for t in m.transforms)
    emit("tf", pairs=len(pairs), worst=max((p["difference"] for p in pairs), default=None),
         frames=sorted({(p["frame"], p["child"]) for p in pairs}), odom_frames=pairs[0]["odom_frames"] if pairs else None,
         static=static)


def params(node: Client) -> None:
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, ListParameters, SetParameters

    names = list(node.call(ListParameters, "list_parameters", ListParameters.Request()).result.names)
    described = node.call(DescribeParameters, "describe_parameters", DescribeParameters.Request(names=names))
    descriptors = {d.name: {"description": d.description, "read_only": d.read_only,
                            "range": ([d.floating_point_range[0].from_value, d.floating_point_range[0].to_value]
                                      if d.floating_point_range else
                                      [d.integer_range[0].from_value, d.integer_range[0].to_value]
                                      if d.integer_range else None)}
                   for d in described.descriptors}

    def set_(name, value):
        p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))
        r = node.call(SetParameters, "set_parameters", SetParameters.Request(parameters=[p])).results[0]
        return {"successful": r.successful, "reason": r.reason}

    emit("params", descriptors=descriptors, set_rtf=set_("real_time_factor", 50.0),
         set_negative_rtf=set_("real_time_factor", -1.0), set_step=set_("step_s", 0.02),
         set_read_only=set_("contact.friction_mu", 0.9))
    # The new step takes effect: 4 steps of 0.02 s.
    node.call(SetSimulationState, "set_simulation_state", state_request(SimulationState.STATE_PAUSED))
    node.settle_topics()
    before = node.entity()["stamp"]
    node.call(StepSimulation, "step_simulation", StepSimulation.Request(steps=4))
    emit("stepped", advanced=node.entity()["stamp"] - before)


def count_tf(node: Client, quiet_s: float) -> None:
    start = time.monotonic()
    last_count, last_change = 0, time.monotonic()
    while time.monotonic() - start < 120.0:
        rclpy.spin_once(node, timeout_sec=0.05)
        if len(node.tf) != last_count:
            last_count, last_change = len(node.tf), time.monotonic()
        elif time.monotonic() - last_change > quiet_s and (last_count or time.monotonic() - start > 60.0):
            break
    emit("count_tf", tf=len(node.tf))


def main(argv: list[str]) -> None:
    rclpy.init()
    node = Client()
    try:
        if argv[0] == "session":
            session(node)
        elif argv[0] == "steps":
            steps(node, int(argv[1]))
        elif argv[0] == "tf":
            tf(node)
        elif argv[0] == "count_tf":
            count_tf(node, float(argv[1]))
        elif argv[0] == "params":
            params(node)
        else:
            raise SystemExit(f"unknown command {argv[0]!r}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main(sys.argv[1:])
