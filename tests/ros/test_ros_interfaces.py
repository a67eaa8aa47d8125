"""hop_msgs over real DDS between separate processes, and the colcon install a ROS user runs."""

import json
import math
import os
import pathlib
import subprocess

import pytest
from conftest import INSTALL

PEER = pathlib.Path(__file__).parent / "peers" / "hop_msgs_peer.py"


@pytest.mark.ros
def test_two_processes_exchange_takeoff_event_and_plan_hop_service(ros_env, processes, python):
    server = processes.start([python, str(PEER), "server"], ros_env)
    assert server.stdout.readline().strip() == "ready"
    client = processes.start([python, str(PEER), "client"], ros_env)
    out, err = client.communicate(timeout=60)
    assert client.returncode == 0, err
    result = json.loads(out.strip().splitlines()[-1])

    event = result["event"]
    assert event is not None, "the late-joining client got no transient_local take-off event"
    assert event["hop_id"] == 7
    assert event["v_h"] == 0.0140625
    assert event["theta_h"] == pytest.approx(math.atan2(1.0, 0.75), abs=0.0)
    assert event["micro_contacts"] == 3
    assert event["frame_id"] == "terrain"
    assert event["wheel_pair"] == "y"
    assert event["beta"] == 104.72
    assert event["velocity"] == pytest.approx([0.6 * 0.0140625, 0.0, 0.8 * 0.0140625], abs=0.0)

    assert result["response"] == {"success": True, "beta": 2.5, "reason": "method=paper"}


def test_colcon_installed_hop_executable_starts_and_exits_cleanly(ros_env):
    exe = INSTALL / "hop_sim" / "lib" / "hop_sim" / "hop"
    assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing: run make setup"
    version = subprocess.run([str(exe), "version", "--json"], env=ros_env, capture_output=True,
                             text=True, timeout=60)
    assert version.returncode == 0, version.stderr
    assert json.loads(version.stdout)["hop_sim"] == "0.1.0"

    doctor = subprocess.run([str(exe), "doctor"], env=ros_env, capture_output=True, text=True,
                            timeout=60)
    lines = doctor.stdout.strip().splitlines()
    assert doctor.returncode == 0, doctor.stdout + doctor.stderr
    assert len(lines) == 5 and all(line.startswith("ok") for line in lines), lines
    assert doctor.stderr == ""


def test_doctor_names_a_discovery_range_that_leaves_loopback(ros_env):
    env = dict(ros_env, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")
    doctor = subprocess.run([str(INSTALL / "hop_sim" / "lib" / "hop_sim" / "hop"), "doctor"],
                            env=env, capture_output=True, text=True, timeout=60)
    assert doctor.returncode == 1
    failed = [line for line in doctor.stdout.splitlines() if line.startswith("FAIL")]
    assert len(failed) == 1 and "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET" in failed[0]


def test_ament_index_finds_the_three_packages_in_the_workspace():
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    for package in ("hop_msgs", "hop_sim", "hop_control"):
        prefix = pathlib.Path(get_package_prefix(package))
        assert prefix == INSTALL / package
        assert (pathlib.Path(get_package_share_directory(package)) / "package.xml").is_file()
    assert (pathlib.Path(get_package_share_directory("hop_msgs")) / "msg" / "TakeoffEvent.msg").is_file()
