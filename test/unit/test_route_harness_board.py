"""route_harness board:=FILE: the board's harness generated into RUN_DIR/board_plan before the
launch, and harness.launch given its harness config, tasks, camera regions, first task and task
order (roslaunch's parameters checked); a board it refuses exits 2 with nothing launched or
written; a plan the board no longer gives is refused."""

from __future__ import annotations

import copy
import subprocess
from pathlib import Path

import pytest
import yaml

from harness_learning.board.fields import BoardConfigError
from harness_learning.board.layout import default_board_yaml
from harness_learning.harness import generation
from harness_learning.harness import plan as harness_plan
from harness_learning.ros.launcher import harness_board_arguments

BOARD = default_board_yaml()


def board_file(tmp_path: Path, edit=None, name: str = "board.yaml") -> Path:
    raw = copy.deepcopy(yaml.safe_load(BOARD.read_text()))
    if edit is not None:
        edit(raw)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def three_cables_one_clip(r: dict) -> None:
    """tpc through clip1 only: the sub-paths spc1, spc2, tpc1, epc1, epc2."""
    r["cables"]["tpc"]["route"] = ["clip1"]


def test_without_a_board_the_arguments_are_the_launchs(tmp_path) -> None:
    args = ["run_dir:=/tmp/x", "budget:=4"]
    assert harness_board_arguments(args) == args
    given = ["board:=b.yaml", "harness_config:=h.yaml"]
    assert harness_board_arguments(given) == given  # a harness config given: used as it is


def test_a_board_gives_the_launch_its_generated_harness(tmp_path) -> None:
    board = board_file(tmp_path, three_cables_one_clip)
    run = tmp_path / "run"
    args = harness_board_arguments([f"board:={board}", f"run_dir:={run}", "budget:=4"])
    plan_dir = run / generation.PLAN_DIR
    assert args == ["budget:=4", f"board:={board}", f"run_dir:={run}",
                    f"harness_config:={plan_dir / 'harness.yaml'}",
                    f"tasks_dir:={plan_dir / 'tasks'}",
                    f"camera_config:={plan_dir / 'camera.yaml'}",
                    "first_task:=spc1", "task_order:=[spc1, spc2, tpc1, epc1, epc2]"]
    plan = harness_plan.load_plan(plan_dir / "harness.yaml")
    assert plan.names == ["spc1", "spc2", "tpc1", "epc1", "epc2"]
    dump = subprocess.run(["roslaunch", "--dump-params", "harness_learning", "harness.launch",
                           *args], capture_output=True, text=True, timeout=60, check=True)
    params = yaml.safe_load(dump.stdout)
    assert params["/sim_node/board"] == str(board)
    assert params["/sim_node/tasks_dir"] == str(plan_dir / "tasks")
    assert params["/sim_node/task"] == "spc1"
    assert params["/sim_node/task_order"] == ["spc1", "spc2", "tpc1", "epc1", "epc2"]
    assert params["/harness_supervisor/harness_config"] == str(plan_dir / "harness.yaml")
    assert params["/harness_supervisor/camera_config"] == str(plan_dir / "camera.yaml")
    assert params["/harness_supervisor/run_dir"] == str(run)

    again = harness_board_arguments([f"board:={board}", f"run_dir:={run}", "resume:=true"])
    assert f"harness_config:={plan_dir / 'harness.yaml'}" in again  # the same board: resumed
    before = (plan_dir / "tasks" / "spc1.yaml").read_text()
    moved = board_file(tmp_path, lambda r: (three_cables_one_clip(r), r["clips"]["clip2"].update(
        position=[0.5, -0.17])))  # the same file, another board
    with pytest.raises(harness_plan.HarnessError, match="the board changed since the run"):
        harness_board_arguments([f"board:={moved}", f"run_dir:={run}", "resume:=true"])
    assert (plan_dir / "tasks" / "spc1.yaml").read_text() == before
    with pytest.raises(harness_plan.HarnessError, match=r"first_task:=tpc1 does not go with"):
        harness_board_arguments([f"board:={board}", f"run_dir:={run}", "first_task:=tpc1"])


def test_route_harness_refuses_an_invalid_board_with_exit_2_and_launches_nothing(
        tmp_path) -> None:
    bad = board_file(tmp_path, lambda r: r["cables"]["epc"].__setitem__("route", ["clip3"]))
    with pytest.raises(BoardConfigError):
        harness_board_arguments([f"board:={bad}", f"run_dir:={tmp_path / 'run'}"])
    out = subprocess.run(["rosrun", "harness_learning", "route_harness", f"board:={bad}",
                          f"run_dir:={tmp_path / 'run'}"], capture_output=True, text=True,
                         timeout=60, stdin=subprocess.DEVNULL)
    assert out.returncode == generation.INVALID_BOARD
    assert "cables.epc.route[0] = 'clip3': unknown clip" in out.stderr
    assert not (tmp_path / "run").exists()
