"""/hop_to through the real nodes (the colcon-installed simulator and controller, a client
process, DDS on loopback): traverses on flat ground and on rocks, refused goals, cancel."""

import json
import math
import pathlib

import pytest
from conftest import wait_for_line
from test_nodes import CONTROLLER, SIMULATOR

pytestmark = pytest.mark.ros

CLIENT = pathlib.Path(__file__).parent / "peers" / "hop_to_client.py"
SUCCEEDED, CANCELED, ABORTED = 4, 5, 6   # action_msgs/GoalStatus


def _stack(env, processes, *simulator_args: str) -> None:
    sim = processes.start([SIMULATOR, *(["--ros-args", *simulator_args] if simulator_args else [])], env)
    wait_for_line(sim, "simulator ready")
    ctl = processes.start([CONTROLLER], env)
    wait_for_line(ctl, "controller ready")


def _goals(env, processes, *args: str, timeout_s: float = 600.0) -> list[dict]:
    proc = processes.start(["python", str(CLIENT), *args], env)
    out, err = proc.communicate(timeout=timeout_s)
    assert proc.returncode == 0, err
    return [json.loads(line) for line in out.strip().splitlines()]


def _consistent(goal_xy, r: dict) -> None:
    """What a result reports agrees with itself and with its feedback."""
    assert r["hops"] == len(r["feedback"]) and r["trial_hops"] == sum(f["trial"] for f in r["feedback"])
    assert [f["hop"] for f in r["feedback"]] == list(range(1, r["hops"] + 1))
    x, y = r["final_position"]
    assert r["final_distance"] == pytest.approx(math.hypot(goal_xy[0] - x, goal_xy[1] - y), abs=1e-9)
    if r["feedback"]:
        assert r["feedback"][-1]["position"] == pytest.approx([x, y], abs=1e-9)


def test_a_goal_on_flat_ground_ends_within_tolerance(ros_env, processes):
    # 3 m along +x, within 0.5 m, by the model planner aimed at each hop's first touchdown:
    # a trial hop, then hops planned from each hop's own take-off until the rover rests there.
    _stack(ros_env, processes)
    (r,) = _goals(ros_env, processes, "goal", "3.0", "0.0", "0.5", "method", "model", "aim", "touchdown")
    assert r["status"] == SUCCEEDED and r["success"], r
    assert r["reason"] == "" and r["final_distance"] <= 0.5
    assert r["feedback"][0]["trial"] and r["trial_hops"] >= 1 and r["hops"] >= 2
    assert r["feedback"][0]["aimed"] == "nan" and not r["feedback"][1]["trial"]
    _consistent((3.0, 0.0), r)


def test_a_goal_on_rocks_ends_within_tolerance_or_says_why(ros_env, processes):
    # The 5-6 cm rocks under the start, the paper's strategy re-calibrated on every hop, at most
    # six hops. Either the rover rests within 0.5 m of the goal or the result says why not
    # (the budget spent, a plan refused, a hop that did not come to rest).
    _stack(ros_env, processes, "-p", "terrain.preset:=rocks_5_6cm")
    (r,) = _goals(ros_env, processes, "goal", "1.5", "0.5", "0.5", "hops", "6", "method", "paper")
    assert r["status"] in (SUCCEEDED, ABORTED), r
    _consistent((1.5, 0.5), r)
    if r["success"]:
        assert r["status"] == SUCCEEDED and r["final_distance"] <= 0.5
    else:
        assert r["status"] == ABORTED and r["reason"] and r["hops"] <= 6, r
        assert r["hops"] < 6 or "budget of 6 hops is spent" in r["reason"]


def test_bad_goals_are_refused_with_a_reason_cancel_stops_and_the_node_keeps_serving(ros_env, processes):
    _stack(ros_env, processes)
    replies = _goals(ros_env, processes,
                     "goal", "nan", "0", "0.5",
                     "goal", "1e6", "0", "0.5",
                     "goal", "1", "0", "-0.1",
                     "goal", "1", "0", "inf",
                     "goal", "1", "0", "0.5", "method", "paper", "aim", "rest",
                     "goal", "1", "0", "0.5", "method", "bogus",
                     "goal", "4", "0", "0.01", "method", "paper", "cancel",
                     "goal", "0", "0", "20")
    *bad, cancelled, here = replies
    reasons = ["goal (nan, 0.0) m: must be finite numbers", "beyond range (hop_to_range_m = 50 m)",
               "tolerance = -0.1 m: must be a finite number > 0", "tolerance = inf m: must be a finite number > 0",
               "aim = 'rest' needs method = 'model'", "method = 'bogus': available methods are"]
    for r, words in zip(bad, reasons, strict=True):
        assert r["status"] == ABORTED and not r["success"] and words in r["reason"], (words, r)
        assert r["hops"] == 0 and r["feedback"] == []
    # Cancelled once its first hop (the trial) has come to rest: it ends after the hop in flight
    # when the cancel arrived (the trial's, or the next one if that was already commanded).
    assert cancelled["status"] == CANCELED and not cancelled["success"] and cancelled["reason"] == "stopped"
    assert 1 <= cancelled["hops"] <= 2 and cancelled["feedback"][0]["trial"]
    _consistent((4.0, 0.0), cancelled)
    # Within 20 m of where it rests: done at once, no hop.
    assert here["status"] == SUCCEEDED and here["success"] and here["hops"] == 0
    _consistent((0.0, 0.0), here)
