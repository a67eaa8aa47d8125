"""Test harness: DDS on loopback, a ROS domain of its own per test, every started process ended.

Every test process inherits ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST from here. Tests that start
ROS processes take the `ros_env` fixture (a fresh ROS_DOMAIN_ID each) and start them through
`processes`, which ends them (SIGINT, then SIGTERM, then SIGKILL to the process group) at
teardown whatever the outcome.
"""

import itertools
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

ROOT = pathlib.Path(__file__).resolve().parents[1]
INSTALL = ROOT / "ros2_ws" / "install"

# Domain ids 1..100, offset by the pid so two suites on one machine rarely collide.
_domain_ids = itertools.count(os.getpid() % 50)


def _next_domain_id() -> int:
    return 1 + next(_domain_ids) % 100


@pytest.fixture
def ros_env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(_next_domain_id())
    env["PYTHONUNBUFFERED"] = "1"
    return env


class ProcessGroup:
    """Starts subprocesses in their own sessions and ends all of them on `close()`."""

    def __init__(self) -> None:
        self._procs: list[subprocess.Popen] = []

    def start(self, args: list[str], env: dict[str, str], **kwargs) -> subprocess.Popen:
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.PIPE)
        kwargs.setdefault("text", True)
        proc = subprocess.Popen(args, env=env, start_new_session=True, **kwargs)
        self._procs.append(proc)
        return proc

    def close(self) -> None:
        for sig, wait_s in ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            alive = [p for p in self._procs if p.poll() is None]
            for p in alive:
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    pass
            for p in alive:
                try:
                    p.wait(timeout=wait_s)
                except subprocess.TimeoutExpired:
                    pass
        for p in self._procs:
            for stream in (p.stdout, p.stderr):
                if stream is not None:
                    stream.close()


def wait_for_line(proc: subprocess.Popen, word: str, timeout_s: float = 30.0) -> str:
    """Read ``proc``'s stderr until a line contains ``word`` (a node's "ready" log line); that line."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if word in line:
            return line
        if not line and proc.poll() is not None:
            raise AssertionError(f"process exited with {proc.returncode} before '{word}'")
    raise AssertionError(f"no '{word}' within {timeout_s} s")


@pytest.fixture
def processes():
    group = ProcessGroup()
    try:
        yield group
    finally:
        group.close()


@pytest.fixture(scope="session")
def python() -> str:
    return sys.executable
