"""What every project node's `main()` does: loopback DDS by default, init, spin, shutdown.

A node whose constructor rejects its parameters (a ``ValueError``, one line naming the
parameter) makes the process print that line and exit with code 2.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence

from hop_sim.ros.env import default_to_localhost


def reject_unknown_parameters(node) -> None:
    """An override (``-p name:=value`` or a params file) for a parameter the node never
    declared is a typo rclpy would silently ignore; refuse it, naming it."""
    # rclpy keeps the command-line and file overrides in this attribute; it has no public getter.
    unknown = sorted(set(node._parameter_overrides) - set(node._parameters) - {"use_sim_time"})
    if unknown:
        raise ValueError(f"unknown parameter{'s' if len(unknown) > 1 else ''} for node "
                         f"'{node.get_name()}': {', '.join(unknown)}")


# How long a stopping node keeps spinning for the answers of its last callbacks (s), and at
# most how long before that it waits for a request it is still serving (its ``busy()``).
DRAIN_S = 1.0
BUSY_DRAIN_S = 10.0


def run_node(make_node: Callable[[], object], name: str, args: list[str] | None = None) -> int:
    """Build the node and spin it (four threads) until SIGINT / SIGTERM, then end it in order:
    the node's ``stopping`` event (when it has one) is set, so callbacks that wait (a service
    waiting for a hop) answer at once while the context is still valid; the node spins while
    its ``busy()`` (when it has one) says a request is still being served, up to
    ``BUSY_DRAIN_S``, then ``DRAIN_S`` longer for the answers to go out; the executor finishes
    its callbacks; the node is destroyed; rclpy shut down. Returns 0, or 2 when the node's
    constructor refused its parameters."""
    default_to_localhost()
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        node = make_node()
    except ValueError as exc:
        print(f"{name}: {str(exc).splitlines()[0]}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        stopping = getattr(node, "stopping", None)
        if stopping is not None:
            stopping.set()
            # Spin a moment longer: the answers of the callbacks that now give up go out, and
            # DDS delivers them before the node is gone.
            busy = getattr(node, "busy", lambda: False)
            busy_until = time.monotonic() + BUSY_DRAIN_S
            while busy() and time.monotonic() < busy_until:
                executor.spin_once(timeout_sec=0.05)
            drain_until = time.monotonic() + DRAIN_S
            while time.monotonic() < drain_until:
                executor.spin_once(timeout_sec=0.05)
        executor.shutdown(timeout_sec=10.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def spin_until_signal(build: Callable[[], object], ros_args: Sequence[str] | None,
                      finish: Callable[[object, object], None] | None = None,
                      close: Callable[[object], None] | None = None) -> None:
    """rclpy with the process's own SIGINT / SIGTERM handling, until one of them: the context
    outlives the signal, so what DDS has already delivered can still be handled
    (``finish(executor, built)``). ``build()`` makes the object whose ``node`` is spun;
    ``close(built)`` runs at the end whatever happened, with a second signal ignored (Ctrl-C
    twice, or one sent to the process and to its group, must not cut it short); then rclpy is
    shut down."""
    default_to_localhost()
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    built = None
    stop = threading.Event()
    rclpy.init(args=list(ros_args) if ros_args is not None else None,
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        built = build()
        executor = SingleThreadedExecutor()
        executor.add_node(built.node)
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        if finish is not None:
            finish(executor, built)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        try:
            if built is not None and close is not None:
                close(built)
        finally:
            if rclpy.ok():
                rclpy.shutdown()
