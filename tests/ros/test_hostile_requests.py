"""Requests a careless or hostile client sends the simulator, through the real nodes over DDS:
each is answered with the physics right or refused with a reason, quickly, and the node keeps
serving. The client is peers/hostile_client.py in its own process."""

import json
import pathlib

import pytest
from conftest import INSTALL, wait_for_line

from hop_sim import config, scenario

SIMULATOR = str(INSTALL / "hop_sim" / "lib" / "hop_sim" / "simulator")
CLIENT = pathlib.Path(__file__).parent / "peers" / "hostile_client.py"

pytestmark = pytest.mark.ros


def _run(ros_env, processes, command: str, *parameters: str) -> dict[str, dict]:
    args = ["--ros-args", *(a for p in parameters for a in ("-p", p))] if parameters else []
    sim = processes.start([SIMULATOR, *args], ros_env)
    wait_for_line(sim, "simulator ready", timeout_s=60.0)
    proc = processes.start(["python", str(CLIENT), command], ros_env)
    out, err = proc.communicate(timeout=240.0)
    assert proc.returncode == 0, err
    return {line["case"]: line for line in map(json.loads, out.strip().splitlines())}


def test_placing_on_rocks_settles_on_them_and_bad_heights_are_refused(ros_env, processes):
    got = _run(ros_env, processes, "place", "terrain.preset:=rocks_11_12cm")
    # Settled by the terrain's placement (as a take-off's start is), not lowered onto the plane
    # through the rocks: the same state as in process.
    sc = scenario.build(config.load(overrides=["terrain.preset=rocks_11_12cm"]))
    expected = sc.rest_at(0.3, -0.2, 0.0)
    settled = got["settled"]
    assert settled["success"], settled
    assert settled["z"] == pytest.approx(expected[2], abs=1e-12)
    assert settled["contact_elements"] == len(sc.simulation.contact_state(expected)[0]) < 50
    yawed = got["yaw 1e300"]
    assert yawed["success"] and 0.1 < yawed["z"] < 0.3, yawed
    for z in ("nan", "inf"):
        case = got[f"free z = {z}"]
        assert not case["success"] and "must be finite" in case["message"], case
    deep = got["free z = -0.5"]
    assert not deep["success"] and "into the terrain, deeper than its elastic layer" in deep["message"], deep
    high = got["free z = 1000000.0"]
    assert not high["success"] and "longer than hop.max_time_s = 3000 s" in high["message"], high
    assert got["free z = 0.3"]["success"] and got["free z = 0.3"]["z"] == 0.3


def test_a_brake_that_gives_nothing_ends_no_take_off_in_seconds_not_stalled(ros_env, processes):
    got = _run(ros_env, processes, "brakes")
    for case in ("beta 0", "omega_f0 0"):
        hop = got[case]
        assert hop["accepted"] and not hop["success"], hop
        assert hop["message"].startswith("no take-off: the rover is at rest in contact"), hop
        assert hop["wall_s"] < 20.0, hop        # the stalled run took ~25 s of budget before
    endless = got["max_sim_time inf"]
    assert not endless["success"] and endless["message"] == "max_sim_time = inf: must be finite", endless
    assert got["after"]["success"]
