"""Sends the simulator requests a careless or hostile client would, each answered or refused,
and prints one JSON line per request: what it asked, the answer, the wall time it took.

    hostile_client.py place     place_rover: settled on the terrain, a yaw of 1e300, then
                                free starts at z = nan, inf, -0.5, 1e6 and a sound one
    hostile_client.py brakes    execute_hop with beta = 0, with omega_f0 = 0, with max_sim_time
                                = inf; then place_rover still answers
"""

import json
import math
import sys
import threading
import time

import rclpy
from geometry_msgs.msg import Point
from hop_msgs.action import ExecuteHop
from hop_msgs.msg import BrakeCommand
from hop_msgs.srv import PlaceRover
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

OMEGA_F0 = 5000 * 2 * math.pi / 60


def wait(future, timeout_s: float = 120.0):
    end = time.monotonic() + timeout_s
    while not future.done():
        if time.monotonic() > end:
            raise SystemExit("timed out")
        time.sleep(0.002)
    return future.result()


def report(case: str, started: float, **fields) -> None:
    print(json.dumps({"case": case, "wall_s": time.monotonic() - started, **fields}), flush=True)


def place(node: Node, client, case: str, x: float, y: float, z: float, yaw: float, settle: bool) -> None:
    started = time.monotonic()
    reply = wait(client.call_async(PlaceRover.Request(position=Point(x=x, y=y, z=z), yaw=yaw, settle=settle)))
    p = reply.state.pose.position
    report(case, started, success=reply.success, message=reply.message, z=p.z,
           contact_elements=reply.state.contact_element_count)


def execute(action, case: str, omega_f0: float, beta: float, max_sim_time: float = 0.0) -> None:
    goal = ExecuteHop.Goal(command=BrakeCommand(wheel_pair="y", omega_f0=omega_f0, beta=beta, t_c=0.05),
                           max_sim_time=max_sim_time)
    started = time.monotonic()
    handle = wait(action.send_goal_async(goal))
    if not handle.accepted:
        report(case, started, accepted=False)
        return
    result = wait(handle.get_result_async())
    report(case, started, accepted=True, status=result.status, success=result.result.success,
           message=result.result.message)


def main(argv: list[str]) -> None:
    rclpy.init()
    node = Node("hostile_client")
    executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    client = node.create_client(PlaceRover, "/simulator/place_rover")
    action = ActionClient(node, ExecuteHop, "/simulator/execute_hop")
    try:
        if not client.wait_for_service(timeout_sec=30.0) or not action.wait_for_server(timeout_sec=30.0):
            raise SystemExit("the simulator's services are not available")
        if argv[0] == "place":
            place(node, client, "settled", 0.3, -0.2, 0.0, 0.0, True)
            place(node, client, "yaw 1e300", 0.0, 0.0, 0.0, 1e300, True)
            for z in (math.nan, math.inf, -0.5, 1e6, 0.3):
                place(node, client, f"free z = {z!r}", 0.3, -0.2, z, 0.0, False)
        elif argv[0] == "brakes":
            execute(action, "beta 0", OMEGA_F0, 0.0)
            execute(action, "omega_f0 0", 0.0, 104.72)
            execute(action, "max_sim_time inf", OMEGA_F0, 104.72, math.inf)
            place(node, client, "after", 0.0, 0.0, 0.0, 0.0, True)
        else:
            raise SystemExit(f"unknown command {argv[0]!r}")
    finally:
        executor.shutdown(timeout_sec=5.0)
        spinner.join(timeout=5.0)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main(sys.argv[1:])
