"""harness.generation (plan_board): the harness and its tasks from the board file alone —
chained, on the channel axis, boxes in the reachable free space, deterministic and fast —
and plan_board and board_check refusing an invalid board (exit 2, nothing written or run).
board_check's run of the thesis' board is test/board/test_board_check.py (`make board-check`)."""

from __future__ import annotations

import copy
import itertools
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from harness_learning.board.layout import board_from_dict, default_board_yaml, load_board
from harness_learning.board.routes import clip_footprint, connector_footprint, polygon_distance
from harness_learning.board.routing import reachable
from harness_learning.board.scene import clip_box
from harness_learning.common.rotations import quaternion_to_matrix
from harness_learning.harness import generation
from harness_learning.harness import plan as harness_plan
from harness_learning.robot.config import default_robot_config
from harness_learning.robot.description import panda_kinematics
from harness_learning.tasks.path import load_task
from harness_learning.vision import clip_check

BOARD = default_board_yaml()
ROOT = BOARD.parents[1]


@pytest.fixture(scope="module")
def harness() -> generation.GeneratedHarness:
    return generation.plan_board(BOARD)


@pytest.fixture(scope="module")
def raw() -> dict:
    return yaml.safe_load(BOARD.read_text())


def board_file(tmp_path: Path, raw: dict, name: str = "board.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def test_the_thesis_board_gives_its_six_sub_paths_in_harness_order(harness) -> None:
    assert harness.cables == (("spc", ("spc1", "spc2")), ("tpc", ("tpc1", "tpc2")),
                              ("epc", ("epc1", "epc2")))
    assert [(t.task.name, t.task.clip) for t in harness.tasks] == [
        ("spc1", "clip1"), ("spc2", "clip2"), ("tpc1", "clip1"), ("tpc2", "clip2"),
        ("epc1", "clip1"), ("epc2", "clip2")]


def test_each_sub_path_chains_from_the_one_before(harness) -> None:
    tasks = [t.task for t in harness.tasks]
    assert tasks[0].initial_state is None
    for before, task in itertools.pairwise(tasks):
        assert task.initial_state == f"{before.name}_done"
        if task.cable == before.cable:
            assert task.start == before.end  # fingers still closed: no re-grasp


def test_sub_path_1_starts_on_the_lying_bundle_near_its_connector(harness) -> None:
    board = load_board(BOARD)
    for g in harness.tasks:
        if not g.points.first:
            continue
        cable = board.cables[g.task.cable]
        x, y = cable.connector_position
        start = np.asarray(g.task.start)
        assert np.hypot(start[0] - x, start[1] - y) == pytest.approx(0.10)
        assert start[2] == pytest.approx(0.5 * cable.diameter + 0.001)


def test_insertion_points_lie_on_the_channel_axis_with_the_fingers_along_it(harness) -> None:
    board = load_board(BOARD)
    for g in harness.tasks:
        clip = board.clips[g.task.clip]
        n = g.task.n_points
        fixed = {w.index: w for w in g.task.waypoints if not w.mutable and w.index >= n - 3}
        for point in (g.task.end, fixed[n - 3].position, fixed[n - 2].position):
            assert point[:2] == pytest.approx(clip.position, abs=1e-9)
        assert g.task.end[2] < fixed[n - 2].position[2] < fixed[n - 3].position[2]
        rotation = quaternion_to_matrix(g.task.orientation)
        along = np.array([*clip.axis, 0.0])
        assert abs(float(rotation[:, 0] @ along)) == pytest.approx(1.0, abs=1e-6)
        np.testing.assert_allclose(rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-6)  # fingers down


def test_the_thesis_orientation_is_the_hand_made_tasks(harness) -> None:
    hand = load_task(ROOT / "config" / "tasks" / "spc1.yaml")
    for g in harness.tasks:
        np.testing.assert_allclose(g.task.orientation, hand.orientation, atol=2e-6)


def test_every_mutable_box_lies_in_the_reachable_free_space(harness) -> None:
    board, robot = load_board(BOARD), default_robot_config()
    kinematics = panda_kinematics(robot)
    seed = np.asarray(robot.arm.ready_pose)
    a, lo, hi = board.area, robot.server.workspace_min, robot.server.workspace_max
    parts = [(clip_footprint(c), 2 * clip_box(c).half_extents[2]) for c in board.clips.values()]
    parts += [(connector_footprint(c), c.connector_size[2]) for c in board.cables.values()]
    boxes = 0
    for g in harness.tasks:
        radius = 0.5 * board.cables[g.task.cable].diameter
        for w in g.task.initial_path.waypoints:
            if not w.mutable:
                continue
            boxes += 1
            assert w.bound >= 0.002
            for corner in (np.asarray(w.centre) + w.bound * np.array([sx, sy, sz])
                           for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)):
                x, y, z = corner
                assert a.x_min <= x <= a.x_max and a.y_min <= y <= a.y_max, (g.task.name, w)
                assert np.all(corner >= lo) and np.all(corner <= hi), (g.task.name, w)
                assert z >= radius - 1e-9, (g.task.name, w)
                for footprint, height in parts:
                    gap = polygon_distance(((x, y),), footprint)
                    assert gap >= radius or z >= height + radius, (g.task.name, w, corner)
                assert reachable(kinematics, corner, g.task.orientation, seed) == "", corner
    assert boxes >= 12  # at least the lift-off (or exit) and transport point of each sub-path


def test_the_files_read_back_to_the_same_tasks_and_harness(harness, tmp_path) -> None:
    generation.write_harness(harness, tmp_path)
    for g in harness.tasks:
        assert load_task(tmp_path / "tasks" / f"{g.task.name}.yaml") == g.task
    plan = harness_plan.load_plan(tmp_path / "harness.yaml")
    assert plan.names == [g.task.name for g in harness.tasks]
    assert [c.clips for c in plan.cables] == [("clip1", "clip2")] * 3


def test_generation_is_deterministic_and_takes_under_a_second() -> None:
    texts = []
    for _ in range(2):
        started = time.perf_counter()
        h = generation.plan_board(BOARD)
        assert time.perf_counter() - started <= 1.0
        texts.append([generation.harness_text(h)] + [generation.task_text(g, h.board_file)
                                                    for g in h.tasks])
    assert texts[0] == texts[1]


def three_clip_board(raw: dict) -> dict:
    """spc through three clips, tpc through two, epc through one (clip1 shared by all)."""
    r = copy.deepcopy(raw)
    r["clips"]["clip1"]["position"] = [0.5, 0.05]
    r["clips"]["clip2"]["position"] = [0.5, -0.09]
    r["clips"]["clip3"] = {**copy.deepcopy(r["clips"]["clip2"]), "position": [0.5, -0.22]}
    r["cables"]["spc"]["route"] = ["clip1", "clip2", "clip3"]
    r["cables"]["tpc"]["route"] = ["clip1", "clip2"]
    r["cables"]["epc"]["route"] = ["clip1"]
    return r


def test_routes_of_one_two_and_three_clips_give_a_sub_path_per_clip(raw, tmp_path) -> None:
    h = generation.plan_board(board_file(tmp_path, three_clip_board(raw)))
    assert h.cables == (("spc", ("spc1", "spc2", "spc3")), ("tpc", ("tpc1", "tpc2")),
                        ("epc", ("epc1",)))
    assert h.task("epc1").initial_state == "tpc2_done"
    generation.write_harness(h, tmp_path / "out")
    plan = harness_plan.load_plan(tmp_path / "out" / "harness.yaml")
    assert [c.clips for c in plan.cables] == [("clip1", "clip2", "clip3"), ("clip1", "clip2"),
                                              ("clip1",)]
    assert [s.in_cable for s in plan.cables[0].sub_paths] == [0, 1, 2]
    assert harness_plan.insertions_due(plan, 2)[-1] == ("epc", "clip1")
    board = board_from_dict(three_clip_board(raw))
    assert board.clips["clip3"].routing == ("spc",)
    assert board.clips["clip2"].routing == ("spc", "tpc")
    assert h.task("tpc2").end[2] == pytest.approx(board.clips["clip2"].floor + 0.006 + 0.0035)


def test_a_route_that_turns_the_fingers_is_joined_per_orientation(raw, tmp_path) -> None:
    r = copy.deepcopy(raw)
    r["clips"]["clip2"].update(position=[0.57, -0.16], yaw=1.309)  # 75°
    h = generation.plan_board(board_file(tmp_path, r))
    spc = [h.task("spc1"), h.task("spc2")]
    assert spc[0].orientation != spc[1].orientation
    generation.write_harness(h, tmp_path / "out")
    with pytest.raises(harness_plan.HarnessError, match=r"spc2\.yaml: orientation = .* one "
                                                        r"orientation"):
        harness_plan.load_plan(tmp_path / "out" / "harness.yaml")
    plan = harness_plan.load_plan(tmp_path / "out" / "harness.yaml", one_orientation=False)
    pieces = harness_plan.join_sub_paths([t.initial_path for t in spc], "spc")
    assert [p.name for p in pieces] == ["spc.1", "spc.2"]
    assert pieces[0].waypoints[-1] == pieces[1].waypoints[0]
    same = harness_plan.join_sub_paths([h.task("spc1").initial_path], "spc")
    assert [p.name for p in same] == ["spc"]
    assert len(plan.sub_paths) == 6


def run_plan_board(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["rosrun", "harness_learning", "plan_board", *args],
                          capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)


def test_plan_board_writes_the_harness_and_its_tasks(tmp_path) -> None:
    out = run_plan_board(str(BOARD), "--out", str(tmp_path / "plan"))
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in (tmp_path / "plan" / "tasks").iterdir()) == [
        "epc1.yaml", "epc2.yaml", "spc1.yaml", "spc2.yaml", "tpc1.yaml", "tpc2.yaml"]
    assert harness_plan.load_plan(tmp_path / "plan" / "harness.yaml").names[0] == "spc1"
    camera = clip_check.load_camera_config(tmp_path / "plan" / "camera.yaml")
    assert camera == clip_check.load_camera_config()  # the thesis' regions, as World computes


def test_the_camera_regions_follow_the_clips_as_the_simulation_sees_them(raw, tmp_path) -> None:
    from harness_learning.sim import World, load_board_config

    r = copy.deepcopy(raw)
    r["clips"]["clip2"].update(position=[0.57, -0.16], yaw=1.309)
    h = generation.plan_board(board_file(tmp_path, r))
    generation.write_harness(h, tmp_path / "out")
    regions = clip_check.load_camera_config(tmp_path / "out" / "camera.yaml").clip_regions
    world = World(load_board_config(board_file(tmp_path, r)), noise=False)
    for clip in ("clip1", "clip2"):
        roi = regions[clip]
        assert (roi.x, roi.y, roi.width, roi.height) == world.clip_region_px(clip, margin=0.025)
    assert (regions["clip2"].x, regions["clip2"].width) != (439, 67)  # moved with the clip
    assert generation.changed_files(h, tmp_path / "out") == []
    (tmp_path / "out" / "tasks" / "tpc1.yaml").write_text("edited\n")
    assert generation.changed_files(h, tmp_path / "out") == [tmp_path / "out" / "tasks" /
                                                             "tpc1.yaml"]


def test_plan_board_refuses_an_invalid_board_with_exit_2_and_writes_nothing(raw,
                                                                            tmp_path) -> None:
    r = copy.deepcopy(raw)
    r["cables"]["tpc"]["route"] = ["clip1", "clip7"]
    out = run_plan_board(str(board_file(tmp_path, r)), "--out", str(tmp_path / "plan"))
    assert out.returncode == 2
    assert "cables.tpc.route[1] = 'clip7': unknown clip" in out.stderr
    assert not (tmp_path / "plan").exists()


def test_board_check_refuses_an_invalid_board_before_running_anything(raw, tmp_path) -> None:
    r = copy.deepcopy(raw)
    r["cables"]["epc"]["length"] = 0.2
    out = subprocess.run(["rosrun", "harness_learning", "board_check",
                          str(board_file(tmp_path, r)), "--json", str(tmp_path / "c.json")],
                         capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert out.returncode == 2
    assert "cables.epc.length = 0.2: the route" in out.stderr
    assert "task " not in out.stdout and not (tmp_path / "c.json").exists()
