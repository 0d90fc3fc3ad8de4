"""Marker detection and the realignment algebra (DESIGN §11) on generated images."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from harness_learning.alignment import (
    MarkerConfig,
    MarkerNotFoundError,
    average_poses,
    detect_marker,
    marker_in_world,
    realign_points,
    to_marker_frame,
    to_world_frame,
)

CONFIG = MarkerConfig(dictionary="DICT_4X4_50", marker_id=7, side=0.08)
K = np.array([[615.0, 0.0, 320.0], [0.0, 615.0, 240.0], [0.0, 0.0, 1.0]])
MARKER_PX = 240  # texture pixels across the black square
QUIET_PX = 60  # white border around it


def _pose(rx: float, ry: float, rz: float, t: tuple[float, float, float]) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.radians([rx, ry, rz]))[0]
    pose[:3, 3] = t
    return pose


def _render(T_camera_marker: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The marker, warped into a 640×480 image with known pose and intrinsics, blurred and noisy."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    marker = cv2.aruco.drawMarker(dictionary, CONFIG.marker_id, MARKER_PX)
    texture = cv2.copyMakeBorder(marker, *[QUIET_PX] * 4, cv2.BORDER_CONSTANT, value=255)
    size = texture.shape[0]
    metres_per_px = CONFIG.side / MARKER_PX
    # texture pixel-centre coordinates of its four outer corners -> marker frame -> image
    src = np.array([[-0.5, -0.5], [size - 0.5, -0.5], [size - 0.5, size - 0.5], [-0.5, size - 0.5]])
    centre = size / 2.0
    plane = np.column_stack(
        [
            (src[:, 0] + 0.5 - centre) * metres_per_px,
            (centre - src[:, 1] - 0.5) * metres_per_px,
            np.zeros(4),
        ]
    )
    rvec = cv2.Rodrigues(T_camera_marker[:3, :3])[0]
    dst = cv2.projectPoints(plane, rvec, T_camera_marker[:3, 3], K, np.zeros(5))[0].reshape(4, 2)
    homography = cv2.getPerspectiveTransform(src.astype(np.float32), dst.astype(np.float32))
    image = np.full((480, 640), 90, np.uint8)
    image = cv2.warpPerspective(
        texture,
        homography,
        (640, 480),
        dst=image,
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_TRANSPARENT,
    )
    image = cv2.GaussianBlur(image, (3, 3), 0.8)
    noisy = image.astype(np.float32) + rng.normal(0.0, 2.0, image.shape)
    return cv2.cvtColor(np.clip(noisy, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(cv2.Rodrigues(a[:3, :3].T @ b[:3, :3])[0])))


@pytest.mark.parametrize(
    "pose",
    [
        _pose(180.0, 0.0, 0.0, (0.0, 0.0, 0.40)),
        _pose(160.0, 10.0, 30.0, (0.03, -0.02, 0.40)),
        _pose(195.0, -15.0, -70.0, (-0.04, 0.03, 0.42)),
    ],
)
def test_marker_pose_is_within_1mm_and_half_a_degree_at_40cm(pose: np.ndarray) -> None:
    rng = np.random.default_rng(3)
    detections = [detect_marker(_render(pose, rng), K, None, CONFIG) for _ in range(5)]
    estimate = average_poses([d.T_camera_marker for d in detections])
    assert np.linalg.norm(estimate[:3, 3] - pose[:3, 3]) <= 1e-3
    assert _angle_deg(estimate, pose) <= 0.5


def test_missing_marker_raises_marker_not_found() -> None:
    blank = np.full((480, 640, 3), 128, np.uint8)
    with pytest.raises(MarkerNotFoundError, match="marker 7 .* not found"):
        detect_marker(blank, K, None, CONFIG)


def test_partly_hidden_marker_raises_marker_not_found() -> None:
    rng = np.random.default_rng(4)
    image = _render(_pose(180.0, 0.0, 0.0, (0.0, 0.0, 0.40)), rng)
    cv2.rectangle(image, (300, 180), (420, 260), (128, 128, 128), thickness=-1)
    with pytest.raises(MarkerNotFoundError):
        detect_marker(image, K, None, CONFIG)


def test_marker_frame_round_trip_is_exact() -> None:
    rng = np.random.default_rng(5)
    T_world_marker = _pose(*rng.uniform(-180, 180, 3), tuple(rng.uniform(-1, 1, 3)))
    path = rng.uniform(-1.0, 1.0, (50, 3))
    back = to_world_frame(to_marker_frame(path, T_world_marker), T_world_marker)
    assert np.max(np.abs(back - path)) <= 1e-9


def test_realignment_follows_a_moved_board() -> None:
    T_world_camera = _pose(180.0, 0.0, 90.0, (0.5, 0.0, 0.5))
    T_world_marker = marker_in_world(T_world_camera, _pose(0.0, 0.0, 0.0, (0.1, 0.2, 0.5)))
    shift = _pose(0.0, 0.0, 5.0, (0.02, -0.015, 0.0))  # board moved on the table
    moved = shift @ T_world_marker
    clips = np.array([[0.55, 0.1, 0.02], [0.6, -0.1, 0.02]])
    realigned = realign_points(clips, T_world_marker, moved)
    assert np.allclose(realigned, (clips @ shift[:3, :3].T) + shift[:3, 3], atol=1e-12)


def test_average_of_one_pose_is_that_pose() -> None:
    pose = _pose(20.0, -30.0, 40.0, (0.1, 0.2, 0.3))
    assert np.allclose(average_poses([pose]), pose, atol=1e-12)


def test_bad_marker_config_names_the_key() -> None:
    with pytest.raises(ValueError, match="marker.side"):
        MarkerConfig(side=-0.1)
    with pytest.raises(ValueError, match="marker.dictionary"):
        MarkerConfig(dictionary="DICT_NOPE")
