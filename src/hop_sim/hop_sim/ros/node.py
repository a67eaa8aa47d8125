"""What every project node's `main()` does: loopback DDS by default, init, spin, shutdown.

A node whose constructor rejects its parameters (a ``ValueError``, one line naming the
parameter) makes the process print that line and exit with code 2.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from hop_sim.ros.env import default_to_localhost


def reject_unknown_parameters(node) -> None:
    """An override (``-p name:=value`` or a params file) for a parameter the node never
    declared is a typo rclpy would silently ignore; refuse it, naming it."""
    # rclpy keeps the command-line and file overrides in this attribute; it has no public getter.
    unknown = sorted(set(node._parameter_overrides) - set(node._parameters) - {"use_sim_time"})
    if unknown:
        raise ValueError(f"unknown parameter{'s' if len(unknown) > 1 else ''} for node "
                         f"'{node.get_name()}': {', '.join(unknown)}")


def run_node(make_node: Callable[[], object], name: str, args: list[str] | None = None) -> int:
    default_to_localhost()
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    rclpy.init(args=args)
    try:
        node = make_node()
    except ValueError as exc:
        print(f"{name}: {str(exc).splitlines()[0]}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
