"""Every executable of the package resolves to exactly one file through rosrun and roslaunch,
and nothing in the repository makes a `find -L` from its root loop.

Runs in the package environment (scripts/env.sh): the devel space of $HL_WS.
"""

import os
import re
import subprocess
from pathlib import Path

import pytest
import roslib.packages

ROOT = Path(__file__).resolve().parents[2]
CMAKE = (ROOT / "CMakeLists.txt").read_text()


def python_nodes() -> list[str]:
    block = re.search(r"set\(PYTHON_NODES\s+(.*?)\)", CMAKE, re.S).group(1)
    return [Path(line.strip()).name for line in block.splitlines() if line.strip()]


def cpp_executables() -> list[str]:
    return re.findall(r"^add_executable\((\w+)", CMAKE, re.M)


EXECUTABLES = python_nodes() + cpp_executables()


def devel_lib() -> Path:
    return Path(os.environ["HL_WS"]) / "devel" / "lib" / "harness_learning"


def test_every_node_file_is_installed():
    assert sorted(python_nodes()) == sorted(p.name for p in (ROOT / "nodes").iterdir())


def test_no_link_in_the_repository_makes_find_loop():
    legacy = ROOT / ".ws"
    assert not legacy.exists(), (f"{legacy}: the old in-tree catkin workspace (its "
                                 "src/harness_learning links back to the repository); remove it: "
                                 f"the workspace is now {os.environ['HL_WS']}")
    out = subprocess.run(["find", "-L", str(ROOT), "-name", "no_such_file"],
                         capture_output=True, text=True, timeout=300)
    assert "loop" not in out.stderr, out.stderr[:2000]


@pytest.mark.parametrize("name", EXECUTABLES)
def test_rosrun_resolves_one_executable(name):
    # --prefix echo: rosrun prints the one file it would execute instead of running it.
    out = subprocess.run(["rosrun", "--prefix", "echo", "harness_learning", name],
                         capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert out.returncode == 0 and out.stderr == "", out.stdout + out.stderr
    assert out.stdout.splitlines() == [str(devel_lib() / name)]


@pytest.mark.parametrize("name", EXECUTABLES)
def test_roslaunch_resolves_the_same_executable(name):
    found = roslib.packages.find_node("harness_learning", name)
    assert found and found[0] == str(devel_lib() / name), found


def test_rosrun_runs_a_node():
    out = subprocess.run(["rosrun", "harness_learning", "report", "--help"],
                         capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert out.returncode == 0 and "usage: report" in out.stdout, out.stdout + out.stderr
