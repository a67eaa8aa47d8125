"""Every process the project starts binds its DDS sockets to loopback only (`hop_sim.ros.env`):
the installed executables, with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST as the harness sets it,
read back from /proc/net (the process's `socket:[inode]` fd links matched against the tables);
opting out binds Fast DDS's own sockets again, which the same reading sees."""

import ipaddress
import os
import pathlib
import re
import socket
import stat
import subprocess
import time

import pytest
from conftest import INSTALL, wait_for_line

from hop_sim.ros import env

LIB = INSTALL / "hop_sim" / "lib" / "hop_sim"
SIMULATOR = str(LIB / "simulator")
CONTROLLER = str(INSTALL / "hop_control" / "lib" / "hop_control" / "controller")
# A participant binds its metatraffic and user unicast ports, an output socket and the
# unique-flow reader port of a node: four sockets with the loopback profile, five without.
PARTICIPANT_SOCKETS = 4


def _address(hex_address: str) -> tuple[ipaddress.IPv4Address | ipaddress.IPv6Address, int]:
    host, port = hex_address.split(":")
    # Each 32-bit word of the address is printed in the host's (little-endian) byte order.
    raw = b"".join(bytes.fromhex(host[i:i + 8])[::-1] for i in range(0, len(host), 8))
    return ipaddress.ip_address(raw), int(port, 16)


def inet_sockets(pid: int) -> list[tuple[str, str, int]]:
    """(table, local address, port) of each UDP / TCP socket process ``pid`` holds."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except FileNotFoundError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[len("socket:["):-1])
    found = []
    for table in ("udp", "udp6", "tcp", "tcp6"):
        rows = pathlib.Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]
        for fields in (row.split() for row in rows):
            if fields[9] in inodes:
                address, port = _address(fields[1])
                found.append((table, str(address), port))
    return found


def _descendants(pid: int) -> list[int]:
    children = []
    for task in os.listdir(f"/proc/{pid}/task"):
        children += [int(c) for c in pathlib.Path(f"/proc/{pid}/task/{task}/children").read_text().split()]
    return children + [d for c in children for d in _descendants(c)]


def _off_loopback(sockets) -> list[tuple[str, str, int]]:
    return [s for s in sockets if not ipaddress.ip_address(s[1]).is_loopback]


def _wait_for_participant(proc: subprocess.Popen, timeout_s: float = 30.0) -> list[tuple[str, str, int]]:
    """The process's sockets once its DDS participant and first node are up."""
    deadline = time.monotonic() + timeout_s
    while len(inet_sockets(proc.pid)) < PARTICIPANT_SOCKETS:
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline, f"no DDS participant within {timeout_s} s"
        time.sleep(0.1)
    time.sleep(1.0)                             # the node's own endpoints
    return inet_sockets(proc.pid)


@pytest.mark.ros
def test_the_simulator_binds_every_socket_to_127_0_0_1(ros_env, processes):
    assert ros_env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    sim = processes.start([SIMULATOR], ros_env)
    wait_for_line(sim, "simulator ready")
    sockets = inet_sockets(sim.pid)
    assert len(sockets) >= PARTICIPANT_SOCKETS, sockets
    assert {address for _, address, _ in sockets} == {"127.0.0.1"}, sockets
    # The port of the domain's first participant (7400 + 250 * domain + 10) or a later one's.
    domain = int(ros_env["ROS_DOMAIN_ID"])
    assert any(port in range(7410 + 250 * domain, 7410 + 250 * domain + 64, 2) for _, _, port in sockets), sockets


@pytest.mark.ros
@pytest.mark.parametrize("args", [[CONTROLLER], [str(LIB / "recorder"), "--out", "{tmp}/run.mcap"],
                                  [str(LIB / "live_view"), "--port", "0"],
                                  [str(LIB / "hop"), "record", "--out", "{tmp}/run.mcap"]],
                         ids=["controller", "recorder", "live_view", "hop record"])
def test_every_executable_binds_to_loopback_only(args, ros_env, processes, tmp_path):
    proc = processes.start([a.format(tmp=tmp_path) for a in args], ros_env)
    sockets = _wait_for_participant(proc)
    assert _off_loopback(sockets) == [], sockets


@pytest.mark.ros
def test_the_simulator_and_the_view_it_serves_listen_on_loopback_only(ros_env, processes):
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    sim = processes.start([SIMULATOR, "--ros-args", "-p", f"live_view_port:={port}"], ros_env)
    seen, deadline = set(), time.monotonic() + 60.0
    while len(seen) < 2:                        # in whichever order the two processes write them
        line = wait_for_line(sim, "", timeout_s=max(deadline - time.monotonic(), 0.1))
        assert line, "the simulator ended before it was ready"
        seen |= {word for word in ("hop view: ws://", "simulator ready") if word in line}
    deadline = time.monotonic() + 30.0
    while True:                                 # the view prints its URL before it starts DDS
        sockets = {pid: inet_sockets(pid) for pid in [sim.pid, *_descendants(sim.pid)]}
        if sum(len(s) for s in sockets.values()) >= 2 * PARTICIPANT_SOCKETS + 1:
            break
        assert time.monotonic() < deadline, sockets
        time.sleep(0.2)
    time.sleep(1.0)
    sockets = {pid: inet_sockets(pid) for pid in sockets}
    assert ("tcp", "127.0.0.1", port) in [s for found in sockets.values() for s in found]
    assert [s for found in sockets.values() for s in _off_loopback(found)] == [], sockets


@pytest.mark.ros
def test_opting_out_binds_fast_dds_default_sockets_and_doctor_says_so(ros_env, processes):
    opted_out = dict(ros_env, HOP_DDS_LOOPBACK_ONLY="0")
    proc = processes.start([CONTROLLER], opted_out)
    assert any(address == "0.0.0.0" for _, address, _ in _off_loopback(_wait_for_participant(proc)))

    doctor = subprocess.run([str(LIB / "hop"), "doctor"], env=opted_out, capture_output=True, text=True,
                            timeout=60)
    assert doctor.returncode == 1
    failed, = [line for line in doctor.stdout.splitlines() if line.startswith("FAIL")]
    assert failed.startswith("FAIL loopback: RuntimeError: DDS sockets bound beyond loopback "
                             "(HOP_DDS_LOOPBACK_ONLY=0): ")
    assert "0.0.0.0:" in failed


@pytest.mark.ros
def test_doctor_names_the_profile_in_force(ros_env):
    doctor = subprocess.run([str(LIB / "hop"), "doctor"], env=ros_env, capture_output=True, text=True,
                            timeout=60)
    line, = [line for line in doctor.stdout.splitlines() if " loopback: " in line]
    assert re.fullmatch(r"ok   loopback: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; the \d+ DDS sockets of a "
                        r"node all on loopback \(Fast DDS profile: hop entry points write it\)", line), line


# The decisions of env.default_to_localhost, in this process (monkeypatch restores the variables).

@pytest.fixture
def clean_env(monkeypatch, tmp_path):
    for name in (env.DISCOVERY_RANGE_VAR, env.PROFILES_VAR, env.LOOPBACK_VAR):
        monkeypatch.setenv(name, "")            # so that teardown restores (or removes) it
        monkeypatch.delenv(name)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path / "cache" / "hop_sim" / env.PROFILE_NAME


@pytest.mark.parametrize("discovery_range, handed_to_rmw", [
    (None, "SYSTEM_DEFAULT"), ("LOCALHOST", "SYSTEM_DEFAULT"), ("OFF", "OFF")])
def test_a_range_on_this_host_gets_the_profile_and_rmw_adds_no_transport(
        clean_env, monkeypatch, discovery_range, handed_to_rmw):
    if discovery_range:
        monkeypatch.setenv(env.DISCOVERY_RANGE_VAR, discovery_range)
    assert env.default_to_localhost() == handed_to_rmw
    assert os.environ[env.DISCOVERY_RANGE_VAR] == handed_to_rmw
    assert os.environ[env.PROFILES_VAR] == str(clean_env)
    assert clean_env.read_text() == env.LOOPBACK_PROFILE
    assert stat.S_IMODE(clean_env.parent.stat().st_mode) == 0o700
    assert env.default_to_localhost() == handed_to_rmw      # a second call changes nothing


@pytest.mark.parametrize("setting, value, reason", [
    (env.LOOPBACK_VAR, "0", "HOP_DDS_LOOPBACK_ONLY=0"),
    (env.PROFILES_VAR, "/etc/mine.xml", "your FASTDDS_DEFAULT_PROFILES_FILE=/etc/mine.xml"),
    (env.DISCOVERY_RANGE_VAR, "SUBNET", "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (other hosts wanted)"),
    (env.DISCOVERY_RANGE_VAR, "SYSTEM_DEFAULT",
     "ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT (other hosts wanted)"),
])
def test_each_opt_out_leaves_fast_dds_as_the_user_set_it(clean_env, monkeypatch, setting, value, reason):
    monkeypatch.setenv(setting, value)
    assert env.loopback_opt_out(os.environ) == reason
    names = (env.DISCOVERY_RANGE_VAR, env.PROFILES_VAR, env.LOOPBACK_VAR)
    expected = {name: os.environ.get(name) for name in names}
    expected[env.DISCOVERY_RANGE_VAR] = expected[env.DISCOVERY_RANGE_VAR] or "LOCALHOST"
    env.default_to_localhost()
    assert {name: os.environ.get(name) for name in names} == expected
    assert not clean_env.exists()


def test_an_inherited_profile_stays_in_force_when_the_range_is_set_again(clean_env, monkeypatch):
    env.default_to_localhost()
    inherited = os.environ[env.PROFILES_VAR]
    monkeypatch.setenv(env.DISCOVERY_RANGE_VAR, "LOCALHOST")     # as the test harness's ros_env does
    assert env.default_to_localhost() == "SYSTEM_DEFAULT"
    assert os.environ[env.PROFILES_VAR] == inherited


def test_a_changed_profile_file_is_written_again(clean_env):
    clean_env.parent.mkdir(parents=True)
    clean_env.write_text(env.LOOPBACK_PROFILE.replace("127.0.0.1", "0.0.0.0"))
    env.default_to_localhost()
    assert clean_env.read_text() == env.LOOPBACK_PROFILE


def test_an_unwritable_cache_puts_the_profile_in_a_private_temporary_folder(clean_env, monkeypatch, tmp_path):
    (tmp_path / "not_a_folder").write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "not_a_folder"))
    env.default_to_localhost()
    path = pathlib.Path(os.environ[env.PROFILES_VAR])
    assert path.name == env.PROFILE_NAME and path.read_text() == env.LOOPBACK_PROFILE
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    path.unlink()
    path.parent.rmdir()


def test_nowhere_to_write_the_profile_stops_the_process_with_one_line(clean_env, monkeypatch, tmp_path):
    (tmp_path / "not_a_folder").write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "not_a_folder"))

    def no_temporary_folder(**_):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(env.tempfile, "mkdtemp", no_temporary_folder)
    monkeypatch.setattr(env.sys, "argv", ["/x/simulator"])
    with pytest.raises(SystemExit) as stop:
        env.default_to_localhost()
    assert stop.value.code == ("simulator: cannot write the loopback DDS profile (Permission denied); set "
                               "XDG_CACHE_HOME to a writable folder, or HOP_DDS_LOOPBACK_ONLY=0 to start DDS "
                               "without it")
    assert env.PROFILES_VAR not in os.environ
