"""Rotations and rigid transforms: the package's one quaternion implementation.

Quaternions are numpy arrays in the component order (x, y, z, w) everywhere — the order of
geometry_msgs/Quaternion, of the task files and of robot.yaml. Libraries that use another
order (MuJoCo: w, x, y, z) are converted at their boundary with :func:`to_wxyz` and
:func:`from_wxyz`. Rotation matrices are (3, 3) and act on column vectors; a pose ``T_a_b`` is
a (4, 4) homogeneous matrix mapping coordinates in frame b to frame a. Angles [rad], lengths [m].
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "from_wxyz",
    "invert_pose",
    "matrix_to_quaternion",
    "mean_quaternion",
    "pose_matrix",
    "quaternion_angle",
    "quaternion_conjugate",
    "quaternion_from_axis_angle",
    "quaternion_multiply",
    "quaternion_to_axis_angle",
    "quaternion_to_matrix",
    "rotation_z",
    "slerp",
    "to_wxyz",
    "unit_quaternion",
]

_TINY = 1e-12  # norms below this count as zero


def unit_quaternion(q: Any, where: str = "quaternion") -> np.ndarray:
    """(4,) float copy of q (x, y, z, w) scaled to unit norm; ValueError naming ``where`` and the
    value for a wrong shape, a non-finite component or a zero quaternion."""
    try:
        quat = np.asarray(q, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{where} = {str(q)[:200]}: expected 4 numbers (x, y, z, w)") from None
    if quat.shape != (4,) or not np.all(np.isfinite(quat)):
        raise ValueError(f"{where} = {str(q)[:200]}: expected 4 finite numbers (x, y, z, w)")
    norm = float(np.linalg.norm(quat))
    if norm < _TINY:
        raise ValueError(f"{where} = {quat.tolist()} is zero; it has no rotation")
    return quat / norm


def quaternion_multiply(a: Any, b: Any) -> np.ndarray:
    """Hamilton product a ⊗ b of quaternions (x, y, z, w): the rotation b, then a."""
    ax, ay, az, aw = np.asarray(a, dtype=float)
    bx, by, bz, bw = np.asarray(b, dtype=float)
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def quaternion_conjugate(q: Any) -> np.ndarray:
    """(-x, -y, -z, w): the inverse rotation of a unit quaternion."""
    x, y, z, w = np.asarray(q, dtype=float)
    return np.array([-x, -y, -z, w])


def quaternion_to_matrix(q: Any) -> np.ndarray:
    """(3, 3) rotation matrix of a quaternion (x, y, z, w), normalised first."""
    x, y, z, w = unit_quaternion(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quaternion(rotation: Any) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w ≥ 0, of a (3, 3) rotation matrix (Shepperd's method:
    the largest of w, x, y, z is computed from the diagonal, the others from it)."""
    m = np.asarray(rotation, dtype=float)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise ValueError(f"rotation = {str(rotation)[:200]}: expected a finite 3×3 matrix")
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 0.0))
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = s / 4
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    quat = np.asarray(q) / np.linalg.norm(q)
    return -quat if quat[3] < 0.0 else quat


def mean_quaternion(quaternions: Any) -> np.ndarray:
    """Markley's mean of unit quaternions (N, 4) (x, y, z, w), w ≥ 0: the eigenvector of the
    largest eigenvalue of Σ q qᵀ (blind to each quaternion's sign)."""
    quats = np.asarray(quaternions, dtype=float).reshape(-1, 4)
    if len(quats) == 0:
        raise ValueError("mean_quaternion: no quaternions to average")
    quats = np.array([unit_quaternion(q, f"quaternions[{i}]") for i, q in enumerate(quats)])
    mean = np.linalg.eigh(quats.T @ quats)[1][:, -1]
    return -mean if mean[3] < 0.0 else mean


def quaternion_from_axis_angle(axis: Any, angle: float) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation by ``angle`` [rad] about ``axis`` (3,)."""
    a = np.asarray(axis, dtype=float).reshape(-1)
    norm = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
    if norm < _TINY or not math.isfinite(norm) or not math.isfinite(angle):
        raise ValueError(f"axis = {str(axis)[:200]}, angle = {angle!r}: expected a finite "
                         "non-zero 3-vector and a finite angle [rad]")
    half = 0.5 * float(angle)
    return np.concatenate([math.sin(half) * a / norm, [math.cos(half)]])


def quaternion_to_axis_angle(q: Any) -> tuple[np.ndarray, float]:
    """(unit axis (3,), angle [rad] in [0, π]) of a quaternion (x, y, z, w); the axis of the
    identity is (0, 0, 1)."""
    quat = unit_quaternion(q)
    if quat[3] < 0.0:
        quat = -quat
    sin_half = float(np.linalg.norm(quat[:3]))
    if sin_half < _TINY:
        return np.array([0.0, 0.0, 1.0]), 0.0
    return quat[:3] / sin_half, 2.0 * math.atan2(sin_half, quat[3])


def quaternion_angle(a: Any, b: Any) -> float:
    """Angle [rad] in [0, π] of the rotation that turns orientation a into b."""
    dot = abs(float(np.dot(unit_quaternion(a), unit_quaternion(b))))
    return 2.0 * math.acos(min(dot, 1.0))


def slerp(a: Any, b: Any, s: float) -> np.ndarray:
    """Spherical linear interpolation from a (s = 0) to b (s = 1) along the shorter arc."""
    qa, qb = unit_quaternion(a, "a"), unit_quaternion(b, "b")
    dot = float(np.dot(qa, qb))
    if dot < 0.0:
        qb, dot = -qb, -dot
    if dot > 1.0 - 1e-9:  # nearly equal: linear, then normalised
        q = qa + s * (qb - qa)
        return q / np.linalg.norm(q)
    theta = math.acos(dot)
    return (math.sin((1.0 - s) * theta) * qa + math.sin(s * theta) * qb) / math.sin(theta)


def rotation_z(yaw: float) -> np.ndarray:
    """(3, 3) rotation about z by yaw [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def to_wxyz(q: Any) -> np.ndarray:
    """(x, y, z, w) -> (w, x, y, z), the order of MuJoCo's quaternion arrays."""
    x, y, z, w = np.asarray(q, dtype=float)
    return np.array([w, x, y, z])


def from_wxyz(q: Any) -> np.ndarray:
    """(w, x, y, z), e.g. from MuJoCo -> (x, y, z, w)."""
    w, x, y, z = np.asarray(q, dtype=float)
    return np.array([x, y, z, w])


def pose_matrix(position: Any, orientation: Any) -> np.ndarray:
    """(4, 4) transform from a position (3,) [m] and a quaternion (x, y, z, w)."""
    t = np.eye(4)
    t[:3, :3] = quaternion_to_matrix(orientation)
    t[:3, 3] = np.asarray(position, dtype=float).reshape(3)
    return t


def invert_pose(pose: Any) -> np.ndarray:
    """T_b_a of a rigid transform T_a_b (4, 4): rotation transposed, translation −Rᵀ·t."""
    p = np.asarray(pose, dtype=float)
    inverse = np.eye(4)
    inverse[:3, :3] = p[:3, :3].T
    inverse[:3, 3] = -p[:3, :3].T @ p[:3, 3]
    return inverse
