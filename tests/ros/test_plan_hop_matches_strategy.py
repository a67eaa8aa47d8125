"""/plan_hop through the real simulator and controller processes gives the beta and k that the
in-process strategy (``hop_sim.control.strategy``, what the studies run) computes from the same
start: the node is a thin shell over the studies' code.

The node's trial hop goes through the simulator's action, which follows it to rest; the node
then plans from where the trial settled, along the direction the rover can hop from there. The
in-process side reproduces that: the trial from ``start_state()`` (followed to take-off, as
``strategy.trial`` does for the studies), the same hop followed to rest for the settled state
that shooting flies from and its direction, and ``strategy.plan`` with the controller's default
``Settings``.
"""

import json
import pathlib

import pytest
from conftest import INSTALL, wait_for_line

from hop_sim import config, scenario
from hop_sim.control import strategy
from hop_sim.control.settings import Settings

SIMULATOR = str(INSTALL / "hop_sim" / "lib" / "hop_sim" / "simulator")
CONTROLLER = str(INSTALL / "hop_control" / "lib" / "hop_control" / "controller")
CLIENT = pathlib.Path(__file__).parent / "peers" / "plan_hop_client.py"
REL = 1e-9

pytestmark = pytest.mark.ros


def _ros_args(parameters: dict) -> list[str]:
    return ["--ros-args", *(arg for key, value in parameters.items() for arg in ("-p", f"{key}:={value}"))]


def _through_the_nodes(ros_env, processes, overrides: dict, controller: dict, target_m: float) -> tuple[dict, dict]:
    """The controller's answers for ``target_m`` by shooting (the first request: it makes the
    trial hop and plans from where the trial settled) and by the paper's eq. 31 (the same
    calibration), neither executed."""
    sim = processes.start([SIMULATOR, *_ros_args(overrides)], ros_env)
    wait_for_line(sim, "simulator ready", 180.0)
    ctl = processes.start([CONTROLLER, *_ros_args(controller)], ros_env)
    wait_for_line(ctl, "controller ready", 60.0)
    client = processes.start(["python", str(CLIENT), "plan", str(target_m), "using", "shooting",
                              "plan", str(target_m), "using", "paper"], ros_env)
    out, err = client.communicate(timeout=600)
    assert client.returncode == 0, err
    shooting, paper = (json.loads(line) for line in out.strip().splitlines())
    assert shooting["success"] and paper["success"], (shooting["reason"], paper["reason"])
    assert shooting["trial_hop_performed"] and not paper["trial_hop_performed"]
    return shooting, paper


def _in_process(overrides: dict, controller: dict, target_m: float):
    """The strategy's calibration, the planned heading from the start, and the plans by
    shooting from where the trial came to rest and by eq. 31, with the same start and settings."""
    built = scenario.build(config.merge(overrides))
    sim, state, settings = built.simulation, built.start_state(), Settings(**controller)
    pair, sign, heading = strategy.direction(0.0, state)
    cal, trial = strategy.trial(sim, state, pair, sign, settings)
    to_rest = strategy.run_hop(sim, state, pair, sign, settings.beta_trial_rad_s2, settings, "rest").result
    # Followed to rest, contact is integrated in pieces of at most hop.settle_time_s: the same
    # take-off to the integrator's precision, not bit for bit (measured on flat ground: v_h
    # 1.6e-12 relative), which is the node's trial against the study's.
    assert to_rest.takeoff.v_h_m_s == pytest.approx(trial.result.takeoff.v_h_m_s, rel=REL)
    settled_xy = to_rest.settled.position_m[:2]
    # The real hop leaves from where the trial came to rest, along the hop direction that the
    # rover, on whichever face the trial left it, can take nearest the request (the node chooses
    # again there).
    _pair, _sign, heading = strategy.direction(0.0, to_rest.final_state)
    shooting = strategy.plan("shooting", target_m, cal, sim.gravity, settings, heading, settled_xy)
    paper = strategy.plan("paper", target_m, cal, sim.gravity, settings, heading, settled_xy)
    return cal, heading, shooting, paper


def _assert_same(reply: dict, cal, plan) -> None:
    assert reply["k"] == pytest.approx(cal.k_m_s, rel=REL)
    assert reply["beta"] == pytest.approx(plan.beta_rad_s2, rel=REL)
    assert reply["predicted_v_h"] == pytest.approx(plan.v_h_m_s, rel=REL)
    assert reply["predicted_theta_h"] == pytest.approx(plan.theta_h_rad, rel=REL)
    assert reply["predicted_flight_time"] == pytest.approx(plan.flight_time_s, rel=REL)


@pytest.mark.parametrize("overrides, controller, target_m", [
    ({}, {}, 1.0),
    # The trial rolls and bounces on these rocks to rest about 1.1 m from its take-off: a wider
    # calibration radius keeps the trial's calibration for the second request.
    ({"terrain.preset": "rocks_11_12cm", "start.x_m": 0.3, "start.y_m": -0.2}, {"calibration_radius_m": 5.0}, 0.5),
], ids=["flat", "rocks_11_12cm"])
def test_plan_hop_through_the_nodes_gives_the_in_process_strategys_beta_and_k(ros_env, processes, overrides,
                                                                               controller, target_m):
    shooting, paper = _through_the_nodes(ros_env, processes, overrides, controller, target_m)
    cal, heading, shot, eq31 = _in_process(overrides, controller, target_m)
    _assert_same(shooting, cal, shot)
    _assert_same(paper, cal, eq31)
    # The first request reads the start pose the simulator latched; the second reads whichever
    # /rover/state the node last received after the trial, and eq. 31 does not use the heading.
    assert shooting["planned_heading"] == pytest.approx(heading, rel=REL, abs=1e-12)
