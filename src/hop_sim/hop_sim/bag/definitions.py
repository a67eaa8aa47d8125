"""Message definitions for the MCAP `ros2msg` schema encoding, from the installed .msg files.

A schema is the type's .msg text, then each type it depends on once, depth-first, headed by a
line of 80 `=` (`SEPARATOR`) and `MSG: pkg/Type`, as rosbag2 writes it. The .msg files come
from each package's share directory through the ament index, so no message package is
imported.
"""

import pathlib

from hop_sim.bag.errors import RecordingError

SEPARATOR = "=" * 80
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring"})


def _split_type(type_name: str, package: str) -> tuple[str, str]:
    """(`pkg`, `Type`) for `pkg/msg/Type`, `pkg/Type`, `Header` or a same-package `Type`."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    if len(parts) == 1:
        # .msg files may write the standard header unqualified (a ROS 1 habit rosidl accepts).
        return ("std_msgs", "Header") if type_name == "Header" else (package, type_name)
    raise RecordingError(f"cannot parse message type {type_name!r}")


def message_dependencies(package: str, text: str) -> list[str]:
    """The message types (`pkg/Type`) that the fields of one .msg text refer to, in order.

    Primitive types, arrays (`T[]`, `T[N]`, `T[<=N]`) and bounded strings (`string<=N`) are
    understood; constants need no handling, since rosidl allows them for primitives only.
    """
    found: list[str] = []
    for line in text.splitlines():
        tokens = line.split("#", 1)[0].split()
        if not tokens:
            continue
        base = tokens[0].split("[", 1)[0].split("<=", 1)[0]
        if base in PRIMITIVE_TYPES:
            continue
        dep = "/".join(_split_type(base, package))
        if dep not in found:
            found.append(dep)
    return found


def _msg_text(package: str, name: str) -> str:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        share = pathlib.Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise RecordingError(f"package {package!r} is not on AMENT_PREFIX_PATH "
                             f"(source ros2_ws/install/setup.bash)") from None
    path = share / "msg" / f"{name}.msg"
    try:
        return path.read_text()
    except OSError:
        raise RecordingError(f"no message definition {path}") from None


def message_definition(type_name: str) -> str:
    """The `ros2msg` schema text of `pkg/msg/Type`: its .msg file, then every dependency.

    Dependencies follow depth-first, each once, as `SEPARATOR` + `MSG: pkg/Type` + its .msg
    text; the .msg files come from each package's share directory (ament index).
    """
    package, name = _split_type(type_name, "")
    root = _msg_text(package, name)
    blocks = [root.rstrip("\n")]
    seen = {f"{package}/{name}"}
    stack = list(reversed(message_dependencies(package, root)))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        dep_package, dep_name = dep.split("/")
        text = _msg_text(dep_package, dep_name)
        blocks.append(f"{SEPARATOR}\nMSG: {dep}\n{text.rstrip()}")
        stack.extend(reversed([d for d in message_dependencies(dep_package, text)
                               if d not in seen]))
    return "\n".join(blocks) + "\n"
