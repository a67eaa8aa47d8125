"""`hop doctor`: checks that the ROS 2 stack under this project works, one line per check.

The loopback check measures rather than infers: a child process starts rclpy as the entry
points do (`env.default_to_localhost`) with one node, ``hop_doctor``, for a moment on the
shell's ROS domain, and reports the local address of every socket it holds (`bound_addresses`).
Run as ``python -m hop_sim.ros.doctor``, this module is that child.
"""

import importlib
import ipaddress
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from typing import Callable

import hop_sim
from hop_sim.ros.env import (DISCOVERY_RANGE_VAR, LOOPBACK_RANGES, PROFILES_VAR, default_to_localhost,
                             loopback_opt_out, loopback_profile_in_force)

PROBE_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class Check:
    name: str
    ok: bool
    detail: str


def _rclpy() -> str:
    import rclpy

    return f"rclpy from {os.path.dirname(rclpy.__file__)}"


def _rmw() -> str:
    from rclpy.utilities import get_rmw_implementation_identifier

    rmw = get_rmw_implementation_identifier()
    if rmw != "rmw_fastrtps_cpp":
        raise RuntimeError(f"rmw is {rmw}; the pinned wheels provide rmw_fastrtps_cpp")
    return rmw


def _interfaces() -> str:
    from rclpy.type_support import check_for_type_support

    names = {
        "hop_msgs.msg": ["RoverState", "ContactElement", "ContactArray", "BrakeCommand",
                         "TakeoffEvent", "TouchdownEvent"],
        "hop_msgs.srv": ["PlanHop", "PlaceRover"],
        "hop_msgs.action": ["ExecuteHop", "HopTo"],
        # The standard interfaces the simulator serves and publishes (installed, or built by setup).
        "simulation_interfaces.srv": ["ResetSimulation", "GetSimulationState", "SetSimulationState",
                                      "StepSimulation", "GetEntities", "GetEntityState", "SetEntityState",
                                      "GetSimulatorFeatures"],
        "simulation_interfaces.action": ["SimulateSteps"],
        "tf2_msgs.msg": ["TFMessage"],
    }
    count = 0
    for module_name, types in names.items():
        module = importlib.import_module(module_name)
        for type_name in types:
            check_for_type_support(getattr(module, type_name))
            count += 1
    return f"{count} interfaces (hop_msgs, simulation_interfaces, tf2_msgs) with C type support"


def _loopback() -> str:
    """The discovery range, and the sockets a hop process binds: measured in a child that starts
    rclpy as the entry points do (`env.default_to_localhost`, then one node)."""
    value = os.environ.get(DISCOVERY_RANGE_VAR, "")
    in_force = loopback_profile_in_force(os.environ)
    if value and value not in LOOPBACK_RANGES and not in_force:
        raise RuntimeError(f"{DISCOVERY_RANGE_VAR}={value}: DDS discovery leaves loopback "
                           "(set it to LOCALHOST unless you mean to reach other hosts)")
    opt_out = loopback_opt_out(os.environ)
    bound = _probe_sockets()
    outside = [address for address in bound if not _is_loopback(address)]
    if outside:
        raise RuntimeError(f"DDS sockets bound beyond loopback{f' ({opt_out})' if opt_out else ''}: "
                           f"{', '.join(outside)}")
    discovery = (f"{DISCOVERY_RANGE_VAR}={value}" if value else
                 f"{DISCOVERY_RANGE_VAR} unset in this shell; hop entry points default it to LOCALHOST")
    profile = os.environ[PROFILES_VAR] if in_force else "hop entry points write it"
    return (f"{discovery}; the {len(bound)} DDS sockets of a node all on loopback"
            + ("" if opt_out else f" (Fast DDS profile: {profile})"))


def _is_loopback(address: str) -> bool:
    return ipaddress.ip_address(address.rsplit(":", 1)[0].strip("[]")).is_loopback


def _probe_sockets() -> list[str]:
    hop_sim_root = os.path.dirname(os.path.dirname(hop_sim.__file__))
    path = os.pathsep.join(filter(None, [hop_sim_root, os.environ.get("PYTHONPATH")]))
    try:
        probe = subprocess.run([sys.executable, "-m", __name__], env=dict(os.environ, PYTHONPATH=path),
                               capture_output=True, text=True, timeout=PROBE_TIMEOUT_S,
                               stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise RuntimeError(f"a node did not start within {PROBE_TIMEOUT_S:g} s") from None
    if probe.returncode != 0:
        lines = (probe.stderr.strip() or f"exit code {probe.returncode}").splitlines()
        raise RuntimeError(f"a node did not start: {lines[-1]}")
    return json.loads(probe.stdout)


def bound_addresses(pid: int | str = "self") -> list[str]:
    """The local ``address:port`` of each UDP and TCP socket process ``pid`` holds (Linux
    ``/proc``: the ``socket:[inode]`` links in ``fd/`` matched against ``net/{udp,tcp}{,6}``)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue                        # closed meanwhile
        if target.startswith("socket:["):
            inodes.add(target[len("socket:["):-1])
    found = []
    for table in ("udp", "udp6", "tcp", "tcp6"):
        with open(f"/proc/{pid}/net/{table}") as rows:
            for row in list(rows)[1:]:
                fields = row.split()
                if fields[9] in inodes:
                    found.append(_address(fields[1]))
    return found


def _address(hex_address: str) -> str:
    # /proc/net shows the address as 32-bit words in host (little-endian) order, the port big-endian.
    host, port = hex_address.split(":")
    raw = b"".join(bytes.fromhex(host[i:i + 8])[::-1] for i in range(0, len(host), 8))
    address = ipaddress.ip_address(raw)
    return f"{address}:{int(port, 16)}" if address.version == 4 else f"[{address}]:{int(port, 16)}"


def _probe() -> None:
    """Start rclpy as an entry point does, create a node, print its sockets' addresses (JSON)."""
    default_to_localhost()
    import rclpy

    rclpy.init()
    node = rclpy.create_node("hop_doctor")
    try:
        print(json.dumps(bound_addresses()))
    finally:
        node.destroy_node()
        rclpy.shutdown()


def _domain_id() -> str:
    value = os.environ.get("ROS_DOMAIN_ID", "0")
    if not value.isdigit() or not 0 <= int(value) <= 232:
        raise RuntimeError(f"ROS_DOMAIN_ID={value}: must be an integer in [0, 232]")
    return f"ROS_DOMAIN_ID={value}"


CHECKS: list[tuple[str, Callable[[], str]]] = [
    ("rclpy", _rclpy),
    ("rmw", _rmw),
    ("interfaces", _interfaces),
    ("loopback", _loopback),
    ("domain id", _domain_id),
]


def run_checks() -> list[Check]:
    results = []
    for name, check in CHECKS:
        try:
            results.append(Check(name, True, check()))
        except Exception as exc:  # each failure becomes one line of the report
            message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            results.append(Check(name, False, f"{type(exc).__name__}: {message}"))
    return results


if __name__ == "__main__":
    _probe()
