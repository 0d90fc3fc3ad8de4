"""The README's command blocks work as written.

Every ```bash block of README.md is run, from the repository root, in `bash -e` on a master of
its own (a free port), unless the line before it says otherwise:
  <!-- readme-test: dry-run: WHY -->  each `roslaunch` line is resolved with `roslaunch --nodes`
      and its `name:=value` args must be declared by the launch file; each `rosrun` line must
      resolve one executable (`rosrun --prefix echo`); any other command must exist on PATH.
      For blocks that need a display or run for long.
  <!-- readme-test: skip: WHY -->  not run (docker, the robot, the suite itself).
"""

import os
import re
import shlex
import socket
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FENCE = re.compile(r"^```(\w*)\s*$")
MARK = re.compile(r"^<!--\s*readme-test:\s*(skip|dry-run)\s*:?\s*(.*?)\s*-->\s*$")
BUILTINS = {"source", ".", "cd", "export", "set", "unset"}


def readme_blocks() -> list[tuple[int, str, str, str]]:
    """(line number, mode run/dry-run/skip, reason, text) of every bash block of README.md."""
    lines = (ROOT / "README.md").read_text().splitlines()
    blocks, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        end = next(j for j in range(i + 1, len(lines)) if lines[j].startswith("```"))
        if m.group(1) in ("bash", "sh"):
            prev = next((lines[j] for j in range(i - 1, -1, -1) if lines[j].strip()), "")
            mark = MARK.match(prev)
            mode, why = (mark.group(1), mark.group(2)) if mark else ("run", "")
            blocks.append((i + 1, mode, why, "\n".join(lines[i + 1:end])))
        i = end + 1
    return blocks


def commands(text: str) -> list[list[str]]:
    """The block's commands as argument lists ($PWD expanded; comments, `&` dropped)."""
    joined = re.sub(r"\\\n", " ", text)
    out = []
    for line in joined.splitlines():
        words = shlex.split(line.replace("$PWD", str(ROOT)), comments=True)
        if words and words[-1] == "&":
            words = words[:-1]
        if words:
            out.append(words)
    return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("", 0))
        return s.getsockname()[1]


def declared_args(package: str, launch: str) -> set[str]:
    out = subprocess.run(["roslaunch", "--ros-args", package, launch], capture_output=True,
                         text=True, timeout=120, check=True)
    return set(re.findall(r"^  (\w+)[ :]", out.stdout, re.M))


def dry_run(words: list[str]) -> None:
    tool = words[0]
    if tool == "roslaunch":
        package, launch, *args = words[1:]
        given = {a.split(":=", 1)[0] for a in args if ":=" in a}
        unknown = given - declared_args(package, launch)
        assert not unknown, f"{launch} declares no arg {sorted(unknown)}: {shlex.join(words)}"
        out = subprocess.run(["roslaunch", "--nodes", package, launch, *args],
                             capture_output=True, text=True, timeout=120)
        assert out.returncode == 0 and out.stdout.strip(), out.stdout + out.stderr
    elif tool == "rosrun":
        out = subprocess.run(["rosrun", "--prefix", "echo", *words[1:3]], capture_output=True,
                             text=True, timeout=300, stdin=subprocess.DEVNULL)
        assert out.returncode == 0 and len(out.stdout.splitlines()) == 1, out.stdout + out.stderr
    elif tool not in BUILTINS:
        found = subprocess.run(["bash", "-c", f"command -v {shlex.quote(tool)}"],
                               capture_output=True, text=True)
        assert found.returncode == 0, f"{tool}: not on PATH ({shlex.join(words)})"


BLOCKS = readme_blocks()


def test_the_readme_has_blocks_of_each_kind():
    assert {mode for _, mode, _, _ in BLOCKS} == {"run", "dry-run", "skip"}
    assert all(why for _, mode, why, _ in BLOCKS if mode != "run"), "a mark without a reason"


@pytest.mark.parametrize("line, mode, why, text", BLOCKS,
                         ids=[f"README.md:{b[0]}-{b[1]}" for b in BLOCKS])
def test_readme_block(line, mode, why, text):
    if mode == "skip":
        pytest.skip(f"README.md:{line}: {why}")
    if mode == "dry-run":
        for words in commands(text):
            dry_run(words)
        return
    env = dict(os.environ, ROS_MASTER_URI=f"http://localhost:{free_port()}")
    out = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", text], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=1200,
                         stdin=subprocess.DEVNULL)
    assert out.returncode == 0, (f"README.md:{line} failed ({out.returncode}):\n"
                                 f"{out.stdout[-3000:]}\n{out.stderr[-3000:]}")
