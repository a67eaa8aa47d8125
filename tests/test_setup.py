"""The setup script stops with one clear line when a requirement is missing."""

import os
import pathlib
import subprocess

from conftest import ROOT

SETUP = ROOT / "tools" / "setup.sh"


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
