"""Marker detection and the realignment algebra (DESIGN §11) on generated images."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from harness_learning.alignment.marker import (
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


SUPERSAMPLING = 4  # sub-pixels per pixel side: each pixel integrates its area, as a camera's does


def _render(T_camera_marker: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The marker, warped into a 640×480 image with known pose and intrinsics, blurred and noisy.

    Rendered at SUPERSAMPLING× resolution and area-averaged down, so that a pixel is the mean
    over its area (a point-sampled warp would quantise axis-parallel edges by up to ±0.25 px,
    an error of the generator, not of the detector).
    """
    s = SUPERSAMPLING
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
    # intrinsics of the fine image: pixel centre u of the coarse image is s·u + (s − 1)/2
    k_fine = K.copy()
    k_fine[:2] *= s
    k_fine[:2, 2] += (s - 1) / 2.0
    rvec = cv2.Rodrigues(T_camera_marker[:3, :3])[0]
    dst = cv2.projectPoints(plane, rvec, T_camera_marker[:3, 3], k_fine, np.zeros(5))[0]
    dst = dst.reshape(4, 2)
    # only the marker's bounding box is rendered finely (whole coarse pixels); the rest is
    # the uniform background
    x0, y0 = (np.floor(dst.min(axis=0) / s).astype(int) - 2).clip(0)
    x1, y1 = np.minimum(np.ceil(dst.max(axis=0) / s).astype(int) + 2, [640, 480])
    shift = np.array([[1.0, 0.0, -s * x0], [0.0, 1.0, -s * y0], [0.0, 0.0, 1.0]])
    homography = shift @ cv2.getPerspectiveTransform(
        src.astype(np.float32), dst.astype(np.float32)
    )
    fine = np.full(((y1 - y0) * s, (x1 - x0) * s), 90, np.uint8)
    fine = cv2.warpPerspective(
        texture,
        homography,
        (fine.shape[1], fine.shape[0]),
        dst=fine,
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_TRANSPARENT,
    )
    image = np.full((480, 640), 90, np.uint8)
    image[y0:y1, x0:x1] = cv2.resize(fine, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    image = cv2.GaussianBlur(image, (3, 3), 0.8)
    noisy = image.astype(np.float32) + rng.normal(0.0, 2.0, image.shape)
    return cv2.cvtColor(np.clip(noisy, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)


def _random_pose(rng: np.random.Generator, max_tilt_deg: float, distance: float) -> np.ndarray:
    """Marker facing the camera, tilted by up to max_tilt_deg about a random in-plane axis,
    turned by a random angle about its normal, off-centre by a few cm, distance [m] away."""
    tilt = np.radians(rng.uniform(0.0, max_tilt_deg))
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    axis = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    pose = np.eye(4)
    pose[:3, :3] = (
        cv2.Rodrigues(axis * tilt)[0]
        @ cv2.Rodrigues(np.array([np.pi, 0.0, 0.0]))[0]
        @ cv2.Rodrigues(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)]))[0]
    )
    pose[:3, 3] = [rng.uniform(-0.05, 0.05), rng.uniform(-0.04, 0.04), distance]
    return pose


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


def test_random_views_stay_within_1mm_and_half_a_degree_at_40cm() -> None:
    """12 random near-frontal views (tilt <= 20 deg), 5 detections averaged per view."""
    rng = np.random.default_rng(11)
    position_errors, angle_errors = [], []
    for _ in range(12):
        pose = _random_pose(rng, 20.0, 0.40)
        detections = [detect_marker(_render(pose, rng), K, None, CONFIG) for _ in range(5)]
        estimate = average_poses([d.T_camera_marker for d in detections])
        position_errors.append(np.linalg.norm(estimate[:3, 3] - pose[:3, 3]))
        angle_errors.append(_angle_deg(estimate, pose))
    assert max(position_errors) <= 1e-3
    assert max(angle_errors) <= 0.5


def test_refined_corners_are_within_a_tenth_of_a_pixel() -> None:
    rng = np.random.default_rng(12)
    object_points = np.array(
        [[-1, 1, 0], [1, 1, 0], [1, -1, 0], [-1, -1, 0]], dtype=float
    ) * (CONFIG.side / 2)
    for _ in range(5):
        pose = _random_pose(rng, 20.0, 0.40)
        rvec = cv2.Rodrigues(pose[:3, :3])[0]
        truth = cv2.projectPoints(object_points, rvec, pose[:3, 3], K, np.zeros(5))[0]
        detection = detect_marker(_render(pose, rng), K, None, CONFIG)
        assert np.max(np.abs(detection.corners - truth.reshape(4, 2))) <= 0.1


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
