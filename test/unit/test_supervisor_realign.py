"""The supervisor's realignment of the paths its cell sends (ros/arm_client.ArmClient; no
ROS master: the action call is stubbed): board points carried along with the shift, the
off-board picture point kept, and the parameter checks of realign and the transit moves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harness_learning.alignment.realignment import realign_path
from harness_learning.ros.arm_client import ArmClient
from harness_learning.ros.supervisor import SupervisorParams
from harness_learning.tasks import path as hl_path

ROOT = Path(__file__).resolve().parents[2]
REQUIRED = {"task_file": str(ROOT / "config" / "tasks" / "spc1.yaml"), "run_dir": "/tmp/x",
            "learner_config": "l.yaml", "camera_config": "c.yaml"}


def _shift(dx: float, dy: float, yaw_deg: float) -> np.ndarray:
    a = np.radians(yaw_deg)
    s = np.eye(4)
    s[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    s[:2, 3] = dx, dy
    return s


def _stub(shift: np.ndarray | None) -> tuple[ArmClient, list]:
    sent = []
    sup = ArmClient.__new__(ArmClient)
    sup.task = hl_path.load_task(REQUIRED["task_file"])
    sup.shift = shift
    sup.execute_path = lambda path, aligned=False: sent.append((path, aligned))
    return sup, sent


def test_move_realigns_board_points_and_keeps_the_picture_point():
    shift = _shift(0.02, -0.015, 5.0)
    sup, sent = _stub(shift)
    board = np.array([[0.3, 0.1, 0.05], [0.3, 0.1, 0.1]])
    picture = (0.25, 0.45, 0.35)
    sup.move(board[:1], 0.2, "p", then=[picture])
    (path, aligned), = sent
    assert aligned
    expected = realign_path(hl_path.Path(tuple(hl_path.Waypoint(tuple(p)) for p in board),
                                         orientation=sup.task.orientation), shift)
    got = np.array([w.position for w in path.waypoints])
    assert len(got) == 2  # one board point (the lift) and the picture point, as _to_picture
    np.testing.assert_allclose(got[0], expected.waypoints[0].position, atol=1e-12)
    np.testing.assert_allclose(got[1], picture)
    np.testing.assert_allclose(path.orientation, expected.orientation, atol=1e-12)
    assert path.speed == 0.2 and path.frame == sup.task.frame


def test_move_without_shift_sends_the_points_unchanged():
    sup, sent = _stub(None)
    board = np.array([[0.3, 0.1, 0.05], [0.3, 0.1, 0.1]])
    sup.move(board, 0.2, "p")
    (path, _), = sent
    np.testing.assert_allclose([w.position for w in path.waypoints], board)
    assert path.orientation == sup.task.orientation


def test_params():
    params = SupervisorParams(**REQUIRED)
    assert params.use_move_to and not params.realign and params.picture_pose == "picture"
    with pytest.raises(ValueError, match="alignment_record"):
        SupervisorParams(**REQUIRED, realign=True)
    with pytest.raises(ValueError, match="picture_lift"):
        SupervisorParams(**REQUIRED, picture_lift=-0.1)
