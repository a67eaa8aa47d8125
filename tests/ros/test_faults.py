"""Faults the stack survives, with the real nodes over DDS on loopback: the controller ended
mid-request (waiting for a hop, or predicting the rest), the simulator killed mid-hop while
/plan_hop waits for it. Each test is bounded in processes and time and ends everything it
started."""

import json
import signal
import subprocess
import time

import pytest
from conftest import wait_for_line
from test_nodes import CLIENT, CONTROLLER, SIMULATOR

pytestmark = pytest.mark.ros


def _plan(processes, env, *args: str) -> subprocess.Popen:
    return processes.start(["python", str(CLIENT), *args], env)


def _started(processes, env, args: list[str], ready: str) -> subprocess.Popen:
    proc = processes.start(args, env)
    wait_for_line(proc, ready)
    return proc


def _ends_cleanly(proc: subprocess.Popen, timeout_s: float = 20.0) -> None:
    """SIGINT ends ``proc`` with exit 0 and no traceback."""
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=timeout_s)
    assert proc.returncode == 0 and "Traceback" not in err, err


# Paced at 500 simulated seconds per wall second, a 2 m plan's two hops take at least 3.2 s of
# wall time (the trial hop 677 s simulated, the real hop 924 s), so a fault sent 1 s after the
# request lands while one runs, however fast the machine integrates (unpaced: ~1.6 s).
PACED = [SIMULATOR, "--ros-args", "-p", "real_time_factor:=500.0"]


def _reply(proc: subprocess.Popen, timeout_s: float = 120.0) -> dict:
    out, err = proc.communicate(timeout=timeout_s)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


BUSY = "another hop is running"   # the simulator still finishing a hop an ended controller left


def test_the_controller_ended_mid_request_answers_exits_0_and_the_simulator_serves_on(ros_env, processes):
    """SIGINT twice (the request is answered, exit 0), then SIGKILL: the simulator, which
    finishes each hop it was given, serves a new controller's plan and hop once it has. A
    request that finds it still busy with the last one is refused as such and asked again."""
    sim = _started(processes, ros_env, PACED, "simulator ready")
    for sig in (signal.SIGINT, signal.SIGINT, signal.SIGKILL):
        deadline = time.monotonic() + 60.0
        while True:
            ctl = _started(processes, ros_env, [CONTROLLER], "controller ready")
            client = _plan(processes, ros_env, "plan", "2", "execute")
            wait_for_line(ctl, "/plan_hop: 2.0 m by paper, executing")
            time.sleep(1.0)                      # a hop of the plan is being simulated
            started = time.monotonic()
            ctl.send_signal(sig)
            _out, err = ctl.communicate(timeout=15.0)
            if sig == signal.SIGKILL:            # no answer comes; the simulator finishes the hop alone
                client.kill()
                client.wait(timeout=10.0)
                break
            assert ctl.returncode == 0 and "Traceback" not in err, err
            assert time.monotonic() - started < 10.0
            reply = _reply(client)
            if BUSY not in reply["reason"] or time.monotonic() > deadline:
                break
        if sig != signal.SIGKILL:
            assert not reply["success"] and reply["reason"] == "the controller is shutting down", reply
    # The simulator is consistent: a new controller plans and executes a hop with it.
    _started(processes, ros_env, [CONTROLLER], "controller ready")
    deadline = time.monotonic() + 60.0
    while True:
        reply = _reply(_plan(processes, ros_env, "plan", "0.5", "execute"), 240.0)
        if BUSY not in reply["reason"] or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    assert reply["success"], reply
    _ends_cleanly(sim)


@pytest.mark.parametrize("workers, bound_s", [(1, 5.0), (2, 15.0)])
def test_the_controller_ended_while_it_predicts_the_rest_answers_at_once(ros_env, processes, workers, bound_s):
    """A rest-aimed plan runs 12 members' hops to rest, 6 s and more for 2 m on flat ground in
    the controller itself (rest_workers 1), 3-4 s on 2 workers: SIGINT while it does is
    answered as a shutdown before the next member's hop (on the workers, their next round),
    not with the plan."""
    _started(processes, ros_env, [SIMULATOR], "simulator ready")
    ctl = _started(processes, ros_env, [CONTROLLER, "--ros-args", "-p", f"rest_workers:={workers}"],
                   "controller ready")
    client = _plan(processes, ros_env, "plan", "2", "using", "model", "aim", "rest")
    wait_for_line(ctl, "predicting the rest by 12 perturbed models", 120.0)
    started = time.monotonic()
    ctl.send_signal(signal.SIGINT)
    reply = _reply(client)
    assert not reply["success"] and reply["reason"] == "the controller is shutting down", reply
    _out, err = ctl.communicate(timeout=15.0)
    assert ctl.returncode == 0 and "Traceback" not in err, err
    assert time.monotonic() - started < bound_s


def test_a_simulator_killed_mid_hop_gives_a_failed_answer_and_a_new_one_is_served(ros_env, processes):
    sim = _started(processes, ros_env, PACED, "simulator ready")
    ctl = _started(processes, ros_env, [CONTROLLER, "--ros-args", "-p", "hop_timeout_s:=8.0"], "controller ready")
    client = _plan(processes, ros_env, "plan", "2", "execute")
    wait_for_line(ctl, "/plan_hop: 2.0 m by paper, executing")
    wait_for_line(sim, "hop 1: ")
    time.sleep(0.3)                          # inside the trial hop, >= 1.35 s of wall time when paced
    sim.kill()
    sim.wait(timeout=10.0)
    started = time.monotonic()
    reply = _reply(client)
    assert not reply["success"] and "hop_timeout_s = 8 s" in reply["reason"], reply
    assert time.monotonic() - started < 15.0
    _started(processes, ros_env, [SIMULATOR], "simulator ready")
    reply = _reply(_plan(processes, ros_env, "plan", "0.5", "execute"), 240.0)
    assert reply["success"], reply
    _ends_cleanly(ctl, 15.0)
