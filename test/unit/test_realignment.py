"""Carrying tasks along with a moved board, the alignment config, and the whole detection
chain on the simulated wrist camera (marker pose from FK · hand-eye · detection)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from harness_learning.alignment.config import load_alignment_config
from harness_learning.alignment.marker import average_poses, detect_marker
from harness_learning.alignment.realignment import (
    AlignmentRecord,
    board_shift,
    marker_frame_points,
    realign_path,
    realign_task,
    shift_parameters,
)
from harness_learning.common.rotations import quaternion_multiply
from harness_learning.tasks.path import load_task

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config" / "alignment.yaml"


def _pose(rx: float, ry: float, rz: float, t: tuple[float, float, float]) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.radians([rx, ry, rz]))[0]
    pose[:3, 3] = t
    return pose


def _slide(x: float, y: float, yaw_deg: float) -> np.ndarray:
    return _pose(0.0, 0.0, yaw_deg, (x, y, 0.0))


MARKER = _pose(0.0, 0.0, -90.0, (0.345, 0.300, 0.0))


def test_planar_shift_recovers_a_slide_and_drops_tilt_noise() -> None:
    slide = _slide(0.02, -0.015, 5.0)
    noisy_new = slide @ MARKER @ _pose(0.3, -0.2, 0.0, (0.0, 0.0, 0.0002))  # tilted estimate
    planar = board_shift(MARKER, noisy_new, planar=True)
    assert np.allclose(planar[:3, :3], slide[:3, :3], atol=1e-4)
    assert np.allclose(planar[:2, 3], slide[:2, 3], atol=1e-9)
    assert planar[2, 3] == 0.0 and shift_parameters(planar)["tilt_deg"] == pytest.approx(0.0)
    full = board_shift(MARKER, noisy_new, planar=False)
    assert np.allclose(full @ MARKER, noisy_new, atol=1e-12)


def test_realigned_task_moves_every_point_and_turns_the_fingers() -> None:
    task = load_task(ROOT / "config" / "tasks" / "spc1.yaml")
    slide = _slide(0.02, -0.015, 5.0)
    moved = realign_task(task, slide)
    before, after = task.initial_path.positions, moved.initial_path.positions
    assert np.allclose(after, before @ slide[:3, :3].T + slide[:3, 3], atol=1e-12)
    assert moved.picture_position == task.picture_position
    q = np.array(moved.orientation)  # (x, y, z, w): the task's orientation, then 5° about world z
    turn = np.array([0.0, 0.0, math.sin(math.radians(2.5)), math.cos(math.radians(2.5))])
    expected = quaternion_multiply(turn, task.orientation)
    assert np.allclose(q, expected, atol=1e-12) or np.allclose(q, -expected, atol=1e-12)
    path = realign_path(task.initial_path, slide)
    assert np.allclose(path.positions, after, atol=1e-12)
    assert path.orientation == pytest.approx(moved.orientation, abs=1e-12)


def test_record_round_trip_keeps_the_marker_frame_points(tmp_path: Path) -> None:
    task = load_task(ROOT / "config" / "tasks" / "spc1.yaml")
    current = _slide(0.01, 0.0, -2.0) @ MARKER
    record = AlignmentRecord(MARKER, current, {"spc1": task})
    record.save(tmp_path / "alignment.yaml")
    loaded = AlignmentRecord.load(tmp_path / "alignment.yaml")
    assert np.array_equal(loaded.calibrated, MARKER) and np.array_equal(loaded.current, current)
    realigned = loaded.realigned_tasks()["spc1"]
    stored = yaml.safe_load((tmp_path / "alignment.yaml").read_text())
    in_marker = np.array(stored["tasks"]["spc1"]["marker_frame"]["start"])
    # P_W' = T_W^A' · P_A (DESIGN §11)
    expected = current[:3, :3] @ in_marker + current[:3, 3]
    assert np.allclose(realigned.start, expected, atol=1e-12)
    assert marker_frame_points(task, MARKER)["end"] == stored["tasks"]["spc1"]["marker_frame"][
        "end"]


def test_bad_shift_and_config_values_are_named(tmp_path: Path) -> None:
    task = load_task(ROOT / "config" / "tasks" / "spc1.yaml")
    with pytest.raises(ValueError, match="shift must be a finite 4×4"):
        realign_task(task, np.eye(3))
    data = yaml.safe_load(CONFIG.read_text())
    data["capture"]["detections"] = 0
    bad = tmp_path / "alignment.yaml"
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="capture.detections"):
        load_alignment_config(bad)
    data["capture"]["detections"] = 5
    data["hand_eye"]["rotation"] = [0.0, 0.0, 0.5, 0.5]
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="hand_eye.rotation"):
        load_alignment_config(bad)


def test_sim_realignment_residual_at_the_clips_is_below_half_a_millimetre() -> None:
    """The configured hand-eye transform, marker and view pose against the MuJoCo wrist camera:
    calibrate, slide the board by (+20 mm, −15 mm, 5°), detect again; the board shift puts the
    clips where the simulation moved them."""
    pytest.importorskip("mujoco")
    from harness_learning.sim import World, load_board_config
    from harness_learning.sim.model import board_centre
    from harness_learning.sim.runner import Runner

    config = load_alignment_config(CONFIG)
    world = World(load_board_config(ROOT / "config" / "board.yaml"), noise=False)
    runner = Runner(world)
    hand_eye = config.hand_eye.matrix
    k = world.camera_info("wrist")["K"]
    runner.move_free(np.array([config.view.position]), config.view.orientation)
    T_parent = runner.kinematics.forward_link(world.joint_positions, config.hand_eye.parent_link)
    # The simulated hand is a body driven by the arm through a stiff weld (the friction grasp
    # needs a moving body): it sits up to ~30 µm and ~30 µrad off the kinematic chain.
    assert np.allclose(np.asarray(T_parent) @ hand_eye, world.camera_pose("wrist"), atol=1e-4)

    def marker_pose() -> np.ndarray:
        poses = []
        for _ in range(config.capture.detections):
            world.step(world.joint_positions, n=20)
            T_world_camera = np.asarray(runner.kinematics.forward_link(
                world.joint_positions, config.hand_eye.parent_link)) @ hand_eye
            detection = detect_marker(world.render_wrist(), k, None, config.marker)
            poses.append(T_world_camera @ detection.T_camera_marker)
        return average_poses(poses)

    calibrated = marker_pose()
    assert np.linalg.norm(calibrated[:3, 3] - [0.345, 0.300, 0.0]) < 1e-3
    x, y, yaw = 0.02, -0.015, math.radians(5.0)
    world.set_board_pose(x, y, yaw)
    shift = board_shift(calibrated, marker_pose(), config.planar)
    c = np.array([*board_centre(world.board), 0.0])
    truth = _slide(0.0, 0.0, 5.0)
    truth[:3, 3] = c + np.array([x, y, 0.0]) - truth[:3, :3] @ c
    clips = np.array([[*clip.position, 0.0] for clip in world.board.clips.values()])
    residual = np.linalg.norm(
        (clips @ shift[:3, :3].T + shift[:3, 3]) - (clips @ truth[:3, :3].T + truth[:3, 3]),
        axis=1)
    world.close()
    assert residual.max() <= 0.5e-3
