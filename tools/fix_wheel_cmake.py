"""Point the ROS wheels' exported CMake files at this interpreter's include directories.

The PyPI ROS wheels were built in a manylinux container and their
`share/*/cmake/export_*__rosidl_generator_pyExport.cmake` files hard-code that container's
Python and numpy include paths. CMake refuses imported targets with non-existent include
paths, so `rosidl_generate_interfaces` fails until they are rewritten. Idempotent: a file that
already carries the right paths is left untouched.
"""

import pathlib
import sys
import sysconfig

import numpy

WHEEL_PYTHON_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
WHEEL_NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def main() -> int:
    prefix = pathlib.Path(sys.prefix)
    replacements = {
        WHEEL_NUMPY_INCLUDE: numpy.get_include(),
        WHEEL_PYTHON_INCLUDE: sysconfig.get_paths()["include"],
    }
    changed = 0
    for path in prefix.glob("share/*/cmake/*.cmake"):
        text = path.read_text()
        fixed = text
        for old, new in replacements.items():
            fixed = fixed.replace(old, new)
        if fixed != text:
            path.write_text(fixed)
            changed += 1
    print(f"setup: CMake include paths fixed in {changed} file(s) under {prefix / 'share'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
