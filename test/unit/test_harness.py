"""The harness plan and bookkeeping (harness_learning.harness), without ROS."""

from __future__ import annotations

import json
import shutil
from pathlib import Path as FsPath

import numpy as np
import pytest
import yaml

from harness_learning.harness import directory as harness_dir
from harness_learning.harness import plan as harness_plan
from harness_learning.learning.learners.base import TrialResult
from harness_learning.learning.memory import RunMemory
from harness_learning.learning.scoring import FAILURE_SCORE
from harness_learning.tasks import path as hl_path

ROOT = FsPath(__file__).resolve().parents[2]
CONFIG = ROOT / "config" / "harness.yaml"


def copy_config(tmp_path: FsPath) -> FsPath:
    shutil.copytree(ROOT / "config" / "tasks", tmp_path / "tasks")
    shutil.copy(CONFIG, tmp_path / "harness.yaml")
    return tmp_path / "harness.yaml"


def edit_task(config: FsPath, name: str, **fields) -> FsPath:
    file = config.parent / "tasks" / f"{name}.yaml"
    doc = yaml.safe_load(file.read_text())
    doc.update(fields)
    file.write_text(yaml.safe_dump(doc))
    return file


def add_trials(memory: RunMemory, task: hl_path.Task, n: int) -> None:
    if not memory.has_progress():
        memory.start(task)
    path = task.initial_path
    for _ in range(n):
        result = TrialResult(path=path, success=True, insertion=True,
                             forces=np.linspace(0.0, 2.0, 10), score=-1.0)
        memory.append_trial(result, 0, "squared")


def test_the_configured_plan_routes_six_sub_paths_in_order():
    plan = harness_plan.load_plan(CONFIG)
    assert plan.names == ["spc1", "spc2", "tpc1", "tpc2", "epc1", "epc2"]
    assert [s.first for s in plan.sub_paths] == [True, False] * 3
    assert [s.name for s in plan.before("tpc1")] == ["spc1", "spc2"]
    assert harness_plan.insertions_due(plan, 1) == [("spc", "clip1"), ("spc", "clip2"),
                                               ("tpc", "clip1"), ("tpc", "clip2")]


def test_a_missing_task_file_is_refused_naming_the_field_and_file(tmp_path):
    config = copy_config(tmp_path)
    (tmp_path / "tasks" / "tpc2.yaml").unlink()
    with pytest.raises(harness_plan.HarnessError, match=r"cables\[1\]\.sub_paths\[1\] = 'tpc2'.*"
                                                   r"tpc2\.yaml"):
        harness_plan.load_plan(config)


def test_a_sub_path_2_not_starting_at_sub_path_1s_end_is_refused(tmp_path):
    config = copy_config(tmp_path)
    edit_task(config, "spc2", start=[0.5, 0.021, 0.01])
    with pytest.raises(harness_plan.HarnessError, match=r"spc2\.yaml: start = .*spc1\.yaml: end"):
        harness_plan.load_plan(config)


def test_a_cable_in_two_tasks_of_the_same_clip_is_refused(tmp_path):
    config = copy_config(tmp_path)
    edit_task(config, "epc2", clip="clip1")
    with pytest.raises(harness_plan.HarnessError,
                       match=r"epc1\.yaml and .*epc2\.yaml: cable = 'epc' .* clip = 'clip1'"):
        harness_plan.load_plan(config)


def test_a_task_of_another_cable_is_refused(tmp_path):
    config = copy_config(tmp_path)
    doc = yaml.safe_load(config.read_text())
    doc["cables"][1]["sub_paths"] = ["tpc1", "spc2"]
    config.write_text(yaml.safe_dump(doc))
    with pytest.raises(harness_plan.HarnessError, match=r"spc2\.yaml: cable = 'spc', but .*cables"
                                                   r"\[1\]\.cable = 'tpc'"):
        harness_plan.load_plan(config)


@pytest.mark.parametrize("text, match", [
    ("cables: []", "cables must be a non-empty list"),
    ("cables: [{cable: spc, sub_paths: []}]", r"sub_paths must be one or more task names"),
    ("cable: []", "unknown key 'cable'"),
    ("[", "not YAML"),
])
def test_bad_configs_name_the_field(tmp_path, text, match):
    config = copy_config(tmp_path)
    config.write_text(text)
    with pytest.raises(harness_plan.HarnessError, match=match):
        harness_plan.load_plan(config)


def test_next_sub_path_and_what_a_resume_skips(tmp_path):
    plan = harness_plan.load_plan(CONFIG)
    hd = harness_dir.HarnessDir(tmp_path / "run", plan)
    state = hd.begin(resume=False)
    step = hd.next_step(state)
    assert (step.kind, step.sub_path.name, step.resume) == ("learn", "spc1", False)
    for s in plan.sub_paths[:2]:
        add_trials(RunMemory(hd.run_dir(s.name)), s.task, 3)
        state = hd.finish_sub_path(state, s.name, {"budget": True})
    tpc1 = plan.sub_paths[2]
    add_trials(RunMemory(hd.run_dir("tpc1")), tpc1.task, 2)  # stopped mid sub-path 3
    # a new process: everything from the files
    hd2 = harness_dir.HarnessDir(tmp_path / "run", plan)
    with pytest.raises(harness_plan.HarnessError, match="resume"):
        hd2.begin(resume=False)
    state2 = hd2.begin(resume=True)
    assert sorted(state2.finished) == ["spc1", "spc2"]
    assert state2.finished["spc1"]["trials"] == 3
    step = hd2.next_step(state2)
    assert (step.kind, step.sub_path.name, step.resume) == ("learn", "tpc1", True)
    with pytest.raises(ValueError, match="shut down"):
        hd2.finish_sub_path(state2, "tpc1", {"shutdown": True})
    for s in plan.sub_paths[2:]:
        state2 = hd2.finish_sub_path(state2, s.name, {"budget": True})
    step = hd2.next_step(state2)
    assert (step.kind, step.cable_index) == ("final", 0)


def test_a_resume_names_each_learned_path_and_refuses_a_missing_best_path(tmp_path):
    plan = harness_plan.load_plan(CONFIG)
    hd = harness_dir.HarnessDir(tmp_path / "run", plan)
    state = hd.begin(resume=False)
    (spc1, spc2) = plan.cables[0].sub_paths
    memory = RunMemory(hd.run_dir("spc1"))
    add_trials(memory, spc1.task, 2)
    memory.save_best(spc1.task, spc1.task.initial_path, -1.0)
    state = hd.finish_sub_path(state, "spc1", {"budget": True})
    add_trials(RunMemory(hd.run_dir("spc2")), spc2.task, 1)  # no best path: none succeeded
    state = hd.finish_sub_path(state, "spc2", {"budget": True})
    assert (state.finished["spc1"]["best_path"], state.finished["spc2"]["best_path"]) == (
        True, False)
    resumed = harness_dir.HarnessDir(tmp_path / "run", plan)
    assert resumed.learned_sources(resumed.begin(resume=True)) == {
        "spc1": str(tmp_path / "run" / "spc1" / "best_path.yaml"),
        "spc2": f"{spc2.file} (its initial path: no successful trial)"}
    hd.best_file("spc1").unlink()  # lost after spc1 finished
    best = tmp_path / "run" / "spc1" / "best_path.yaml"
    with pytest.raises(harness_plan.HarnessError) as error:
        harness_dir.HarnessDir(tmp_path / "run", plan).begin(resume=True)
    assert str(error.value).startswith(f"{best}: missing, but {hd.state_file} has sub-path "
                                       "'spc1' finished with a learned path there")
    # A state written before "best_path" was recorded: a successful trial means it had one.
    doc = json.loads(hd.state_file.read_text())
    for entry in doc["finished"].values():
        del entry["best_path"]
    hd.state_file.write_text(json.dumps(doc))
    with pytest.raises(harness_plan.HarnessError, match=r"spc1/best_path\.yaml: missing"):
        harness_dir.HarnessDir(tmp_path / "run", plan).begin(resume=True)
    memory.trials_file.write_text("")  # spc1 without trials: nothing expected of it; spc2's
    with pytest.raises(harness_plan.HarnessError, match=r"spc2/best_path\.yaml: missing"):
        harness_dir.HarnessDir(tmp_path / "run", plan).begin(resume=True)  # trial succeeded
    failed = TrialResult(path=spc2.task.initial_path, success=False, insertion=False,
                         forces=np.zeros(0), score=FAILURE_SCORE, message="force limit exceeded")
    spc2_memory = RunMemory(hd.run_dir("spc2"))
    spc2_memory.trials_file.write_text("")
    spc2_memory.append_trial(failed, 0, "squared")
    resumed = harness_dir.HarnessDir(tmp_path / "run", plan)
    assert sorted(resumed.learned_sources(resumed.begin(resume=True))) == ["spc1", "spc2"]
    np.testing.assert_array_equal(resumed.learned_path("spc1").positions,
                                  spc1.task.initial_path.positions)


def test_a_new_harness_refuses_a_directory_with_trials(tmp_path):
    plan = harness_plan.load_plan(CONFIG)
    hd = harness_dir.HarnessDir(tmp_path, plan)
    add_trials(RunMemory(hd.run_dir("spc1")), plan.sub_paths[0].task, 1)
    with pytest.raises(harness_plan.HarnessError, match=r"spc1 already holds trials"):
        hd.begin(resume=False)


def test_resume_refuses_another_plan(tmp_path):
    config = copy_config(tmp_path / "cfg")
    hd = harness_dir.HarnessDir(tmp_path / "run", harness_plan.load_plan(config))
    hd.begin(resume=False)
    doc = yaml.safe_load(config.read_text())
    doc["cables"] = doc["cables"][:2]
    config.write_text(yaml.safe_dump(doc))
    other = harness_dir.HarnessDir(tmp_path / "run", harness_plan.load_plan(config))
    with pytest.raises(harness_plan.HarnessError, match="routes"):
        other.begin(resume=True)


def test_cable_path_joins_the_learned_sub_paths(tmp_path):
    plan = harness_plan.load_plan(CONFIG)
    hd = harness_dir.HarnessDir(tmp_path, plan)
    hd.begin(resume=False)
    one, two = plan.cables[0].sub_paths
    learned = one.task.initial_path.positions.copy()
    learned[1] += [0.002, -0.003, 0.001]
    memory = RunMemory(hd.run_dir("spc1"))
    memory.start(one.task)
    memory.save_best(one.task, _moved(one.task.initial_path, learned), -1.0)
    path = hd.cable_path(plan.cables[0])
    assert len(path) == one.task.n_points + two.task.n_points - 1
    np.testing.assert_allclose(path.positions[1], learned[1])
    np.testing.assert_allclose(path.positions[one.task.n_points:],
                               two.task.initial_path.positions[1:])


def _moved(path: hl_path.Path, positions: np.ndarray) -> hl_path.Path:
    from dataclasses import replace
    wps = tuple(replace(w, position=tuple(p)) for w, p in zip(path.waypoints, positions,
                                                              strict=True))
    return replace(path, waypoints=wps)


def test_final_run_lines_survive_a_half_line(tmp_path):
    plan = harness_plan.load_plan(CONFIG)
    hd = harness_dir.HarnessDir(tmp_path, plan)
    state = hd.begin(resume=False)
    for s in plan.sub_paths:
        state = hd.finish_sub_path(state, s.name, {"budget": True})
    cable = plan.cables[0]
    hd.append_final(cable, hd.cable_path(cable), True, [1.0, 2.0], 3.0,
                    {"spc/clip1": True, "spc/clip2": True})
    with hd.final_file.open("ab") as f:
        f.write(b'{"cable": "tpc", "ind')  # killed while writing
    assert hd.next_step(state).cable_index == 1
    cable = plan.cables[1]
    hd.append_final(cable, hd.cable_path(cable), True, [1.0], 2.0, {"tpc/clip1": False})
    records = hd.final_records()
    assert [r["cable"] for r in records] == ["spc", "tpc"]
    assert records[1]["insertions"] == {"tpc/clip1": False}
    assert all(json.loads(line) for line in hd.final_file.read_text().splitlines())


def test_eta_counts_the_rest_of_the_harness():
    plan = harness_plan.load_plan(CONFIG)
    state = harness_dir.HarnessState({"spc1": {}, "spc2": {}})
    assert harness_dir.harness_eta(plan, state, "tpc1", 1, 4, 10.0) == pytest.approx(
        (3 + 3 * 4) * 10.0)


def test_the_harness_report_has_twelve_rows_and_the_final_run(tmp_path):
    from harness_learning.harness import report as harness_report

    plan = harness_plan.load_plan(CONFIG)
    hd = harness_dir.HarnessDir(tmp_path, plan)
    state = hd.begin(resume=False)
    for s in plan.sub_paths:
        add_trials(RunMemory(hd.run_dir(s.name)), s.task, 2)
        state = hd.finish_sub_path(state, s.name, {"budget": True})
    for k, cable in enumerate(plan.cables):
        due = {f"{c}/{clip}": True for c, clip in harness_plan.insertions_due(plan, k)}
        hd.append_final(cable, hd.cable_path(cable), True, np.linspace(0.0, 3.0, 50), 4.0, due)
    assert harness_report.main([str(tmp_path)]) == 0  # rosrun harness_learning report DIR
    text = (tmp_path / "report.md").read_text()
    rows = [x for x in text.splitlines() if x.startswith("| ") and (" I |" in x or " R |" in x)]
    assert [r.split(" |")[0][2:] for r in rows] == [f"{n} {k}" for n in plan.names
                                                    for k in "IR"]
    assert "epc/clip2" in text and "NOT" not in text
    assert (tmp_path / "final_forces.png").is_file()
    assert all((tmp_path / n / "fig_6_5.png").is_file() for n in plan.names)
