"""Drives /simulator/execute_hop with the paper's default brake command and reports timings as
JSON lines (wall times measured here, in the client process).

    hop_client.py live      one whole hop to rest: when the first state arrives after the goal is
                            accepted, how many states arrive before the result, the events
    hop_client.py cancel    a hop cancelled once its feedback passes half the hop's simulated
                            time (given as argv[2]); a reset asked during a hop; then a new hop
    hop_client.py set       a hop whose rover is given a new state (SetEntityState) in flight
"""

import json
import sys
import threading
import time

import rclpy
from hop_msgs.action import ExecuteHop
from hop_msgs.msg import BrakeCommand, RoverState, TakeoffEvent
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from simulation_interfaces.msg import Result, SimulationState
from simulation_interfaces.srv import (GetEntityState, ResetSimulation, SetEntityState, SetSimulationState,
                                       StepSimulation)

STATE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
EVENT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


class Client(Node):
    def __init__(self) -> None:
        super().__init__("hop_client")
        self.states: list[tuple[float, float, int]] = []   # (wall, sim, phase)
        self.lock = threading.Lock()
        self.took_off = threading.Event()
        self.create_subscription(RoverState, "/rover/state", self._on_state, STATE_QOS)
        self.create_subscription(TakeoffEvent, "/hop/takeoff", lambda _msg: self.took_off.set(), EVENT_QOS)
        self.action = ActionClient(self, ExecuteHop, "/simulator/execute_hop")
        self.reset = self.create_client(ResetSimulation, "/simulator/reset_simulation")
        self.entity = self.create_client(GetEntityState, "/simulator/get_entity_state")
        self.set_entity = self.create_client(SetEntityState, "/simulator/set_entity_state")
        self.set_state = self.create_client(SetSimulationState, "/simulator/set_simulation_state")
        self.step = self.create_client(StepSimulation, "/simulator/step_simulation")

    def _on_state(self, msg: RoverState) -> None:
        with self.lock:
            self.states.append((time.monotonic(), stamp(msg), msg.phase))


def wait(future, timeout_s: float = 120.0):
    end = time.monotonic() + timeout_s
    while not future.done():
        if time.monotonic() > end:
            raise SystemExit("timed out")
        time.sleep(0.002)
    return future.result()


def goal() -> ExecuteHop.Goal:
    return ExecuteHop.Goal(command=BrakeCommand(wheel_pair="y", omega_f0=5000 * 2 * 3.141592653589793 / 60,
                                                beta=104.72, t_c=0.05))


def send(node: Client, feedback=None):
    if not node.action.wait_for_server(timeout_sec=30.0):
        raise SystemExit("execute_hop not available")
    handle = wait(node.action.send_goal_async(goal(), feedback_callback=feedback))
    return handle, time.monotonic()


def live(node: Client) -> None:
    time.sleep(1.0)
    with node.lock:
        node.states.clear()
    handle, accepted = send(node)
    result = wait(handle.get_result_async(), 300.0)
    finished = time.monotonic()
    # The result and the last states travel on different writers: the last may come after it.
    settled_t = stamp(result.result.settled)
    end = finished + 5.0
    while time.monotonic() < end:
        with node.lock:
            if node.states and node.states[-1][1] >= settled_t:
                break
        time.sleep(0.01)
    with node.lock:
        states = list(node.states)
    moving = [s for s in states if s[2] != RoverState.PHASE_RESTING]
    r = result.result
    print(json.dumps({
        "accepted": handle.accepted, "status": result.status, "success": r.success, "message": r.message,
        "first_state_s": moving[0][0] - accepted if moving else None,
        "states_before_result": sum(1 for s in moving if s[0] < finished - 0.05),
        "states": len(moving), "result_s": finished - accepted,
        "sim_span": [moving[0][1], moving[-1][1]] if moving else None,
        "takeoff": {"v_h": r.takeoff.v_h, "theta_h": r.takeoff.theta_h, "t": stamp(r.takeoff)},
        "touchdown": {"distance": r.touchdown.distance, "t": stamp(r.touchdown)},
        "settled": {"distance": r.settled.distance, "t": stamp(r.settled), "bounces": r.settled.bounces},
    }), flush=True)


def cancel(node: Client, half_s: float) -> None:
    time.sleep(1.0)
    # A reset while a hop runs is refused with the standard's result, and the hop goes on.
    running = threading.Event()
    handle, _ = send(node, lambda _msg: running.set())
    if not running.wait(timeout=30.0):
        raise SystemExit("no feedback from the hop")
    refused = wait(node.reset.call_async(ResetSimulation.Request()))
    passed = threading.Event()
    start: list[float] = []

    def on_feedback(msg):
        if not start:
            start.append(msg.feedback.sim_time)
        if msg.feedback.sim_time - start[0] > half_s:
            passed.set()

    wait(handle.cancel_goal_async())
    wait(handle.get_result_async())
    handle, _ = send(node, on_feedback)
    if not passed.wait(timeout=120.0):
        raise SystemExit("the hop's feedback never passed half its time")
    asked = time.monotonic()
    cancel_response = wait(handle.cancel_goal_async())
    answered = time.monotonic()
    result = wait(handle.get_result_async())
    ended = time.monotonic()
    entity = wait(node.entity.call_async(GetEntityState.Request(entity="rover")))
    after = {"t": stamp(entity.state), "speed": abs(entity.state.twist.linear.x) + abs(entity.state.twist.linear.y)
             + abs(entity.state.twist.linear.z)}
    # Stopped in the air, the rover falls and settles first: the next hop starts once it rests.
    end = time.monotonic() + 120.0
    while time.monotonic() < end:
        with node.lock:
            if node.states and node.states[-1][2] == RoverState.PHASE_RESTING and node.states[-1][0] > ended:
                break
        time.sleep(0.01)
    again, _ = send(node)
    next_result = wait(again.get_result_async(), 300.0)
    print(json.dumps({
        "reset_during_hop": {"result": refused.result.result, "message": refused.result.error_message,
                             "incorrect_state": Result.RESULT_INCORRECT_STATE},
        "cancel_accepted": len(cancel_response.goals_canceling) == 1, "cancel_answer_s": answered - asked,
        "cancel_result_s": ended - asked, "cancelled_status": result.status, "message": result.result.message,
        "after_cancel": after,
        "next": {"accepted": again.accepted, "success": next_result.result.success,
                 "v_h": next_result.result.takeoff.v_h, "status": next_result.status,
                 "message": next_result.result.message},
    }), flush=True)


def set_in_flight(node: Client) -> None:
    time.sleep(1.0)
    flying = threading.Event()
    handle, _ = send(node, lambda msg: flying.set() if msg.feedback.phase == RoverState.PHASE_FLIGHT else None)
    if not flying.wait(timeout=60.0):
        raise SystemExit("the hop never reached its flight")
    # The rover leaves the ground before the take-off is confirmed (by the flight that follows):
    # the state is replaced only once the take-off event is out, so the hop has one to report.
    if not node.took_off.wait(timeout=60.0):
        raise SystemExit("the hop's take-off event never came")
    # Paused in flight, so that what follows the new state can be checked step by step.
    pause = SetSimulationState.Request()
    pause.state.state = SimulationState.STATE_PAUSED
    wait(node.set_state.call_async(pause))
    request = SetEntityState.Request(entity="rover")
    request.state.header.frame_id = "terrain"
    request.state.pose.position.x, request.state.pose.position.y, request.state.pose.position.z = 3.0, 1.0, 0.5
    request.state.pose.orientation.w = 1.0
    request.state.twist.linear.x = 0.01
    answer = wait(node.set_entity.call_async(request))
    got = wait(node.entity.call_async(GetEntityState.Request(entity="rover"))).state
    result = wait(handle.get_result_async())
    wait(node.step.call_async(StepSimulation.Request(steps=100)))
    stepped = wait(node.entity.call_async(GetEntityState.Request(entity="rover"))).state
    play = SetSimulationState.Request()
    play.state.state = SimulationState.STATE_PLAYING
    wait(node.set_state.call_async(play))
    # The rover flies on from the state set and comes to rest; time then holds.
    end = time.monotonic() + 120.0
    rest = None
    while time.monotonic() < end:
        a = wait(node.entity.call_async(GetEntityState.Request(entity="rover"))).state
        time.sleep(1.0)
        b = wait(node.entity.call_async(GetEntityState.Request(entity="rover"))).state
        if stamp(a) == stamp(b):
            rest = b
            break
    print(json.dumps({
        "set": {"result": answer.result.result, "message": answer.result.error_message},
        "right_after": {"t": stamp(got), "position": [got.pose.position.x, got.pose.position.y, got.pose.position.z],
                        "vx": got.twist.linear.x},
        "stepped": {"t": stamp(stepped), "position": [stepped.pose.position.x, stepped.pose.position.y,
                                                      stepped.pose.position.z], "vz": stepped.twist.linear.z},
        "hop": {"status": result.status, "success": result.result.success, "message": result.result.message,
                "v_h": result.result.takeoff.v_h},
        "rest": None if rest is None else {"t": stamp(rest), "position": [rest.pose.position.x, rest.pose.position.y,
                                                                        rest.pose.position.z]},
    }), flush=True)


def main(argv: list[str]) -> None:
    rclpy.init()
    node = Client()
    executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        if argv[0] == "live":
            live(node)
        elif argv[0] == "cancel":
            cancel(node, float(argv[1]))
        elif argv[0] == "set":
            set_in_flight(node)
        else:
            raise SystemExit(f"unknown command {argv[0]!r}")
    finally:
        executor.shutdown(timeout_sec=5.0)
        spinner.join(timeout=5.0)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main(sys.argv[1:])
