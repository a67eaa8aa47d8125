"""The simulator as a ROS 2 simulator: the simulation_interfaces standard, stepping while it
integrates, cancel, TF and parameters. Real processes (the colcon-installed simulator, client
processes), real DDS on loopback, each test in its own ROS domain. The standard's clients
(peers/standard_client.py) import no hop_msgs."""

import json
import math
import pathlib

import pytest
from conftest import INSTALL, wait_for_line

from hop_sim import config, scenario

SIMULATOR = str(INSTALL / "hop_sim" / "lib" / "hop_sim" / "simulator")
PEERS = pathlib.Path(__file__).parent / "peers"
G = 1.0e-4      # the default uniform gravity (m/s^2)
STEP = 0.01     # the default step_s (s)

pytestmark = pytest.mark.ros


@pytest.fixture
def simulator(ros_env, processes):
    sim = processes.start([SIMULATOR], ros_env)
    wait_for_line(sim, "simulator ready")
    return ros_env


def _peer(env, processes, script: str, *args: str, timeout_s: float = 240.0) -> dict[str, dict]:
    proc = processes.start(["python", str(PEERS / script), *args], env)
    out, err = proc.communicate(timeout=timeout_s)
    assert proc.returncode == 0, err
    lines = [json.loads(line) for line in out.strip().splitlines()]
    return {line.get("step", str(i)): line for i, line in enumerate(lines)}


def test_a_standard_client_resets_pauses_steps_sets_the_rover_and_plays(simulator, processes):
    s = _peer(simulator, processes, "standard_client.py", "session")
    ok = 1
    assert s["reset"]["result"] == ok and s["pause"]["result"] == ok
    assert s["pause_again"]["result"] == 101          # ALREADY_IN_TARGET_STATE
    assert s["state"]["state"] == 2                   # STATE_PAUSED
    # Five steps at rest: time moves by exactly 5 step_s, one state per step, the rover stays.
    step5 = s["step5"]
    assert step5["result"] == ok and step5["clock"] == pytest.approx(5 * STEP, abs=1e-9)
    assert step5["odom_new"] == 5
    assert step5["entity"]["stamp"] == pytest.approx(5 * STEP, abs=1e-9)
    assert step5["entity"]["position"] == step5["entity_before"]["position"]
    # A state set in the air, at rest, is honoured; ten steps later the rover has fallen
    # g t^2 / 2 and moves at g t (closed-form flight: exact to rounding).
    assert s["set"]["result"] == ok and s["set"]["entity"]["position"] == [0.5, -0.25, 0.3]
    step10 = s["step10"]
    t = 10 * STEP
    assert step10["clock"] == pytest.approx(15 * STEP, abs=1e-9)
    assert step10["entity"]["position"][2] == pytest.approx(0.3 - G * t * t / 2, abs=1e-12)
    assert step10["entity"]["linear"][2] == pytest.approx(-G * t, abs=1e-12)
    assert step10["entity"]["acceleration"][2] == pytest.approx(-G, rel=1e-9)
    assert step10["odom_z"] == step10["entity"]["position"][2] and step10["odom_stamp"] == step10["clock"]
    # Bad requests: the standard's result codes with a message, and the node keeps serving.
    bad = s["bad"]
    assert bad["unknown_entity"]["result"] == 2 and "wheelbarrow" in bad["unknown_entity"]["message"]
    invalid_pose = 101   # SetEntityState.Response.INVALID_POSE
    for case, code, words in (("nan_pose", invalid_pose, "finite"), ("zero_quaternion", invalid_pose, "unit quaternion"),
                              ("other_frame", 4, "'map'"), ("inside_the_ground", invalid_pose, "into the terrain"),
                              ("set_terrain", 4, "static"), ("zero_steps", 4, "steps = 0"),
                              ("bad_scope", 0, "scope 8"), ("bad_state", 4, "42"), ("bad_regex", 4, "regular expression")):
        assert bad[case]["result"] == code and words in bad[case]["message"], (case, bad[case])
    assert bad["entity_after"]["position"][2] == step10["entity"]["position"][2]   # nothing bad applied
    assert s["entities"] == {"step": "entities", "all": ["rover", "terrain"], "rov": ["rover"],
                             "robots": ["rover"], "static": ["terrain"]}
    # Playing: stepping is refused; the rover falls 0.2 m, lands, comes to rest, and time holds.
    played = s["played"]
    assert played["steps_while_playing"]["result"] == 3            # RESULT_INCORRECT_STATE
    fall_s = math.sqrt(2 * 0.2 / G)
    assert played["clock"] > played["clock_before"] + fall_s
    assert played["rested"] is not None and played["rested"]["position"][:2] == pytest.approx([0.5, -0.25], abs=0.01)
    # Stopped: paused and reset, time 0, the rover where the configuration starts it.
    stopped = s["stopped"]
    assert stopped["result"] == ok and stopped["state"] == 0
    assert stopped["entity"]["stamp"] == 0.0 and stopped["entity"]["position"] == step5["entity_before"]["position"]
    features = set(s["features"]["features"])
    assert {10, 11, 20, 21, 22, 24, 25, 26, 31, 32, 33} <= features and not features & {0, 1, 4, 5}


def test_simulate_steps_reports_each_step_and_cancels_promptly(simulator, processes):
    s = _peer(simulator, processes, "standard_client.py", "steps", "20")
    run = s["simulate"]
    assert run["accepted"] and run["status"] == 4 and run["result"] == 1     # SUCCEEDED, RESULT_OK
    # Feedback is a progress report (a late-matched subscription may miss the first ones).
    assert 10 <= len(run["feedback"]) <= 20 and run["feedback"] == sorted(set(run["feedback"]))
    assert set(run["feedback"]) <= set(range(1, 21))
    assert run["clock"] == pytest.approx(run["clock0"] + 20 * STEP, abs=1e-9)
    cancelled = s["cancelled"]
    assert cancelled["status"] == 5 and 0 < cancelled["completed"] < 10_000_000   # CANCELED midway
    assert cancelled["seconds"] < 1.0


def test_tf_carries_the_odometry_pose_and_the_static_frames(simulator, processes):
    s = _peer(simulator, processes, "standard_client.py", "tf")
    tf = s["tf"]
    assert tf["pairs"] >= 3 and tf["worst"] == 0.0
    assert tf["frames"] == [["terrain", "base_link"]] and tf["odom_frames"] == ["terrain", "base_link"]
    assert tf["static"] == [["base_link", f"flywheel_{side}{axis}"] for side, axis in
                            (("n", "x"), ("n", "y"), ("n", "z"), ("p", "x"), ("p", "y"), ("p", "z"))] + \
        [["base_link", "hull"]]


def test_a_whole_hop_streams_while_it_is_integrated_with_todays_events(simulator, processes):
    # The whole flat-ground hop to rest: 1349 s simulated, ~1.5 s to integrate. Streamed, the
    # first state arrives within a tenth of the time the result (which needs the whole
    # integration) takes; a hop computed whole first would show nothing before it. How many
    # states arrive ahead of the result is this Python subscriber's speed against the
    # integrator's, not the simulator's: 311 to 1157 of 1300-1700 in runs on this machine, so
    # only that some do is asserted.
    (live,) = _peer(simulator, processes, "hop_client.py", "live").values()
    assert live["success"] and live["status"] == 4, live["message"]
    assert live["first_state_s"] < 0.1 * live["result_s"], live
    assert live["states"] > 1000 and live["states_before_result"] > 0, live
    reference = scenario.build(config.load()).run("rest")
    assert live["takeoff"]["v_h"] == pytest.approx(reference.takeoff.v_h_m_s, abs=1e-9)
    assert live["takeoff"]["theta_h"] == pytest.approx(reference.takeoff.theta_h_rad, abs=1e-9)
    assert live["takeoff"]["t"] == pytest.approx(reference.takeoff.time_s, abs=1e-9)
    assert live["touchdown"]["distance"] == pytest.approx(reference.touchdown.distance_m, abs=1e-9)
    assert live["touchdown"]["t"] == pytest.approx(reference.touchdown.time_s, abs=1e-9)
    assert live["settled"]["t"] == pytest.approx(reference.settled.time_s, abs=1e-9)
    assert live["settled"]["bounces"] == reference.bounces
    assert live["sim_span"][1] == pytest.approx(reference.final_time_s, abs=1e-9)


def test_a_hop_cancelled_halfway_stops_there_and_the_next_hop_runs(simulator, processes):
    (c,) = _peer(simulator, processes, "hop_client.py", "cancel", "600").values()
    assert c["reset_during_hop"]["result"] == c["reset_during_hop"]["incorrect_state"]
    assert "cancel it" in c["reset_during_hop"]["message"]
    assert c["cancel_accepted"] and c["cancelled_status"] == 5         # CANCELED
    assert c["cancel_result_s"] < 0.25
    assert c["message"].startswith("cancelled at t = ")
    # Stopped where it was (velocity zero at the cancel), then the next hop is accepted and runs.
    cancelled_at = float(c["message"].split("= ")[1].split(" s")[0])
    assert c["after_cancel"]["t"] >= cancelled_at - 1e-9 and cancelled_at > 600
    assert c["next"]["accepted"] and c["next"]["success"] and c["next"]["v_h"] > 0, c["next"]


def test_a_state_set_mid_flight_is_honoured_and_ends_the_hop(simulator, processes):
    (c,) = _peer(simulator, processes, "hop_client.py", "set").values()
    assert c["set"]["result"] == 1, c["set"]["message"]
    assert c["right_after"]["position"] == [3.0, 1.0, 0.5] and c["right_after"]["vx"] == 0.01
    # 100 steps of 0.01 s later it has flown 1 s from there: x + 0.01 m, z - g/2, vz = -g.
    stepped = c["stepped"]
    assert stepped["t"] == pytest.approx(c["right_after"]["t"] + 1.0, abs=2e-9)   # stamps are in ns
    assert stepped["position"] == pytest.approx([3.01, 1.0, 0.5 - G / 2], abs=1e-12)
    assert stepped["vz"] == pytest.approx(-G, abs=1e-12)
    # The hop took off, then ended where its state was replaced (aborted, saying why).
    assert c["hop"]["status"] == 6 and not c["hop"]["success"] and c["hop"]["v_h"] > 0   # ABORTED
    assert "SetEntityState" in c["hop"]["message"]
    # From the state set the rover flew on (+x at 0.01 m/s), landed and came to rest on the ground.
    rest = c["rest"]
    assert rest is not None and rest["t"] > c["right_after"]["t"]
    assert rest["position"][0] > 3.0 and rest["position"][2] == pytest.approx(0.1, abs=2e-3)


def test_parameters_describe_themselves_and_take_effect_or_are_refused(simulator, processes):
    s = _peer(simulator, processes, "standard_client.py", "params")
    p = s["params"]
    d = p["descriptors"]
    assert set(config.DEFAULTS) <= set(d)
    assert all(d[k]["description"] for k in d if k != "use_sim_time")
    assert all(d[k]["read_only"] for k in config.DEFAULTS) and d["config_file"]["read_only"]
    assert d["contact.poisson_ratio"]["range"] == [0.0, 0.5] and d["integrator.rtol"]["range"] == [1e-14, 1e-3]
    assert not d["real_time_factor"]["read_only"] and d["real_time_factor"]["range"][0] == 0.0
    assert p["set_rtf"] == {"successful": True, "reason": ""}
    assert not p["set_negative_rtf"]["successful"] and p["set_negative_rtf"]["reason"]
    assert p["set_step"]["successful"]
    assert not p["set_read_only"]["successful"] and "read-only" in p["set_read_only"]["reason"]
    assert s["stepped"]["advanced"] == pytest.approx(4 * 0.02, abs=1e-9)
