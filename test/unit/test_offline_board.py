"""learn_offline --harness --board FILE: the board's harness generated into RUN_DIR/board_plan
and learned from it (the workers' runner chained in the plan's order); a board it refuses ends
with exit 2 and nothing written; a resume whose board now generates other tasks is refused."""

from __future__ import annotations

import copy
import json
from pathlib import Path as FsPath

import yaml

from harness_learning.harness import directory as harness_dir
from harness_learning.harness import generation
from harness_learning.harness import plan as harness_plan
from harness_learning.sim.offline import world_cell
from harness_learning.sim.offline.harness import BOARD_PLAN, main
from harness_learning.sim.offline.learn import DEFAULT_BOARD
from harness_learning.tasks.path import load_task

# Two trials (one generation of two) per sub-path: --stop-after 2 stops after spc1.
ARGS = ["--harness", "--workers", "1", "--budget", "2", "--population", "2", "--elite", "1",
        "--learner", "ga", "--seed", "5", "--no-report", "--evaluation-runs", "0"]


def board_file(tmp_path: FsPath, edit=None) -> FsPath:
    raw = yaml.safe_load(DEFAULT_BOARD.read_text())
    if edit is not None:
        raw = copy.deepcopy(raw)
        edit(raw)
    path = tmp_path / "board.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def test_a_board_learn_offline_refuses_exits_2_and_writes_nothing(tmp_path, capsys) -> None:
    bad = board_file(tmp_path, lambda r: r["cables"]["spc"].__setitem__("route", ["clip5"]))
    code = main([*ARGS, "--board", str(bad), "--run-dir", str(tmp_path / "run")])
    assert code == generation.INVALID_BOARD
    assert "cables.spc.route[0] = 'clip5': unknown clip" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_the_boards_generated_harness_is_learned_and_a_changed_board_not_resumed(
        tmp_path, capsys) -> None:
    board = board_file(tmp_path)
    run = tmp_path / "run"
    assert main([*ARGS, "--board", str(board), "--run-dir", str(run), "--stop-after", "2"]) == 3
    out = capsys.readouterr().out
    assert f"harness {run / BOARD_PLAN / 'harness.yaml'} in {run}" in out
    generated = generation.plan_board(board.resolve())
    plan = harness_plan.load_plan(run / BOARD_PLAN / "harness.yaml")
    assert plan.names == [g.task.name for g in generated.tasks]
    for g in generated.tasks:
        assert load_task(run / BOARD_PLAN / "tasks" / f"{g.task.name}.yaml") == g.task
    assert yaml.safe_load((run / harness_dir.PLAN_FILE).read_text()) == plan.to_dict()
    trials = [json.loads(x) for x in (run / "spc1" / "trials.jsonl").read_text().splitlines()]
    assert [t["trial"] for t in trials] == [0, 1]
    assert load_task(run / "spc1" / "task.yaml").initial_path == generated.task(
        "spc1").initial_path  # learned from the generated task, not config/tasks/spc1.yaml

    before = {f: f.read_text() for f in (run / BOARD_PLAN).rglob("*.yaml")}
    moved = board_file(tmp_path, lambda r: r["clips"]["clip2"].__setitem__(
        "position", [0.5, -0.17]))
    code = main([*ARGS, "--board", str(moved), "--run-dir", str(run), "--resume"])
    assert code == 1
    assert "the board changed since the run began" in capsys.readouterr().err
    assert {f: f.read_text() for f in (run / BOARD_PLAN).rglob("*.yaml")} == before


def test_a_worlds_runner_chains_the_tasks_in_the_specs_order(tmp_path) -> None:
    out = tmp_path / "plan"
    generation.write_harness(generation.plan_board(DEFAULT_BOARD), out)
    order = ("spc1", "spc2", "tpc1", "tpc2", "epc1", "epc2")
    spec = world_cell.WorldSpec(str(DEFAULT_BOARD), "spc1", tasks_dir=str(out / "tasks"),
                                noise=False, task_order=order[::-1])
    world_cell.setup_worker(spec)
    assert world_cell._Worker.runner.task_order == order[::-1]
    assert not spec.same_world(world_cell.WorldSpec(str(DEFAULT_BOARD), "spc1",
                                                    tasks_dir=str(out / "tasks"), noise=False))
