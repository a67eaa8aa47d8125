"""Setup: the setup script stops with one clear line when a requirement is missing, and the
packages declare what they import and install what they read (issue 12)."""

import ast
import os
import pathlib
import re
import runpy
import subprocess
import sys

import pytest
import setuptools
from catkin_pkg.package import parse_package
from conftest import ROOT

SETUP = ROOT / "tools" / "setup.sh"

#: Python imports with a rosdep key (rosdistro rosdep/python.yaml) -> that key.
ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "numba": "python3-numba",
               "yaml": "python3-yaml", "matplotlib": "python3-matplotlib",
               "trimesh": "python3-trimesh-pip"}
#: Python imports rosdep has no key for -> the PyPI name a package.xml comment must give.
PYPI_ONLY = {"mcap": "mcap", "mcap_ros2": "mcap-ros2-support", "zstandard": "zstandard", "lz4": "lz4",
             "distributed": "distributed", "dask": "dask", "foxglove": "foxglove-sdk"}
#: Declared without being imported, and why.
NOT_IMPORTED = {("hop_sim", "std_msgs"): "the recorder reads std_msgs/Header.msg from its share/"}


def _setup(tmp_path: pathlib.Path, **env_overrides: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, HOP_VENV=str(tmp_path / "venv"),
               HOP_SETUP_LOG=str(tmp_path / "setup.log"), **env_overrides)
    return subprocess.run(["bash", str(SETUP)], env=env, capture_output=True, text=True,
                          timeout=300)


def _one_line_error(result: subprocess.CompletedProcess) -> str:
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    return lines[0]


def test_setup_names_a_missing_python_311(tmp_path):
    line = _one_line_error(_setup(tmp_path, PYTHON="/nonexistent/python3.11"))
    assert line.startswith("setup: Python 3.11 not found")


def test_setup_rejects_a_python_that_is_not_311(tmp_path):
    other = tmp_path / "python3.9"
    other.write_text("#!/bin/sh\nexit 1\n")
    other.chmod(0o755)
    line = _one_line_error(_setup(tmp_path, PYTHON=str(other)))
    assert "not 3.11" in line


def test_setup_names_a_missing_cmake(tmp_path):
    line = _one_line_error(_setup(tmp_path, CMAKE="/nonexistent/cmake"))
    assert line.startswith("setup: cmake not found")


def test_setup_names_a_missing_compiler(tmp_path):
    assert _one_line_error(_setup(tmp_path, CC="/nonexistent/cc")).startswith("setup: no C compiler")
    assert _one_line_error(_setup(tmp_path, CXX="/nonexistent/c++")).startswith("setup: no C++ compiler")


def test_setup_says_in_one_line_when_packages_cannot_be_fetched(tmp_path):
    # A closed port on loopback: the index refuses at once, nothing leaves the machine.
    result = _setup(tmp_path, PIP_INDEX_URL="http://127.0.0.1:9/simple", PIP_RETRIES="0",
                    PIP_TIMEOUT="2", PIP_FIND_LINKS="", PIP_NO_CACHE_DIR="1")
    line = _one_line_error(result)
    assert line.startswith("setup: could not install the pinned packages")


def _imported_roots(package_dir: pathlib.Path) -> set[str]:
    roots = set()
    for path in package_dir.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                roots |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                roots.add(node.module.split(".")[0])
    return roots - set(sys.stdlib_module_names)


@pytest.mark.parametrize("name", ["hop_sim", "hop_control"])
def test_package_xml_declares_what_the_package_imports_and_nothing_else(name):
    package_dir = ROOT / "src" / name
    declared = {dep.name for dep in parse_package(str(package_dir)).exec_depends}
    comments = " ".join(re.findall(r"<!--(.*?)-->", (package_dir / "package.xml").read_text(), re.S))
    needed = set()
    for root in _imported_roots(package_dir / name) - {name}:
        if root in PYPI_ONLY:
            assert re.search(rf"(?<![\w-]){re.escape(PYPI_ONLY[root])}(?![\w-])", comments), \
                f"{name} imports {root}: its package.xml must name the PyPI package {PYPI_ONLY[root]}"
        else:
            needed.add(ROSDEP_KEYS.get(root, root))
    assert needed - declared == set(), f"{name} imports these undeclared"
    assert declared - needed == {dep for (pkg, dep) in NOT_IMPORTED if pkg == name}


def test_hop_sim_does_not_depend_on_hop_control():
    package = parse_package(str(ROOT / "src" / "hop_sim"))
    assert "hop_control" not in {dep.name for dep in package.build_depends + package.exec_depends}


def test_setup_py_installs_every_config_file(monkeypatch):
    arguments = {}
    monkeypatch.setattr(setuptools, "setup", lambda **kwargs: arguments.update(kwargs))
    monkeypatch.chdir(ROOT / "src" / "hop_sim")
    runpy.run_path("setup.py")
    installed = {(dest, pathlib.Path(source).resolve()) for dest, sources in arguments["data_files"]
                 for source in sources}
    # config/x.yaml -> share/hop_sim/config/, config/studies/x.yaml -> share/hop_sim/config/studies/
    expected = {(f"share/hop_sim/{p.parent.relative_to(ROOT)}", p.resolve()) for p in (ROOT / "config").rglob("*.yaml")}
    assert expected and expected <= installed
