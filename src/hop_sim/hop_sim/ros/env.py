"""Process environment for anything that starts rclpy: DDS stays on loopback by default.

Every project entry point calls `default_to_localhost()` before `rclpy.init()`. It sets two
things, each only where the user has not chosen:

- Discovery: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` when the range is unset, so nothing
  is announced beyond this host. An explicit range is respected.
- Sockets: the discovery range alone leaves Fast DDS's sockets bound to 0.0.0.0 and to every
  interface's address, reachable from the network (for LOCALHOST, rmw_fastrtps adds a UDPv4
  transport of its own with no interface allowlist). So while the range is LOCALHOST or OFF,
  ``FASTDDS_DEFAULT_PROFILES_FILE`` is pointed at `LOOPBACK_PROFILE`: UDPv4 on 127.0.0.1 only
  (``interfaceWhiteList``, the built-in transports off) and discovery by unicast to
  127.0.0.1, which is what LOCALHOST asks of rmw. No shared-memory transport: a process killed
  with SIGKILL leaves its shared-memory port behind, and a process started after it (a
  restarted simulator, a new controller) could then be discovered but not reached, its
  requests and answers lost for tens of seconds (Fast DDS issues 5053 and 5469); data between
  processes goes over UDP on loopback. The range handed to rmw then
  becomes SYSTEM_DEFAULT, under which rmw leaves the profile's transports and discovery
  alone; the profile keeps discovery on this host by itself. OFF stays OFF (no discovery,
  the sockets on loopback all the same).

Children the process starts inherit both variables and bind the same way. Opting out:
``HOP_DDS_LOOPBACK_ONLY=0``; a ``FASTDDS_DEFAULT_PROFILES_FILE`` the user set is used as it
is; a range of SUBNET or SYSTEM_DEFAULT (other hosts wanted) leaves Fast DDS's own sockets.

The profile is written once per content to ``$XDG_CACHE_HOME/hop_sim`` (``~/.cache/hop_sim``),
or to a private temporary folder when that cannot be written.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import sys
import tempfile
from collections.abc import Mapping

DISCOVERY_RANGE_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DEFAULT_DISCOVERY_RANGE = "LOCALHOST"
PROFILES_VAR = "FASTDDS_DEFAULT_PROFILES_FILE"
LOOPBACK_VAR = "HOP_DDS_LOOPBACK_ONLY"
#: The discovery ranges that keep a process to this host, and the one rmw is handed for each
#: while the profile is in force.
LOOPBACK_RANGES = {"LOCALHOST": "SYSTEM_DEFAULT", "OFF": "OFF"}

# maxInitialPeersRange 32: unicast discovery reaches the first 32 participants of a domain on
# this host, as rmw_fastrtps's own LOCALHOST transport does. UDPv4 is the only transport (no
# SHM: module docstring).
LOOPBACK_PROFILE = """\
<?xml version="1.0" encoding="UTF-8"?>
<!-- hop_sim: Fast DDS on loopback only (hop_sim.ros.env). -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>hop_udpv4_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="hop_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>hop_udpv4_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
"""

PROFILE_NAME = f"dds_loopback-{hashlib.sha256(LOOPBACK_PROFILE.encode()).hexdigest()[:12]}.xml"


def default_to_localhost() -> str:
    """Default the discovery range to LOCALHOST and, where `loopback_opt_out` finds no reason
    not to, put the loopback profile in force (module docstring); return the range rmw is
    handed.

    Exits the process with a one-line message (code 1) in the unlikely case that the profile
    can be written nowhere: starting DDS without it would bind beyond loopback.
    """
    if not os.environ.get(DISCOVERY_RANGE_VAR):
        os.environ[DISCOVERY_RANGE_VAR] = DEFAULT_DISCOVERY_RANGE
    if loopback_opt_out(os.environ) is None:
        if not loopback_profile_in_force(os.environ):
            try:
                os.environ[PROFILES_VAR] = str(write_loopback_profile())
            except OSError as exc:
                sys.exit(f"{os.path.basename(sys.argv[0]) or 'hop_sim'}: cannot write the loopback DDS "
                         f"profile ({exc.strerror or exc}); set XDG_CACHE_HOME to a writable folder, or "
                         f"{LOOPBACK_VAR}=0 to start DDS without it")
        discovery_range = os.environ[DISCOVERY_RANGE_VAR]
        os.environ[DISCOVERY_RANGE_VAR] = LOOPBACK_RANGES.get(discovery_range, discovery_range)
    return os.environ[DISCOVERY_RANGE_VAR]


def loopback_opt_out(environ: Mapping[str, str]) -> str | None:
    """Why a project process started with ``environ`` would not put the loopback profile in
    force (one phrase naming the setting), or None when it would. A profile already in force
    (inherited from a project process, the range already handed over) stays in force."""
    if environ.get(LOOPBACK_VAR, "").strip() == "0":
        return f"{LOOPBACK_VAR}=0"
    if loopback_profile_in_force(environ):
        return None
    if environ.get(PROFILES_VAR):
        return f"your {PROFILES_VAR}={environ[PROFILES_VAR]}"
    discovery_range = environ.get(DISCOVERY_RANGE_VAR) or DEFAULT_DISCOVERY_RANGE
    if discovery_range not in LOOPBACK_RANGES:
        return f"{DISCOVERY_RANGE_VAR}={discovery_range} (other hosts wanted)"
    return None


def loopback_profile_in_force(environ: Mapping[str, str]) -> bool:
    """Whether ``environ`` already points Fast DDS at this module's loopback profile (a process
    started by a project process inherits it)."""
    path = environ.get(PROFILES_VAR)
    if not path or os.path.basename(path) != PROFILE_NAME:
        return False
    try:
        return pathlib.Path(path).read_text(encoding="utf-8") == LOOPBACK_PROFILE
    except (OSError, UnicodeDecodeError):
        return False


def _cache_dir() -> pathlib.Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(base) / "hop_sim"


def write_loopback_profile() -> pathlib.Path:
    """The loopback profile's file, written if it is missing or differs: in the user's cache
    folder, else in a new private temporary folder. Raises OSError when neither can be written."""
    path = _cache_dir() / PROFILE_NAME
    try:
        if path.read_text(encoding="utf-8") == LOOPBACK_PROFILE:
            return path
    except (OSError, UnicodeDecodeError):
        pass
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        _write_atomically(path)
    except OSError:
        path = pathlib.Path(tempfile.mkdtemp(prefix="hop_sim-dds-")) / PROFILE_NAME
        _write_atomically(path)
    return path


def _write_atomically(path: pathlib.Path) -> None:
    # Processes starting at once each write a whole file and rename it over the other's: a
    # reader never sees half a profile (Fast DDS would then fall back to its defaults).
    fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=".dds_loopback-", suffix=".xml")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as file:
            file.write(LOOPBACK_PROFILE)
        os.replace(temporary, path)
    except BaseException:
        pathlib.Path(temporary).unlink(missing_ok=True)
        raise
