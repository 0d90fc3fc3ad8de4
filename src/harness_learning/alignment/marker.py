"""Board realignment with an ArUco marker (thesis 5.1.5, DESIGN §11).

Frames: ``world`` is the robot base (panda_link0), ``camera`` the wrist camera's optical frame
(z forward, x right, y down), ``marker`` the ArUco marker's frame (origin at its centre, z out of
the board, x and y along its sides as OpenCV defines them). Poses are 4×4 homogeneous matrices
``T_a_b`` mapping coordinates in frame b to frame a; lengths in metres.

The intended algebra: T_world_marker = T_world_camera · T_camera_marker; a path stored in the
marker frame, P_marker = T_world_marker⁻¹ · P_world, is realigned with a newly detected marker
as P_world' = T_world_marker' · P_marker.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from harness_learning.common.rotations import (
    invert_pose,
    matrix_to_quaternion,
    mean_quaternion,
    quaternion_to_matrix,
)

__all__ = [
    "MarkerConfig",
    "MarkerDetection",
    "MarkerNotFoundError",
    "average_poses",
    "detect_marker",
    "marker_in_world",
    "realign_points",
    "refine_corners",
    "to_marker_frame",
    "to_world_frame",
]


_APRILTAG_CORNER_OFFSET_PX = 0.5
_EDGE_HALF_WIDTH_PX = 4.0  # edge profiles reach this far on both sides of the border [px]
_EDGE_STEP_PX = 0.25  # sampling step along a profile [px]
_EDGE_SAMPLES = 40  # profiles per side
_EDGE_CORNER_MARGIN = 0.15  # fraction of a side skipped next to each corner
_EDGE_MIN_CONTRAST = 20.0  # grey levels between the black border and the white quiet zone


class MarkerNotFoundError(ValueError):
    """The marker is absent, partly hidden, or its pose does not fit the image."""


@dataclass(frozen=True)
class MarkerConfig:
    """Which marker to look for and how strict to be.

    dictionary: OpenCV predefined dictionary name, e.g. ``DICT_4X4_50``.
    marker_id: id of the board's marker in that dictionary.
    side: side length of the marker's black square [m].
    max_reprojection_error: largest RMS corner reprojection error accepted [px].
    """

    dictionary: str = "DICT_4X4_50"
    marker_id: int = 0
    side: float = 0.08
    max_reprojection_error: float = 1.0

    def __post_init__(self) -> None:
        if not hasattr(cv2.aruco, self.dictionary):
            raise ValueError(
                f"marker.dictionary: unknown OpenCV ArUco dictionary {self.dictionary!r}"
            )
        if not np.isfinite(self.side) or self.side <= 0.0:
            raise ValueError(f"marker.side must be a positive length [m], got {self.side!r}")
        if self.max_reprojection_error <= 0.0:
            raise ValueError(
                "marker.max_reprojection_error must be positive [px], "
                f"got {self.max_reprojection_error!r}"
            )

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> MarkerConfig:
        unknown = set(values) - {"dictionary", "marker_id", "side", "max_reprojection_error"}
        if unknown:
            raise ValueError(f"marker: unknown keys {sorted(unknown)}")
        return cls(**values)


@dataclass(frozen=True)
class MarkerDetection:
    """One detection: the marker pose in the camera frame and how well it fits."""

    T_camera_marker: np.ndarray  # 4×4, metres
    reprojection_error: float  # RMS over the four corners [px]
    corners: np.ndarray  # (4, 2) refined, undistorted image corners [px], OpenCV order


def _dictionary(config: MarkerConfig) -> Any:
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, config.dictionary))


def _marker_object_points(side: float) -> np.ndarray:
    """Corners in the marker frame in OpenCV's detection order (top-left, clockwise) [m]."""
    h = side / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]], dtype=np.float64)


def _pose_matrix(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(rvec)[0]
    pose[:3, 3] = tvec.ravel()
    return pose


def detect_marker(
    image_bgr: np.ndarray,
    camera_matrix: np.ndarray,
    dist_coeffs: np.ndarray | None,
    config: MarkerConfig,
) -> MarkerDetection:
    """Detect the configured marker and estimate its pose in the camera's optical frame.

    Raises MarkerNotFoundError when the marker is not found, when a side of its black border
    is hidden (too few clean edge profiles), or when its RMS corner reprojection error
    exceeds ``config.max_reprojection_error``.
    """
    grey = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY) if image_bgr.ndim == 3 else image_bgr
    params = cv2.aruco.DetectorParameters_create()
    # AprilTag's quad fit gives the starting corners (OpenCV 4.6 returns them offset by +0.5 px
    # in both axes, pixel edges instead of centres: undone below); refine_corners then fits
    # straight lines to the four sides of the black square.
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_APRILTAG
    corners, ids, _ = cv2.aruco.detectMarkers(grey, _dictionary(config), parameters=params)
    found = (
        []
        if ids is None
        else [c for c, i in zip(corners, ids.ravel(), strict=True) if i == config.marker_id]
    )
    if not found:
        seen = [] if ids is None else sorted(int(i) for i in ids.ravel())
        raise MarkerNotFoundError(
            f"marker {config.marker_id} ({config.dictionary}) not found in the image; "
            f"ids seen: {seen}"
        )
    rough = found[0].reshape(4, 2).astype(np.float64) - _APRILTAG_CORNER_OFFSET_PX
    k = np.asarray(camera_matrix, dtype=np.float64)
    dist = np.zeros(5) if dist_coeffs is None else np.asarray(dist_coeffs, dtype=np.float64)
    image_corners = refine_corners(grey, rough, k, dist, config.marker_id)
    dist = np.zeros(5)  # the refined corners are undistorted pixel coordinates
    object_points = _marker_object_points(config.side)
    rvec, tvec = _best_square_pose(object_points, image_corners, k, dist, config.marker_id)
    projected = cv2.projectPoints(object_points, rvec, tvec, k, dist)[0].reshape(4, 2)
    error = float(np.sqrt(np.mean(np.sum((projected - image_corners) ** 2, axis=1))))
    if error > config.max_reprojection_error:
        raise MarkerNotFoundError(
            f"marker {config.marker_id}: reprojection error {error:.2f} px exceeds "
            f"{config.max_reprojection_error:.2f} px (partly hidden or wrong intrinsics?)"
        )
    return MarkerDetection(_pose_matrix(rvec, tvec), error, image_corners)


def refine_corners(
    grey: np.ndarray,
    corners: np.ndarray,
    camera_matrix: np.ndarray,
    dist_coeffs: np.ndarray,
    marker_id: int = 0,
    iterations: int = 2,
) -> np.ndarray:
    """Corners (4, 2) [px] as intersections of straight lines fitted to the marker's four sides.

    Along each side, edge profiles across the border (black inside, white quiet zone outside)
    are sampled bilinearly and the mid-grey crossing located to a fraction of a pixel; the
    points are undistorted, a line is fitted to them (total least squares, outliers beyond
    0.5 px dropped) and neighbouring lines intersected. The result is in undistorted pixel
    coordinates (pixel centres at integers). Averaging ~30 edge points per side makes the
    corners much steadier than a corner-local refinement (see the unit tests' numbers).
    Raises MarkerNotFoundError when a side has fewer than half its profiles clean (hidden).
    """
    g = np.asarray(grey, dtype=np.float32)
    c = np.asarray(corners, dtype=np.float64).reshape(4, 2).copy()
    k = np.asarray(camera_matrix, dtype=np.float64)
    dist = np.asarray(dist_coeffs, dtype=np.float64).ravel()
    distorted = bool(np.any(dist != 0.0))
    steps = np.arange(-_EDGE_HALF_WIDTH_PX, _EDGE_HALF_WIDTH_PX + 1e-9, _EDGE_STEP_PX)
    plateau = round(1.0 / _EDGE_STEP_PX)  # the outermost pixel of each end
    t = np.linspace(_EDGE_CORNER_MARGIN, 1.0 - _EDGE_CORNER_MARGIN, _EDGE_SAMPLES)
    for _ in range(iterations):
        sample_at = _distort(c, k, dist) if distorted else c
        centre = sample_at.mean(axis=0)
        lines = []
        for side in range(4):
            a, b = sample_at[side], sample_at[(side + 1) % 4]
            direction = (b - a) / np.linalg.norm(b - a)
            normal = np.array([-direction[1], direction[0]])
            if np.dot(normal, 0.5 * (a + b) - centre) < 0.0:
                normal = -normal  # outwards, from the black border to the quiet zone
            base = a + t[:, None] * (b - a)
            grid = base[:, None, :] + steps[None, :, None] * normal
            profiles = cv2.remap(g, grid[..., 0].astype(np.float32),
                                 grid[..., 1].astype(np.float32), cv2.INTER_LINEAR)
            edge = [
                base[i] + offset * normal
                for i in range(len(t))
                if (offset := _crossing(profiles[i], steps, plateau)) is not None
            ]
            if len(edge) < len(t) // 2:
                raise MarkerNotFoundError(
                    f"marker {marker_id}: side {side} of its border is hidden or blurred "
                    f"({len(edge)} of {len(t)} edge profiles clean)"
                )
            points = np.asarray(edge)
            if distorted:
                points = cv2.undistortPoints(points.reshape(-1, 1, 2), k, dist, P=k).reshape(-1, 2)
            lines.append(_fit_line(points))
        c = np.array([_intersect(lines[(i - 1) % 4], lines[i]) for i in range(4)])
    return c


def _crossing(profile: np.ndarray, steps: np.ndarray, plateau: int) -> float | None:
    """Offset [px] along a dark-to-light profile where it crosses mid-grey (None: unclear)."""
    dark = float(np.mean(profile[:plateau]))
    light = float(np.mean(profile[-plateau:]))
    if light - dark < _EDGE_MIN_CONTRAST:
        return None
    mid = 0.5 * (dark + light)
    rising = np.nonzero((profile[:-1] < mid) & (profile[1:] >= mid))[0]
    if rising.size != 1:
        return None
    j = int(rising[0])
    fraction = (mid - profile[j]) / (profile[j + 1] - profile[j])
    return float(steps[j] + fraction * (steps[j + 1] - steps[j]))


def _fit_line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point, unit direction) of the total-least-squares line, refitted without outliers."""
    for _ in range(2):
        mean = points.mean(axis=0)
        direction = np.linalg.svd(points - mean)[2][0]
        normal = np.array([-direction[1], direction[0]])
        residual = np.abs((points - mean) @ normal)
        keep = residual <= 0.5
        if keep.all() or keep.sum() < 3:
            break
        points = points[keep]
    return mean, direction


def _intersect(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    (p1, d1), (p2, d2) = a, b
    s = np.linalg.solve(np.column_stack([d1, -d2]), p2 - p1)
    return p1 + s[0] * d1


def _distort(points: np.ndarray, k: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Undistorted pixel coordinates → where they appear in the distorted image."""
    rays = np.column_stack([points, np.ones(len(points))]) @ np.linalg.inv(k).T
    return cv2.projectPoints(rays, np.zeros(3), np.zeros(3), k, dist)[0].reshape(-1, 2)


def _best_square_pose(
    object_points: np.ndarray,
    image_corners: np.ndarray,
    k: np.ndarray,
    dist: np.ndarray,
    marker_id: int,
) -> tuple[np.ndarray, np.ndarray]:
    """IPPE's two planar solutions and the iterative one, each refined by Levenberg–Marquardt;
    the one that fits best. (IPPE alone degenerates to identity for an exactly frontal view.)"""
    _, rvecs, tvecs, _ = cv2.solvePnPGeneric(
        object_points, image_corners, k, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    ok, rvec_it, tvec_it = cv2.solvePnP(
        object_points, image_corners, k, dist, flags=cv2.SOLVEPNP_ITERATIVE
    )
    candidates = list(zip(rvecs, tvecs, strict=True)) + ([(rvec_it, tvec_it)] if ok else [])
    if not candidates:
        raise MarkerNotFoundError(f"marker {marker_id}: no pose fits its corners")
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    for rvec, tvec in candidates:
        rvec, tvec = cv2.solvePnPRefineLM(object_points, image_corners, k, dist, rvec, tvec)
        projected = cv2.projectPoints(object_points, rvec, tvec, k, dist)[0].reshape(4, 2)
        error = float(np.sum((projected - image_corners) ** 2))
        if best is None or error < best[0]:
            best = (error, rvec, tvec)
    assert best is not None
    return best[1], best[2]


def average_poses(poses: list[np.ndarray]) -> np.ndarray:
    """Mean of rigid transforms: arithmetic mean of translations, Markley's quaternion mean."""
    if not poses:
        raise ValueError("average_poses: no poses to average")
    mean = np.eye(4)
    mean[:3, :3] = quaternion_to_matrix(mean_quaternion([matrix_to_quaternion(p[:3, :3])
                                                         for p in poses]))
    mean[:3, 3] = np.mean([p[:3, 3] for p in poses], axis=0)
    return mean


def marker_in_world(T_world_camera: np.ndarray, T_camera_marker: np.ndarray) -> np.ndarray:
    """T_world_marker = T_world_camera · T_camera_marker (eq. 5.4 with consistent subscripts)."""
    return np.asarray(T_world_camera) @ np.asarray(T_camera_marker)


def _transform(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
    return pts @ pose[:3, :3].T + pose[:3, 3]


def to_marker_frame(points_world: np.ndarray, T_world_marker: np.ndarray) -> np.ndarray:
    """P_marker = T_world_marker⁻¹ · P_world for (N, 3) points [m]."""
    return _transform(invert_pose(T_world_marker), points_world)


def to_world_frame(points_marker: np.ndarray, T_world_marker: np.ndarray) -> np.ndarray:
    """P_world = T_world_marker · P_marker for (N, 3) points [m]."""
    return _transform(np.asarray(T_world_marker, dtype=np.float64), points_marker)


def realign_points(
    points_world: np.ndarray, T_world_marker_old: np.ndarray, T_world_marker_new: np.ndarray
) -> np.ndarray:
    """Move points that were right for the old marker pose to where the board is now [m]."""
    return to_world_frame(to_marker_frame(points_world, T_world_marker_old), T_world_marker_new)
