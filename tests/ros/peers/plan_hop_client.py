"""A separate ROS 2 process for the node tests; prints one JSON line per step.

    plan_hop_client.py plan D [execute] [using NAME] [aim AIM] [ensemble N] ... | method NAME | takeoffs | graph

`plan D [execute] [using NAME] [aim AIM] [ensemble N]`: call /plan_hop with target D (m), with
planner NAME, aim AIM and a band of N members if given;
`method NAME`: call with target 1 m and that method; `takeoffs`: subscribe to /hop/takeoff
(transient_local) and report what arrives (up to 20 s, 1 s past the second); `graph`: wait
until each simulator topic has a publisher, then report the publishers' reliability and
durability per topic and the service names in the graph.
"""

import json
import math
import sys
import time

import rclpy
from hop_msgs.msg import TakeoffEvent
from hop_msgs.srv import PlanHop
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

EVENT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


SIMULATOR_TOPICS = ("/clock", "/rover/state", "/rover/odom", "/rover/contacts", "/rover/marker",
                    "/hop/takeoff", "/hop/touchdown", "/terrain/markers")


def graph(node: Node) -> dict:
    deadline = time.monotonic() + 20.0
    while (time.monotonic() < deadline
           and not all(node.get_publishers_info_by_topic(t) for t in SIMULATOR_TOPICS)):
        rclpy.spin_once(node, timeout_sec=0.1)
    offers = {t: [[i.qos_profile.reliability.name.lower(), i.qos_profile.durability.name.lower()]
                  for i in node.get_publishers_info_by_topic(t)] for t in SIMULATOR_TOPICS}
    return {"publishers": offers,
            "services": sorted(name for name, _ in node.get_service_names_and_types())}


def _nan_safe(value: float):
    return value if math.isfinite(value) else str(value)


def call(node: Node, client, request: PlanHop.Request) -> dict:
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=200.0)
    r = future.result()
    if r is None:
        raise SystemExit("no /plan_hop response within 200 s")
    return {"success": r.success, "reason": r.reason, "beta": r.beta, "k": r.k,
            "predicted_v_h": r.predicted_v_h, "predicted_theta_h": r.predicted_theta_h,
            "predicted_flight_time": r.predicted_flight_time, "trial_hop_performed": r.trial_hop_performed,
            "achieved_distance": _nan_safe(r.achieved_distance), "planned_heading": r.planned_heading,
            "predicted_rest_distance": _nan_safe(r.predicted_rest_distance),
            "predicted_rest_band": [_nan_safe(r.predicted_rest_distance_low), _nan_safe(r.predicted_rest_distance_high)],
            "predicted_rest": [_nan_safe(r.predicted_rest.x), _nan_safe(r.predicted_rest.y)],
            "achieved_rest_distance": _nan_safe(r.achieved_rest_distance),
            "predicted_distance": _nan_safe(r.predicted_distance),
            "predicted_distance_band": [_nan_safe(r.predicted_distance_low), _nan_safe(r.predicted_distance_high)],
            "predicted_v_h_band": [_nan_safe(r.predicted_v_h_low), _nan_safe(r.predicted_v_h_high)],
            "predicted_theta_h_band": [_nan_safe(r.predicted_theta_h_low), _nan_safe(r.predicted_theta_h_high)]}


def main(argv: list[str]) -> None:
    rclpy.init()
    node = Node("plan_hop_client")
    client = node.create_client(PlanHop, "/plan_hop")
    try:
        i = 0
        while i < len(argv):
            word = argv[i]
            if word == "takeoffs":
                got: list[TakeoffEvent] = []
                node.create_subscription(TakeoffEvent, "/hop/takeoff", got.append, EVENT_QOS)
                # Up to 20 s for discovery and the latched events; once two have come, 1 s more
                # for any others.
                end = time.monotonic() + 20.0
                while time.monotonic() < end:
                    rclpy.spin_once(node, timeout_sec=0.1)
                    if len(got) >= 2:
                        end = min(end, time.monotonic() + 1.0)
                print(json.dumps({"count": len(got), "v_h": [m.v_h for m in got],
                                  "hop_ids": [m.hop_id for m in got]}), flush=True)
                i += 1
                continue
            if word == "graph":
                print(json.dumps(graph(node)), flush=True)
                i += 1
                continue
            if not client.wait_for_service(timeout_sec=20.0):
                raise SystemExit("/plan_hop not available within 20 s")
            if word == "plan":
                request = PlanHop.Request(target_distance=float(argv[i + 1]))
                i += 2
                if i < len(argv) and argv[i] == "execute":
                    request.execute = True
                    i += 1
                if i < len(argv) and argv[i] == "using":
                    request.method = argv[i + 1]
                    i += 2
                if i < len(argv) and argv[i] == "aim":
                    request.aim = argv[i + 1]
                    i += 2
                if i < len(argv) and argv[i] == "ensemble":
                    request.ensemble = int(argv[i + 1])
                    i += 2
            elif word == "method":
                request = PlanHop.Request(target_distance=1.0, method=argv[i + 1])
                i += 2
            else:
                raise SystemExit(f"unknown step {word!r}")
            print(json.dumps(call(node, client, request)), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main(sys.argv[1:])
