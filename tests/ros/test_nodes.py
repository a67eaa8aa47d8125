"""Simulator and controller as separate processes over DDS: /plan_hop end to end, bad requests,
late subscribers. No mocked ROS: the colcon-installed executables, real rclpy, Fast DDS on
loopback, each test in its own ROS domain."""

import json
import math
import pathlib
import subprocess
import time

import numpy as np
import pytest
from conftest import INSTALL, wait_for_line

from hop_sim import config

SIMULATOR = str(INSTALL / "hop_sim" / "lib" / "hop_sim" / "simulator")
CONTROLLER = str(INSTALL / "hop_control" / "lib" / "hop_control" / "controller")
CLIENT = pathlib.Path(__file__).parent / "peers" / "plan_hop_client.py"
STANDARD_CLIENT = pathlib.Path(__file__).parent / "peers" / "standard_client.py"

pytestmark = pytest.mark.ros


@pytest.fixture
def stack(ros_env, processes):
    sim = processes.start([SIMULATOR], ros_env)
    wait_for_line(sim, "simulator ready")
    ctl = processes.start([CONTROLLER], ros_env)
    wait_for_line(ctl, "controller ready")
    return ros_env


def _client(env, processes, *args: str, timeout_s: float = 240.0) -> list[dict]:
    proc = processes.start(["python", str(CLIENT), *args], env)
    out, err = proc.communicate(timeout=timeout_s)
    assert proc.returncode == 0, err
    return [json.loads(line) for line in out.strip().splitlines()]


def test_plan_hop_calibrates_with_a_trial_hop_and_lands_near_the_target(stack, processes):
    # Flat ground, uniform gravity: the real hop's first touchdown lands within 5% of the
    # target (measured: 1.917 m for 2 m; the residual is eq. 31 ignoring that the centre of
    # mass lands lower than it took off, and v_h not being exactly linear in beta).
    first, second = _client(stack, processes, "plan", "2.0", "execute", "plan", "1.0")
    assert first["success"], first["reason"]
    assert first["trial_hop_performed"]
    assert first["k"] == pytest.approx(0.0324 / 104.72, rel=0.05)
    assert math.degrees(first["predicted_theta_h"]) == pytest.approx(math.degrees(math.atan2(1, 0.45)), abs=0.2)
    assert first["beta"] == pytest.approx(first["predicted_v_h"] / first["k"], rel=1e-12)
    assert first["achieved_distance"] == pytest.approx(2.0, rel=0.05)
    # The rover now rests ~2 m away, outside the 1 m calibration radius: a new trial hop.
    assert second["success"] and second["trial_hop_performed"]
    assert second["achieved_distance"] == "nan"  # not executed


def test_the_shooting_method_gives_eq_31s_beta_in_uniform_gravity(stack, processes):
    # Same calibration (the second request makes no trial hop), flat ground, uniform gravity:
    # the integrated flight is eq. 31's parabola, so the two methods agree to the integrator's
    # precision (measured: 1e-14 relative).
    paper, shooting = _client(stack, processes, "plan", "2.0", "plan", "2.0", "using", "shooting")
    assert paper["success"] and shooting["success"], (paper["reason"], shooting["reason"])
    assert paper["trial_hop_performed"] and not shooting["trial_hop_performed"]
    assert shooting["beta"] == pytest.approx(paper["beta"], rel=1e-9)
    assert shooting["predicted_flight_time"] == pytest.approx(paper["predicted_flight_time"], rel=1e-9)
    assert shooting["k"] == paper["k"]
    assert shooting["planned_heading"] == pytest.approx(paper["planned_heading"], abs=1e-9)


def test_the_model_method_predicts_the_hop_and_lands_on_the_target(stack, processes):
    # Flat ground: the controller's model (its default configuration, which is the simulator's)
    # simulates candidate hops from the rover's state after the trial and picks the beta whose
    # first touchdown is at the target; the simulator's real hop lands there. Within 1 %, where
    # the paper's method is ~5 % short (the test above).
    (plan,) = _client(stack, processes, "plan", "2.0", "execute", "using", "model")
    assert plan["success"], plan["reason"]
    assert plan["trial_hop_performed"]
    assert plan["achieved_distance"] == pytest.approx(2.0, rel=0.01)
    assert plan["beta"] == pytest.approx(plan["predicted_v_h"] / plan["k"], rel=0.2)


def test_aimed_at_the_rest_point_the_model_predicts_it_with_a_band(stack, processes):
    # Flat ground, 1 m to the rest point: the plan's ensemble (12 perturbed models, each
    # corrected by the trial) predicts a median rest point and a 5-95 % band of its distance;
    # the executed hop reports where it came to rest (and its first touchdown, nearer than the
    # target). A touchdown-aimed plan predicts no rest,
    # and aim "rest" with a planner that has no model of the hop is refused before any hop.
    rest, touchdown, refused, bogus = _client(stack, processes, "plan", "1.0", "execute", "using", "model", "aim", "rest",
                                              "plan", "1.0", "using", "model", "plan", "1.0", "aim", "rest",
                                              "plan", "1.0", "using", "model", "aim", "roll")
    assert rest["success"], rest["reason"]
    low, high = rest["predicted_rest_band"]
    assert 0.0 < low < rest["predicted_rest_distance"] < high
    assert rest["predicted_rest_distance"] == pytest.approx(1.0, rel=0.35)
    assert math.isfinite(rest["predicted_rest"][0]) and math.isfinite(rest["predicted_rest"][1])
    # Where the real hop rests is one draw of what the band describes (how often it falls inside
    # is measured by the control study's model_rest runs, not by one hop).
    assert rest["achieved_rest_distance"] != "nan" and rest["achieved_rest_distance"] > 0.0
    assert rest["achieved_distance"] < 1.0
    assert touchdown["success"] and touchdown["predicted_rest_distance"] == "nan"
    assert not refused["success"] and "aim = 'rest' needs method = 'model'" in refused["reason"]
    assert not bogus["success"] and "aim = 'roll': must be touchdown or rest" in bogus["reason"]


def test_a_plan_with_an_ensemble_reports_its_band_and_a_bad_size_is_refused(stack, processes):
    # Flat ground, 1 m: 8 perturbed models (Young's modulus, damping, v_eps, rtol, tilt), each
    # corrected by the trial, at the planned beta to the first touchdown (strategy.prediction_band;
    # 8 members cost about 0.2 s on flat ground). The model's own distance for the paper's plan
    # is a few % short of the target (eq. 31's flat-ground parabola); for the model's plan it is
    # the target. The default request (ensemble 0) computes no band; 1 and 65 are refused.
    paper, model, default, one, many = _client(stack, processes, "plan", "1.0", "ensemble", "8",
                                               "plan", "1.0", "using", "model", "ensemble", "8", "plan", "1.0",
                                               "plan", "1.0", "ensemble", "1", "plan", "1.0", "ensemble", "65")
    for reply in (paper, model):
        assert reply["success"], reply["reason"]
        for name in ("distance", "v_h", "theta_h"):
            low, high = reply[f"predicted_{name}_band"]
            assert math.isfinite(low) and math.isfinite(high) and low <= high, (name, low, high)
        low, high = reply["predicted_distance_band"]
        assert low <= reply["predicted_distance"] <= high
        assert reply["predicted_distance"] == pytest.approx(1.0, rel=0.1) and high - low < 0.15
        # The plan starts where the trial came to rest: settled by the simulator's test, still
        # rocking (4e-4 rad/s), which the members' contact answers each its way; so v_h's band is
        # wider than from a true rest (measured: -1.8 .. +2.6 % of eq. 31's v_h; from rest
        # +-0.5 %, tests/control/test_prediction_band.py), theta_h's within 0.3 deg.
        low, high = reply["predicted_v_h_band"]
        assert low == pytest.approx(reply["predicted_v_h"], rel=0.05) and high == pytest.approx(low, rel=0.06)
        low, high = reply["predicted_theta_h_band"]
        assert abs(low - reply["predicted_theta_h"]) < math.radians(0.5) and high - low < math.radians(0.5)
    assert paper["trial_hop_performed"] and not model["trial_hop_performed"]
    assert model["predicted_distance"] == pytest.approx(1.0, rel=0.01)
    assert default["success"] and default["predicted_distance"] == "nan"
    assert all(default[f"predicted_{name}_band"] == ["nan", "nan"] for name in ("distance", "v_h", "theta_h"))
    for bad, size in ((one, 1), (many, 65)):
        assert not bad["success"] and bad["reason"] == f"ensemble = {size}: must be 0 (no band) or 2 .. 64 members"
        assert bad["predicted_distance"] == "nan" and bad["predicted_v_h_band"] == ["nan", "nan"]


def test_bad_requests_answer_false_with_a_reason_and_the_node_keeps_serving(stack, processes):
    replies = _client(stack, processes, "plan", "-1", "plan", "nan", "plan", "inf", "plan", "1e9",
                      "method", "bogus", "plan", "5e-324", "plan", "0.5")
    bad, good = replies[:-1], replies[-1]
    assert [r["success"] for r in bad] == [False] * 6
    assert "must be a finite number > 0" in bad[0]["reason"]
    assert "must be a finite number > 0" in bad[1]["reason"]
    assert "must be a finite number > 0" in bad[2]["reason"]
    assert "exceeds beta_max" in bad[3]["reason"]
    assert "available methods" in bad[4]["reason"]
    assert "too short for a hop" in bad[5]["reason"]
    assert good["success"], good["reason"]


def test_a_subscriber_that_starts_after_a_takeoff_still_receives_it(stack, processes):
    (reply,) = _client(stack, processes, "plan", "0.5", "execute")
    assert reply["success"], reply["reason"]
    (late,) = _client(stack, processes, "takeoffs")
    assert late["count"] >= 2  # the trial hop's and the real hop's, published before it joined
    assert late["v_h"][-1] > 0.0 and late["hop_ids"] == sorted(late["hop_ids"])


def test_the_simulator_serves_its_names_with_reliable_streams_and_latched_events(ros_env, processes):
    sim = processes.start([SIMULATOR], ros_env)
    wait_for_line(sim, "simulator ready")
    (graph,) = _client(ros_env, processes, "graph")
    stream, latched = [["reliable", "volatile"]], [["reliable", "transient_local"]]
    assert graph["publishers"] == {
        "/clock": stream, "/rover/state": latched, "/rover/odom": stream,
        "/rover/contacts": stream, "/rover/marker": latched, "/hop/takeoff": latched,
        "/hop/touchdown": latched, "/terrain/markers": latched}
    assert {"/simulator/place_rover", "/simulator/execute_hop/_action/send_goal"} <= set(
        graph["services"])


@pytest.mark.parametrize("exe, args, message", [
    (SIMULATOR, ["-p", "contact.frictoin_mu:=0.3"], "simulator: unknown parameter for node 'simulator': contact.frictoin_mu"),
    (SIMULATOR, ["-p", "contact.poisson_ratio:=0.7"], "simulator: contact.poisson_ratio = 0.7: must be in (0, 0.5)"),
    (SIMULATOR, ["-p", "terrain.preset:=moon"], "simulator: terrain.preset = 'moon'"),
    (CONTROLLER, ["-p", "beta_trail:=3.0"], "controller: unknown parameter for node 'controller': beta_trail"),
    (CONTROLLER, ["-p", "g_m_s2:=-1.0"], "controller: g_m_s2 = -1.0: must be a finite number > 0"),
    (CONTROLLER, ["-p", "gravity.model:=point_mass", "-p", "gravity.body:=vesta"],
     "controller: gravity.body = 'vesta': must be none, kamooalewa, ryugu, bennu"),
    (CONTROLLER, ["-p", "model_config:=/nonexistent.yaml"],
     "controller: model_config = '/nonexistent.yaml': /nonexistent.yaml: cannot read"),
    (CONTROLLER, ["-p", "rest_workers:=-2"], "controller: rest_workers = -2: must be an integer >= 0"),
])
def test_a_bad_parameter_at_start_is_one_line_naming_it_and_a_non_zero_exit(ros_env, processes, exe, args, message):
    proc = processes.start([exe, "--ros-args", *args], ros_env)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1 and lines[0].startswith(message), err


def test_hop_demo_plans_executes_records_and_replays(ros_env, processes, tmp_path):
    hop = str(INSTALL / "hop_sim" / "lib" / "hop_sim" / "hop")
    proc = processes.start([hop, "demo", "--out", str(tmp_path), "--json"], ros_env)
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["success"] and summary["trial_hop_performed"]
    assert summary["achieved_distance_m"] == pytest.approx(2.0, rel=0.05)
    assert summary["recording"] == str(tmp_path / "demo.mcap") and (tmp_path / "demo.mcap").is_file()
    assert summary["recording_closed_cleanly"] and summary["recorded_takeoffs"] == 2
    assert summary["replayed_messages"] == summary["recording_messages"] > 1000
    _check_demo_recording(tmp_path / "demo.mcap", ros_env, processes, hop)


def _read(path: pathlib.Path) -> dict[str, list]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    found: dict[str, list] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for connection, _log_ns, raw in reader.messages():
            found.setdefault(connection.topic, []).append(reader.deserialize(raw, connection.msgtype))
    return found


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _check_demo_scene(bag: dict[str, list]) -> None:
    """The recorder drew the scene with no view running: a contact marker set per contact set,
    the cells filled (both windings) with the published cells' area, a trail segment per
    recorded state that moved, the wheels at the simulator's diameter."""
    contacts, drawn = bag["/rover/contacts"], bag["/rover/contact_markers"]
    assert len(drawn) == len(contacts) > 100
    for c, d in zip(contacts, drawn):
        filled = [m for m in d.markers if m.ns == "contact_elements" and m.id == 0 and m.action == 0]
        if not c.elements:
            assert not filled
            continue
        assert all(len(e.cell) >= 3 for e in c.elements)
        p = np.array([[q.x, q.y, q.z] for q in filled[0].points]).reshape(-1, 3, 3)
        area = 0.25 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
        assert area == pytest.approx(sum(e.area for e in c.elements), rel=1e-9)
    moved = sum(1 for a, b in zip(bag["/rover/state"], bag["/rover/state"][1:])
                if (a.pose.position.x, a.pose.position.y, a.pose.position.z)
                != (b.pose.position.x, b.pose.position.y, b.pose.position.z))
    assert len(bag["/rover/trail"]) == moved      # drawn from the states the recorder received
    assert {m.scale.x for w in bag["/rover/wheels"] for m in w.markers} == {config.DEFAULTS["rover.flywheels.diameter_m"]}


def _check_demo_recording(path: pathlib.Path, ros_env, processes, hop: str) -> None:
    """The demo's recording, read with rosbags: the trial hop's and the real hop's events are the
    in-process simulation's (the real hop starts where the trial settled), to 1e-9; /tf holds
    terrain -> base_link at every state, /tf_static the rover's frames; a replay republishes /tf."""
    from hop_sim import scenario
    from hop_sim.model.flywheel import BrakeCommand

    bag = _read(path)
    takeoffs, touchdowns = bag["/hop/takeoff"], bag["/hop/touchdown"]
    assert len(takeoffs) == 2 and len(touchdowns) == 4
    sc = scenario.build(config.load())
    y, t = sc.start_state(), 0.0
    for takeoff, (first, settled) in zip(takeoffs, (touchdowns[0:2], touchdowns[2:4])):
        c = takeoff.command
        brake = BrakeCommand(pair=c.wheel_pair, omega_f0_rad_s=c.omega_f0, beta_rad_s2=c.beta, t_c_s=c.t_c, t_start_s=t)
        ref = sc.simulation.run(y, brake, t0=t, follow="rest")
        assert takeoff.v_h == pytest.approx(ref.takeoff.v_h_m_s, abs=1e-9)
        assert takeoff.theta_h == pytest.approx(ref.takeoff.theta_h_rad, abs=1e-9)
        assert _stamp(takeoff) == pytest.approx(t + ref.takeoff.time_s, abs=1e-9)
        assert first.distance == pytest.approx(ref.touchdown.distance_m, abs=1e-9)
        assert _stamp(first) == pytest.approx(t + ref.touchdown.time_s, abs=1e-9)
        assert settled.kind == 1 and settled.bounces == ref.bounces
        assert _stamp(settled) == pytest.approx(t + ref.settled.time_s, abs=1e-9)
        y, t = ref.final_state, ref.final_time_s
    states, tf = bag["/rover/state"], bag["/tf"]
    # Each state has its transform, with the state's pose. (At real_time_factor 0 the recorder
    # can fall behind a burst and a keep-last writer history drops the oldest samples, so the
    # two topics are compared instant by instant, where both were recorded.)
    assert len(tf) > 1000 and abs(len(states) - len(tf)) <= 0.05 * len(states)
    assert all(m.transforms[0].header.frame_id == "terrain" and m.transforms[0].child_frame_id == "base_link"
               for m in tf)
    poses = {}
    for m in states:
        poses.setdefault(_stamp(m), set()).add((m.pose.position.x, m.pose.position.z, m.pose.orientation.w))
    common = [m.transforms[0] for m in tf if _stamp(m.transforms[0]) in poses]
    assert len(common) >= 0.95 * len(tf)
    assert all((t.transform.translation.x, t.transform.translation.z, t.transform.rotation.w) in poses[_stamp(t)]
               for t in common)
    assert sorted(t.child_frame_id for m in bag["/tf_static"] for t in m.transforms) == [
        "flywheel_nx", "flywheel_ny", "flywheel_nz", "flywheel_px", "flywheel_py", "flywheel_pz", "hull"]
    _check_demo_scene(bag)
    counter = processes.start(["python", str(STANDARD_CLIENT), "count_tf", "5"], ros_env)
    time.sleep(3.0)   # the subscriber discovered before the replay starts publishing
    replay = processes.start([hop, "replay", str(path), "--topics", "/tf", "--rate", "200"], ros_env)
    replay.communicate(timeout=120)
    out, err = counter.communicate(timeout=60)
    assert counter.returncode == 0, err
    assert json.loads(out.strip().splitlines()[-1])["tf"] == len(tf)
    # hop plot draws it: both hops, each with its take-off, first touchdown and rest.
    plotted = subprocess.run([hop, "plot", str(path)], capture_output=True, text=True, timeout=120)
    assert plotted.returncode == 0, plotted.stderr
    assert path.with_suffix(".png").stat().st_size > 20_000
    from hop_sim.bag.plot import recording_figure

    figure = recording_figure(path)
    side = next(ax for ax in figure.axes if ax.get_ylabel() == "CoM height (m)")
    assert [t.get_text() for t in side.get_legend().get_texts()] == [
        "CoM", "ground", "take-off (2)", "touchdown (2)", "rest (2)"]
    assert figure._suptitle.get_text().startswith(f"demo.mcap: 2 hops, {len(states)} states")
    figure.clear()
