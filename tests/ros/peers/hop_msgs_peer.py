"""A separate ROS 2 process for the interface tests.

`server`: publishes one hop_msgs/TakeoffEvent on /hop/takeoff (reliable, transient_local) and
serves hop_msgs/srv/PlanHop on /plan_hop (beta = 2 * target_distance, reason echoes the method)
until interrupted.
`client`: receives the take-off event, calls /plan_hop once, prints both as one JSON line, exits.
"""

import json
import math
import sys

import rclpy
from hop_msgs.msg import TakeoffEvent
from hop_msgs.srv import PlanHop
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

EVENT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


def serve() -> None:
    node = Node("hop_msgs_peer_server")
    pub = node.create_publisher(TakeoffEvent, "/hop/takeoff", EVENT_QOS)
    event = TakeoffEvent()
    event.header.frame_id = "terrain"
    event.hop_id = 7
    event.v_h = 0.0140625
    event.theta_h = math.atan2(1.0, 0.75)
    event.micro_contacts = 3
    event.velocity.x, event.velocity.z = 0.6 * event.v_h, 0.8 * event.v_h
    event.command.wheel_pair = "y"
    event.command.beta = 104.72
    pub.publish(event)

    def plan(request: PlanHop.Request, response: PlanHop.Response) -> PlanHop.Response:
        response.success = True
        response.beta = 2.0 * request.target_distance
        response.reason = f"method={request.method}"
        return response

    node.create_service(PlanHop, "/plan_hop", plan)
    print("ready", flush=True)
    rclpy.spin(node)


def client() -> None:
    node = Node("hop_msgs_peer_client")
    received: list[TakeoffEvent] = []
    node.create_subscription(TakeoffEvent, "/hop/takeoff", received.append, EVENT_QOS)
    cli = node.create_client(PlanHop, "/plan_hop")
    if not cli.wait_for_service(timeout_sec=20.0):
        raise SystemExit("client: /plan_hop not available within 20 s")
    deadline = node.get_clock().now().nanoseconds + 20e9
    while not received and node.get_clock().now().nanoseconds < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    request = PlanHop.Request(target_distance=1.25, heading=0.5, method="paper")
    future = cli.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
    response = future.result()
    event = received[0] if received else None
    print(json.dumps({
        "event": None if event is None else {
            "hop_id": event.hop_id, "v_h": event.v_h, "theta_h": event.theta_h,
            "micro_contacts": event.micro_contacts, "frame_id": event.header.frame_id,
            "wheel_pair": event.command.wheel_pair, "beta": event.command.beta,
            "velocity": [event.velocity.x, event.velocity.y, event.velocity.z]},
        "response": None if response is None else {
            "success": response.success, "beta": response.beta, "reason": response.reason},
    }), flush=True)


def main() -> None:
    mode = sys.argv[1]
    rclpy.init()
    try:
        {"server": serve, "client": client}[mode]()
    except KeyboardInterrupt:
        pass
    finally:
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    main()
