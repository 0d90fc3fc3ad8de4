"""learn_offline --harness on the real simulated world: the start state of a later
sub-path is built from the earlier sub-paths' given (learned) paths, the world spec carries
them, and a whole harness learned with an interruption and a resume leaves harness.launch's
directory: six sub-path run directories with complete unique trials, none repeated, the final
run's line per cable, the harness report."""

from __future__ import annotations

import json
import pickle
import shutil
from pathlib import Path as FsPath

import numpy as np
import pytest
import yaml

from harness_learning.harness import directory as harness_dir
from harness_learning.harness import plan as harness_plan
from harness_learning.harness import report as harness_report
from harness_learning.learning.memory import RunMemory
from harness_learning.sim import World, load_board_config
from harness_learning.sim.offline.harness import OfflineHarness, OfflineSubPath, main
from harness_learning.sim.offline.learn import CONFIG, parser
from harness_learning.sim.offline.world_cell import WorldSpec, done_paths_spec
from harness_learning.sim.runner import Runner
from harness_learning.tasks.path import load_task

# Three trials per sub-path: a generation of two, then one: --stop-after 7 stops inside tpc1.
ARGS = ["--harness", "--workers", "2", "--budget", "3", "--population", "2", "--elite", "1",
        "--learner", "ga", "--seed", "3", "--no-report", "--evaluation-runs", "1"]


def _moved_spc1(runner: Runner) -> np.ndarray:
    """spc1's initial path with its mutable waypoints 4 mm higher (inside their boxes)."""
    path = runner.task("spc1").initial_path
    for i in path.mutable_indices:
        w = path.waypoints[i]
        path = path.moved(i, np.minimum(np.add(w.position, [0.0, 0.0, 0.004]), w.upper))
    return path.positions


def test_a_later_start_state_is_built_from_the_given_done_path_and_the_spec_carries_it():
    runner = Runner(World(load_board_config(CONFIG / "board.yaml"), noise=False))
    runner.prepare("spc2")  # default: from spc1's initial path
    initial = runner.world.cable_points("spc").copy()
    moved = _moved_spc1(runner)
    assert not np.array_equal(moved, runner.done_path("spc1"))
    runner.set_done_paths({"spc1": moved})
    runner.prepare("spc2")
    learned = runner.world.cable_points("spc").copy()
    # another start state (a state is built to 1e-9 m the same each time: test_sim_runner)
    assert np.max(np.linalg.norm(learned - initial, axis=1)) > 2e-4
    result = runner.run_task("spc1", positions=moved)  # that path from spc1's start again
    assert result.success, result.message
    runner.world.save_state("again")  # read as a restored state is (positions forwarded)
    runner.restore("again")
    np.testing.assert_allclose(runner.world.cable_points("spc"), learned, atol=1e-9)
    runner.set_done_paths({})  # the default again
    runner.prepare("spc2")
    np.testing.assert_allclose(runner.world.cable_points("spc"), initial, atol=1e-9)
    with pytest.raises(ValueError, match="done_paths: task 'spc9'"):
        runner.set_done_paths({"spc9": moved})
    with pytest.raises(ValueError, match=r"done_paths\['spc1'\].*\(3,\)"):
        runner.set_done_paths({"spc1": moved[0]})

    plain = WorldSpec(str(CONFIG / "board.yaml"), "spc2")
    spec = WorldSpec(str(CONFIG / "board.yaml"), "spc2",
                     done_paths=done_paths_spec({"spc1": moved}))
    assert spec != plain and spec.same_world(plain) and hash(spec) != hash(plain)
    assert pickle.loads(pickle.dumps(spec)) == spec  # what the workers get
    np.testing.assert_array_equal(spec.done_positions()["spc1"], moved)


def _lines(run_dir: FsPath) -> list[str]:
    return (run_dir / "trials.jsonl").read_text().splitlines()


def test_a_harness_stopped_in_its_third_sub_path_and_resumed_routes_every_cable(tmp_path,
                                                                                 capsys):
    root = tmp_path / "harness"
    assert main([*ARGS, "--run-dir", str(root), "--stop-after", "7"]) == 3
    state = json.loads((root / harness_dir.STATE_FILE).read_text())
    assert sorted(state["finished"]) == ["spc1", "spc2"] and state["final"] == "pending"
    before = {n: _lines(root / n) for n in ("spc1", "spc2", "tpc1")}
    assert [len(v) for v in before.values()] == [3, 3, 2]  # tpc1 in progress
    assert "harness: sub-path 3/6 tpc1, trial 2/3; ETA of the harness" in capsys.readouterr().out

    assert main([*ARGS, "--run-dir", str(root), "--resume"]) == 0
    out = capsys.readouterr().out
    assert "sub-path 1/6" not in out and "sub-path 2/6" not in out  # finished: skipped
    assert "sub-path 3/6 tpc1 (resumed from its checkpoint" in out
    plan = harness_plan.load_plan(CONFIG / "harness.yaml")
    hdir = harness_dir.HarnessDir(root, plan)
    for name in plan.names:
        lines = _lines(root / name)
        assert [json.loads(x)["trial"] for x in lines] == [0, 1, 2]  # complete, none repeated
        assert lines[:len(before.get(name, []))] == before.get(name, [])  # kept as they were
        evaluation = RunMemory(root / name).read_evaluations()
        assert [e.extra["role"] for e in evaluation] == ["initial", "result"]
        np.testing.assert_allclose(evaluation[1].result.path.positions,
                                   load_task(root / name / "best_path.yaml").initial_path.positions)
    state = hdir.read_state()
    assert state.final == "done" and sorted(state.finished) == sorted(plan.names)
    records = hdir.final_records()
    assert [r["cable"] for r in records] == ["spc", "tpc", "epc"]
    for k, (record, cable) in enumerate(zip(records, plan.cables, strict=True)):
        assert record["success"], record["message"]
        np.testing.assert_allclose(record["path"], hdir.cable_path(cable).positions)
        assert record["insertions"] == {f"{c}/{clip}": True
                                        for c, clip in harness_plan.insertions_due(plan, k)}
        assert len(record["forces"]) > 100 and record["duration"] > 1.0

    # Each later sub-path learned from the earlier ones' learned (best) paths.
    offline = OfflineHarness(parser().parse_args([*ARGS, "--run-dir", str(root), "--resume"]))
    tpc1 = plan.sub_paths[2]
    learned = {n: load_task(root / n / "best_path.yaml").initial_path.positions
               for n in ("spc1", "spc2")}
    spec = OfflineSubPath(offline._sub_args(tpc1, True), offline, tpc1).spec
    assert spec.task == "tpc1" and spec.done_paths == done_paths_spec(learned)
    assert any(not np.array_equal(learned[n], plan.sub_paths[k].task.initial_path.positions)
               for k, n in enumerate(learned))  # learning moved at least one of them

    assert harness_report.main([str(root)]) == 0
    text = (root / "report.md").read_text()
    assert "| epc2 R |" in text and "| epc | yes |" in text and "NOT" not in text
    assert main([*ARGS, "--run-dir", str(root), "--resume"]) == 0  # done: nothing repeated
    assert [len(_lines(root / n)) for n in plan.names] == [3] * 6
    assert len(hdir.final_records()) == 3


def test_a_harness_whose_task_files_do_not_chain_in_its_order_is_refused(tmp_path, capsys):
    shutil.copytree(CONFIG / "tasks", tmp_path / "tasks")
    doc = yaml.safe_load((CONFIG / "harness.yaml").read_text())
    doc["cables"] = [doc["cables"][1], doc["cables"][0], doc["cables"][2]]  # tpc before spc
    (tmp_path / "harness.yaml").write_text(yaml.safe_dump(doc))
    code = main([*ARGS, "--harness-config", str(tmp_path / "harness.yaml"),
                 "--run-dir", str(tmp_path / "run")])
    assert code == 1
    assert "tpc1.yaml: initial_state = 'spc2_done'" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
