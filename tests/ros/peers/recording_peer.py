"""A separate ROS 2 process for the recording tests.

`publish --count N`: publishes a hop_msgs/TakeoffEvent on /hop/takeoff (reliable,
transient_local) at once and prints `ready`; waits until /rover/state and /clock each have a
subscriber, prints `streaming`, then at 50 Hz publishes /clock (simulation time k * 20 ms) and
a RoverState stamped with it (pose.position.x = k, k = 1, 2, ...). After N states (N = 0: never)
it publishes a TouchdownEvent (transient_local) and prints `done` with the counts as JSON; it
keeps serving the latched events until interrupted, then prints the final counts as JSON.
`listen --count N`: subscribes to /rover/state, /clock and the two event topics, prints
`ready`, and after N states (or --timeout s) prints `received` and what it received, with
receive times (time.monotonic) for the states.
"""

import argparse
import json
import math
import sys
import time

import rclpy
from hop_msgs.msg import RoverState, TakeoffEvent, TouchdownEvent
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

EVENT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
STREAM_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# The listener keeps every message of a replay until its callbacks take them: with a queue of
# 10 a pause of this Python process of a few tens of ms would drop states the test counts.
LISTEN_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
PERIOD_S = 0.02
TAKEOFF_V_H = 0.0140625
TAKEOFF_THETA_H = math.atan2(1.0, 0.75)
TOUCHDOWN_DISTANCE = 1.875


def _takeoff() -> TakeoffEvent:
    event = TakeoffEvent()
    event.header.frame_id = "terrain"
    event.hop_id = 7
    event.v_h = TAKEOFF_V_H
    event.theta_h = TAKEOFF_THETA_H
    event.micro_contacts = 3
    event.command.wheel_pair = "y"
    event.command.beta = 104.72
    return event


def publish(node: Node, count: int) -> None:
    sent = {"/hop/takeoff": 0, "/clock": 0, "/rover/state": 0, "/hop/touchdown": 0}
    takeoff_pub = node.create_publisher(TakeoffEvent, "/hop/takeoff", EVENT_QOS)
    touchdown_pub = node.create_publisher(TouchdownEvent, "/hop/touchdown", EVENT_QOS)
    state_pub = node.create_publisher(RoverState, "/rover/state", STREAM_QOS)
    clock_pub = node.create_publisher(Clock, "/clock", STREAM_QOS)
    takeoff_pub.publish(_takeoff())
    sent["/hop/takeoff"] += 1
    print("ready", flush=True)

    deadline = time.monotonic() + 30.0
    while state_pub.get_subscription_count() == 0 or clock_pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            raise SystemExit("publish: no subscriber on /rover/state and /clock within 30 s")
        rclpy.spin_once(node, timeout_sec=0.05)
    print("streaming", flush=True)

    def tick() -> None:
        if count and sent["/rover/state"] >= count:
            return
        k = sent["/rover/state"] + 1
        sim_ns = k * int(PERIOD_S * 1e9)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(sim_ns, 10**9)
        clock_pub.publish(clock)
        sent["/clock"] += 1
        state = RoverState()
        state.header.stamp = clock.clock
        state.header.frame_id = "terrain"
        state.child_frame_id = "base_link"
        state.pose.position.x = float(k)
        state.flywheel_speeds[2] = 0.5 * k
        state.phase = RoverState.PHASE_FLIGHT
        state_pub.publish(state)
        sent["/rover/state"] += 1
        if sent["/rover/state"] == count:
            touchdown = TouchdownEvent(hop_id=7, kind=TouchdownEvent.KIND_TOUCHDOWN,
                                       distance=TOUCHDOWN_DISTANCE, bounces=1)
            touchdown.header.stamp = clock.clock
            touchdown_pub.publish(touchdown)
            sent["/hop/touchdown"] += 1
            print("done " + json.dumps(sent), flush=True)

    node.create_timer(PERIOD_S, tick)
    try:
        rclpy.spin(node)
    finally:
        print("final " + json.dumps(sent), flush=True)


def listen(node: Node, count: int, timeout_s: float) -> None:
    got: dict[str, list] = {"/rover/state": [], "/clock": [], "/hop/takeoff": [],
                            "/hop/touchdown": []}

    def on_state(msg: RoverState) -> None:
        got["/rover/state"].append([time.monotonic(), msg.pose.position.x,
                                    msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec])

    node.create_subscription(RoverState, "/rover/state", on_state, LISTEN_QOS)
    node.create_subscription(Clock, "/clock", lambda m: got["/clock"].append(
        m.clock.sec * 10**9 + m.clock.nanosec), LISTEN_QOS)
    node.create_subscription(TakeoffEvent, "/hop/takeoff", lambda m: got["/hop/takeoff"].append(
        [m.hop_id, m.v_h, m.theta_h, m.command.wheel_pair]), EVENT_QOS)
    node.create_subscription(TouchdownEvent, "/hop/touchdown", lambda m: got[
        "/hop/touchdown"].append([m.hop_id, m.distance]), EVENT_QOS)
    print("ready", flush=True)
    deadline = time.monotonic() + timeout_s
    while len(got["/rover/state"]) < count and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    # The event topics may trail the last state by a few ms.
    settle = time.monotonic() + 0.5
    while time.monotonic() < settle:
        rclpy.spin_once(node, timeout_sec=0.05)
    print("received " + json.dumps(got), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("mode", choices=["publish", "listen"])
    parser.add_argument("--count", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=30.0)
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node(f"recording_peer_{args.mode}")
    try:
        if args.mode == "publish":
            publish(node, args.count)
        else:
            listen(node, args.count, args.timeout)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
