"""/harness/harness_paths markers (harness_learning.ros.harness_markers): every sub-path of
config/harness.yaml, learned paths only once learned, the current one highlighted."""

from __future__ import annotations

from pathlib import Path as FsPath

import numpy as np
import pytest
import yaml
from visualization_msgs.msg import Marker

from harness_learning.harness import directory as harness_dir
from harness_learning.harness import plan as harness_plan
from harness_learning.learning.memory import RunMemory
from harness_learning.ros import harness_markers as hm
from harness_learning.ros import path_markers

ROOT = FsPath(__file__).resolve().parents[2]
CONFIG = ROOT / "config" / "harness.yaml"
NAMES = ["spc1", "spc2", "tpc1", "tpc2", "epc1", "epc2"]


def by_key(array) -> dict[tuple[str, int], Marker]:
    return {(m.ns, m.id): m for m in array.markers if m.action == Marker.ADD}


def learned_dir(tmp_path: FsPath, plan: harness_plan.HarnessPlan, names: list[str]
                ) -> tuple[harness_dir.HarnessDir, harness_dir.HarnessState]:
    """A harness directory whose sub-paths `names` are finished, each with a best path whose
    first mutable point is moved 1 mm in x (RunMemory.save_best, as the learning writes it)."""
    hdir = harness_dir.HarnessDir(tmp_path / "run", plan)
    state = hdir.begin(False)
    for sub in plan.sub_paths:
        if sub.name not in names:
            continue
        path = sub.task.initial_path
        k = path.mutable_indices[0]
        moved = path.moved(k, path.positions[k] + np.array([0.001, 0.0, 0.0]))
        hdir.run_dir(sub.name).mkdir(parents=True)
        RunMemory(hdir.run_dir(sub.name)).save_best(sub.task, moved)
        state = harness_dir.HarnessState({**state.finished, sub.name: {"reasons": {}, "trials": 1,
                                                                   "time": 0.0}})
    return hdir, state


def test_every_sub_path_has_its_initial_path_and_a_label_the_learned_only_once_learned(
        tmp_path):
    plan = harness_plan.load_plan(CONFIG)
    hdir, state = learned_dir(tmp_path, plan, ["spc1", "spc2"])
    array = hm.harness_marker_array(hm.harness_lines(plan, hdir, state, "tpc1"), ["tpc1"])
    assert array.markers[0].action == Marker.DELETEALL
    markers = by_key(array)
    assert sorted({ns for ns, _ in markers}) == sorted(NAMES)
    for sub in plan.sub_paths:
        initial = markers[(sub.name, hm.INITIAL_ID)]
        assert initial.type == Marker.LINE_STRIP
        assert initial.header.frame_id == sub.task.frame == "panda_link0"
        got = np.array([[p.x, p.y, p.z] for p in initial.points])
        np.testing.assert_allclose(got, sub.task.initial_path.positions)
        assert (initial.color.r, initial.color.g, initial.color.b) == pytest.approx(
            (path_markers.RED.r, path_markers.RED.g, path_markers.RED.b))
        label = markers[(sub.name, hm.LABEL_ID)]
        assert label.type == Marker.TEXT_VIEW_FACING and sub.name in label.text
        assert label.pose.position.z == pytest.approx(sub.task.start[2] + hm.LABEL_LIFT)
        learned = markers.get((sub.name, hm.LEARNED_ID))
        if sub.name in ("spc1", "spc2"):
            assert learned is not None and learned.color.g > learned.color.r
            pts = np.array([[p.x, p.y, p.z] for p in learned.points])
            np.testing.assert_allclose(pts, hdir.learned_path(sub.name).positions)
            k = sub.task.initial_path.mutable_indices[0]
            assert pts[k, 0] - sub.task.initial_path.positions[k, 0] == pytest.approx(0.001)
            assert label.text == f"{sub.index + 1} {sub.name} (learned)"
        else:
            assert learned is None, sub.name
    assert markers[("tpc1", hm.LABEL_ID)].text == "3 tpc1 (learning)"


def test_the_current_sub_path_is_highlighted_the_others_dimmed(tmp_path):
    plan = harness_plan.load_plan(CONFIG)
    hdir, state = learned_dir(tmp_path, plan, ["spc1", "spc2"])
    markers = by_key(hm.harness_marker_array(hm.harness_lines(plan, hdir, state, "tpc1"),
                                             ["tpc1"]))
    for name in NAMES:
        line = markers[(name, hm.INITIAL_ID)]
        if name == "tpc1":
            assert (line.scale.x, line.color.a) == (hm.HIGHLIGHT_WIDTH, 1.0)
        else:
            assert line.scale.x == hm.DIM_WIDTH < hm.HIGHLIGHT_WIDTH
            assert line.color.a == pytest.approx(hm.DIM_ALPHA)
    assert markers[("spc1", hm.LEARNED_ID)].color.a == pytest.approx(hm.DIM_ALPHA)
    assert (markers[("tpc1", hm.LABEL_ID)].scale.z
            > markers[("spc1", hm.LABEL_ID)].scale.z)


def test_the_final_run_highlights_the_cable_and_the_done_harness_all(tmp_path):
    plan = harness_plan.load_plan(CONFIG)
    hdir, state = learned_dir(tmp_path, plan, NAMES)
    lines = hm.harness_lines(plan, hdir, state)
    routed = by_key(hm.harness_marker_array(lines, ["tpc1", "tpc2"]))
    widths = {n: routed[(n, hm.LEARNED_ID)].scale.x for n in NAMES}
    assert widths == {n: hm.LEARNED_SCALE * (hm.HIGHLIGHT_WIDTH if n.startswith("tpc")
                                             else hm.DIM_WIDTH) for n in NAMES}
    done = by_key(hm.harness_marker_array(lines))
    assert len(done) == 3 * len(NAMES)
    assert {(m.id, m.scale.x) for m in done.values() if m.type == Marker.LINE_STRIP} == {
        (hm.INITIAL_ID, hm.HIGHLIGHT_WIDTH),
        (hm.LEARNED_ID, hm.LEARNED_SCALE * hm.HIGHLIGHT_WIDTH)}


def test_an_unknown_highlight_is_refused_naming_it(tmp_path):
    plan = harness_plan.load_plan(CONFIG)
    hdir, state = learned_dir(tmp_path, plan, [])
    with pytest.raises(ValueError, match=r"highlight 'xpc1' is not a sub-path"):
        hm.harness_marker_array(hm.harness_lines(plan, hdir, state), ["xpc1"])


def test_the_harness_rviz_config_shows_the_board_the_robot_and_every_sub_path():
    from harness_learning.ros.harness_supervisor import PATHS_TOPIC

    config = yaml.safe_load((ROOT / "rviz" / "harness.rviz").read_text())
    displays = config["Visualization Manager"]["Displays"]
    assert "rviz/RobotModel" in [d["Class"] for d in displays]
    arrays = {d["Marker Topic"]: d for d in displays if d["Class"] == "rviz/MarkerArray"}
    assert arrays["/harness/board"]["Enabled"] is True
    paths = arrays[PATHS_TOPIC]
    assert paths["Enabled"] is True
    assert sorted(paths["Namespaces"]) == sorted(harness_plan.load_plan(CONFIG).names)
    assert all(paths["Namespaces"].values())
    launch = (ROOT / "launch" / "harness.launch").read_text()
    assert "rviz/harness.rviz" in launch
