"""Soak: many /plan_hop requests with execute against the installed simulator and controller,
watching the nodes' memory, threads and open files.

    source .venv/bin/activate && source ros2_ws/install/setup.bash
    python benchmarks/soak_plan_hop.py [--requests 300] [--every 25]

Starts the simulator and the controller in their own processes (a ROS domain of its own,
loopback), then sends ``--requests`` requests one after the other from this process: targets
cycling through 0.3, 0.6 and 1.0 m with ``execute`` (each one hop, the first with its trial
hop; ``/plan_hop`` waits for the first touchdown). Every ``--every`` requests, and at the end,
it reads each node's resident memory (VmRSS), thread count and open file descriptors from
/proc. Prints one JSON line per sample and a last line with the first and last samples, the
growth per 100 requests after the first sample, and the failed requests. Both nodes are ended
with SIGINT; their exit codes are in the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
SIMULATOR = ROOT / "ros2_ws" / "install" / "hop_sim" / "lib" / "hop_sim" / "simulator"
CONTROLLER = ROOT / "ros2_ws" / "install" / "hop_control" / "lib" / "hop_control" / "controller"
TARGETS_M = (0.3, 0.6, 1.0)


def usage(pid: int) -> dict:
    """Resident memory (MB), threads and open descriptors of process ``pid``."""
    status = pathlib.Path(f"/proc/{pid}/status").read_text().splitlines()
    fields = dict(line.split(":", 1) for line in status if ":" in line)
    return {"rss_mb": int(fields["VmRSS"].split()[0]) / 1024.0, "threads": int(fields["Threads"]),
            "fds": len(os.listdir(f"/proc/{pid}/fd"))}


def wait_ready(proc: subprocess.Popen, word: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if word in line:
            return
        if not line and proc.poll() is not None:
            raise SystemExit(f"{proc.args[0]} exited with {proc.returncode} before '{word}'")
    raise SystemExit(f"no '{word}' within {timeout_s} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=300)
    parser.add_argument("--every", type=int, default=25)
    args = parser.parse_args()
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": str(60 + os.getpid() % 30)}
    os.environ.update(env)
    nodes = {}
    for name, exe, word in (("simulator", SIMULATOR, "simulator ready"), ("controller", CONTROLLER, "controller ready")):
        nodes[name] = subprocess.Popen([str(exe)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                       text=True, start_new_session=True)
        wait_ready(nodes[name], word)
        # The rest of its log is not read: keep the pipe from filling.
        nodes[name].stderr.close()
    from hop_sim.ros.env import default_to_localhost

    default_to_localhost()
    import rclpy
    from hop_msgs.srv import PlanHop
    from rclpy.node import Node

    rclpy.init()
    node = Node("soak_client")
    client = node.create_client(PlanHop, "/plan_hop")
    client.wait_for_service(timeout_sec=30.0)
    samples, failed = [], []
    started = time.monotonic()

    def sample(done: int) -> None:
        row = {"requests": done, "wall_s": round(time.monotonic() - started, 1),
               **{name: usage(proc.pid) for name, proc in nodes.items()}}
        samples.append(row)
        print(json.dumps(row), flush=True)

    try:
        sample(0)
        for k in range(args.requests):
            future = client.call_async(PlanHop.Request(target_distance=TARGETS_M[k % len(TARGETS_M)], execute=True))
            rclpy.spin_until_future_complete(node, future, timeout_sec=300.0)
            reply = future.result()
            if reply is None or not reply.success:
                failed.append({"request": k, "reason": "no answer" if reply is None else reply.reason})
            if (k + 1) % args.every == 0 or k + 1 == args.requests:
                sample(k + 1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        codes = {}
        for name, proc in nodes.items():
            proc.send_signal(signal.SIGINT)
            try:
                codes[name] = proc.wait(timeout=20.0)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                codes[name] = "killed"
    first, last = samples[1] if len(samples) > 2 else samples[0], samples[-1]
    span = max(last["requests"] - first["requests"], 1)
    growth = {name: {key: round(100.0 * (last[name][key] - first[name][key]) / span, 3) for key in first[name]}
              for name in nodes}
    print(json.dumps({"requests": args.requests, "failed": failed, "first": samples[0], "last": last,
                      "growth_per_100_requests_after_first_sample": growth, "exit_codes": codes}), flush=True)
    return 0 if not failed else 1


if __name__ == "__main__":
    sys.exit(main())
