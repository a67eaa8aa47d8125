"""A separate ROS 2 process that sends /hop_to goals one after another and prints one JSON line
per goal: the final status, the result and the feedback received.

    hop_to_client.py goal X Y TOLERANCE [hops N] [method NAME] [aim NAME] [cancel] goal ...

``cancel``: ask to cancel the goal as soon as its first feedback (the first hop) arrives.
Numbers may be ``nan`` or ``inf``.
"""

import json
import math
import sys
import threading
import time

import rclpy
from hop_msgs.action import HopTo
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node


def _shown(value: float):
    return value if math.isfinite(value) else str(value)


def wait(future, timeout_s: float):
    end = time.monotonic() + timeout_s
    while not future.done():
        if time.monotonic() > end:
            raise SystemExit("timed out")
        time.sleep(0.005)
    return future.result()


def send(client: ActionClient, goal: HopTo.Goal, cancel: bool) -> dict:
    feedback: list[dict] = []
    first = threading.Event()

    def on_feedback(msg) -> None:
        f = msg.feedback
        feedback.append({"hop": f.hop, "trial": f.trial, "beta": f.beta, "aimed": _shown(f.aimed_distance),
                         "position": [f.position.x, f.position.y], "distance_to_goal": _shown(f.distance_to_goal)})
        first.set()

    handle = wait(client.send_goal_async(goal, feedback_callback=on_feedback), 30.0)
    if not handle.accepted:
        return {"accepted": False}
    if cancel:
        if not first.wait(timeout=240.0):
            raise SystemExit("no feedback to cancel after")
        wait(handle.cancel_goal_async(), 30.0)
    outcome = wait(handle.get_result_async(), 600.0)
    r = outcome.result
    return {"accepted": True, "status": outcome.status, "success": r.success, "reason": r.reason, "hops": r.hops,
            "trial_hops": r.trial_hops, "final_distance": _shown(r.final_distance),
            "final_position": [_shown(r.final_position.x), _shown(r.final_position.y)], "feedback": feedback}


def main(argv: list[str]) -> None:
    rclpy.init()
    node = Node("hop_to_client")
    client = ActionClient(node, HopTo, "/hop_to")
    executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        if not client.wait_for_server(timeout_sec=30.0):
            raise SystemExit("/hop_to not available within 30 s")
        i = 0
        while i < len(argv):
            if argv[i] != "goal":
                raise SystemExit(f"unknown step {argv[i]!r}")
            goal = HopTo.Goal(x=float(argv[i + 1]), y=float(argv[i + 2]), tolerance=float(argv[i + 3]))
            i += 4
            cancel = False
            while i < len(argv) and argv[i] != "goal":
                word = argv[i]
                if word == "cancel":
                    cancel, i = True, i + 1
                    continue
                if word == "hops":
                    goal.max_hops = int(argv[i + 1])
                elif word in ("method", "aim"):
                    setattr(goal, word, argv[i + 1])
                else:
                    raise SystemExit(f"unknown option {word!r}")
                i += 2
            print(json.dumps(send(client, goal, cancel)), flush=True)
    finally:
        executor.shutdown(timeout_sec=5.0)
        spinner.join(timeout=5.0)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main(sys.argv[1:])
