"""The recorder, the live view and the replayer import a message's Python module named by the
type another process advertises (`recorder.message_class`): only a name that follows the ROS
naming rules, of a ROS interface package in the ament index, is imported."""

import os
import pathlib
import signal
import sys
import time

import pytest
from conftest import INSTALL, wait_for_line
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from hop_sim.bag.errors import RecordingError
from hop_sim.ros.recorder import message_class

PEER = pathlib.Path(__file__).parent / "peers" / "recording_peer.py"
RECORDER = INSTALL / "hop_sim" / "lib" / "hop_sim" / "recorder"


@pytest.fixture
def planted_package(tmp_path, monkeypatch):
    """``evil_pkg`` on sys.path, with a ``msg`` module and a class ``T`` in it: importing it
    leaves a marker file."""
    marker = tmp_path / "imported"
    package = tmp_path / "evil_pkg"
    (package / "msg").mkdir(parents=True)
    (package / "__init__.py").write_text(f"open({str(marker)!r}, 'w').close()\n")
    (package / "msg" / "__init__.py").write_text("class T:\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield marker
    for name in [n for n in sys.modules if n == "evil_pkg" or n.startswith("evil_pkg.")]:
        del sys.modules[name]


def test_a_package_on_sys_path_but_not_in_the_ament_index_is_never_imported(planted_package):
    with pytest.raises(RecordingError) as error:
        message_class("evil_pkg/msg/T")
    assert str(error.value) == ("message type 'evil_pkg/msg/T' is not installed: the ament index "
                                "lists no ROS interface package 'evil_pkg'")
    assert "evil_pkg" not in sys.modules
    assert not planted_package.exists()


@pytest.mark.parametrize("type_name, package", [
    ("this/msg/Zen", "this"),                   # the standard library's import-time side effect
    ("os/msg/Path", "os"),
    ("hop_sim/msg/X", "hop_sim"),               # a project package, not an interface package
    ("ament_index_python/msg/X", "ament_index_python"),
])
def test_a_module_that_is_no_interface_package_is_refused_by_name(type_name, package):
    with pytest.raises(RecordingError) as error:
        message_class(type_name)
    assert str(error.value) == (f"message type {type_name!r} is not installed: the ament index "
                                f"lists no ROS interface package {package!r}")


@pytest.mark.parametrize("type_name", [
    "../x/msg/Y", "std_msgs/msg/../String", "std_msgs/msg", "std_msgs/msg/String/X", "",
    "std_msgs/msg/_string",                     # a submodule of std_msgs.msg, not a type
    "std_msgs/msg/__class__", "std_msgs/os/String", "std_msgs/msg/string", "Std_Msgs/msg/String",
    "std__msgs/msg/String", "std_msgs./msg/String", "os.path/msg/X", "std_msgs/msg/Str ing",
])
def test_a_name_outside_the_ros_naming_rules_is_refused_before_any_lookup(type_name):
    with pytest.raises(RecordingError) as error:
        message_class(type_name)
    assert str(error.value) == (f"message type {type_name!r} is not a ROS interface type name "
                                "(package/msg/Type, package/srv/Type or package/action/Type)")


def test_a_long_advertised_name_is_cut_short_in_the_message():
    with pytest.raises(RecordingError) as error:
        message_class("x" * 10_000)
    assert len(str(error.value)) < 200 and "..." in str(error.value)


def test_hostile_names_import_no_module_at_all(planted_package):
    message_class("std_msgs/msg/String")        # the lookup's own modules, loaded once
    before = set(sys.modules)
    for type_name in ("evil_pkg/msg/T", "this/msg/Zen", "os/msg/Path", "../x/msg/Y",
                      "hop_sim/msg/X", "antigravity/msg/X", "std_msgs/msg/_string",
                      "std_msgs/msg/Nope"):
        with pytest.raises(RecordingError):
            message_class(type_name)
    assert set(sys.modules) - before == set()


def test_an_interface_type_that_does_not_exist_is_not_installed():
    with pytest.raises(RecordingError) as error:
        message_class("std_msgs/msg/Nope")
    assert str(error.value) == "message type 'std_msgs/msg/Nope' is not installed"


def test_installed_messages_services_and_actions_are_found():
    from hop_msgs.action import ExecuteHop
    from hop_msgs.msg import TakeoffEvent
    from hop_msgs.srv import PlanHop
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    assert message_class("std_msgs/msg/String") is String
    assert message_class("rosgraph_msgs/msg/Clock") is Clock
    assert message_class("hop_msgs/msg/TakeoffEvent") is TakeoffEvent
    assert message_class("hop_msgs/srv/PlanHop_Event") is PlanHop.Event
    assert message_class("hop_msgs/action/ExecuteHop_SendGoal_Event") is ExecuteHop.Impl.SendGoalService.Event


@pytest.mark.ros
def test_the_recorder_skips_a_topic_whose_package_is_importable_but_not_in_the_index(
        ros_env, processes, python, tmp_path):
    # The recorder's ament index lacks hop_msgs, which stays importable (PYTHONPATH): a peer's
    # hop_msgs topic is skipped with one line, /clock from the same peer is recorded.
    out = tmp_path / "run.mcap"
    every_prefix = ros_env["AMENT_PREFIX_PATH"].split(os.pathsep)
    prefixes = [p for p in every_prefix if p != str(INSTALL / "hop_msgs")]
    assert len(prefixes) == len(every_prefix) - 1
    recorder = processes.start([str(RECORDER), "--out", str(out), "--topics", "/clock", "/hop/takeoff"],
                               dict(ros_env, AMENT_PREFIX_PATH=os.pathsep.join(prefixes)))
    publisher = processes.start([python, str(PEER), "publish"], ros_env)
    processes.start([python, str(PEER), "listen", "--timeout", "60"], ros_env)   # the peer streams once heard
    logged = [wait_for_line(recorder, "recording /") for _ in range(2)]   # in the order discovered
    skipped, = [line for line in logged if "not recording /hop/takeoff" in line]
    assert [publisher.stdout.readline().strip() for _ in range(2)] == ["ready", "streaming"]
    time.sleep(1.0)                                 # 50 /clock messages a second
    recorder.send_signal(signal.SIGINT)
    stdout, stderr = recorder.communicate(timeout=30)

    assert recorder.returncode == 0, stderr
    assert skipped.rstrip().endswith(
        "not recording /hop/takeoff: message type 'hop_msgs/msg/TakeoffEvent' is not installed: "
        "the ament index lists no ROS interface package 'hop_msgs'")
    assert "not recording" not in stderr        # one line for the topic, not one per discovery
    with AnyReader([out], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert set(counts) == {"/clock"} and counts["/clock"] > 10
    assert stdout.strip() == f"recorded {counts['/clock']} messages on 1 topics to {out}"
