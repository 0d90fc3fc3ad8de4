"""common.rotations against scipy.spatial.transform.Rotation and hand-computed cases.

scipy's Rotation uses the same (x, y, z, w) component order (``as_quat``); it is the reference.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from harness_learning.common import rotations as rot

RNG = np.random.default_rng(7)
RANDOM = Rotation.random(50, random_state=11)


def same_rotation(a: np.ndarray, b: np.ndarray, atol: float = 1e-12) -> bool:
    return bool(np.allclose(a, b, atol=atol) or np.allclose(a, -b, atol=atol))


def test_quaternion_to_matrix_matches_scipy() -> None:
    for r in RANDOM:
        np.testing.assert_allclose(rot.quaternion_to_matrix(r.as_quat()), r.as_matrix(),
                                   atol=1e-12)


def test_matrix_to_quaternion_matches_scipy_with_w_non_negative() -> None:
    for r in RANDOM:
        q = rot.matrix_to_quaternion(r.as_matrix())
        assert q[3] >= 0.0
        assert same_rotation(q, r.as_quat())


@pytest.mark.parametrize("quat", [[0, 0, 0, 1.0], [1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0],
                                  [0.5, -0.5, 0.5, 0.5], [0.7071, 0.7071, 0, 1e-4]])
def test_matrix_round_trip_in_every_branch_of_shepperd(quat) -> None:
    q = np.asarray(quat) / np.linalg.norm(quat)
    back = rot.matrix_to_quaternion(rot.quaternion_to_matrix(q))
    assert same_rotation(back, q)


def test_multiply_composes_like_matrices_and_scipy() -> None:
    for a, b in zip(RANDOM[:25], RANDOM[25:], strict=True):
        q = rot.quaternion_multiply(a.as_quat(), b.as_quat())
        assert same_rotation(q, (a * b).as_quat())
        np.testing.assert_allclose(rot.quaternion_to_matrix(q), a.as_matrix() @ b.as_matrix(),
                                   atol=1e-12)


def test_hand_computed_product_of_two_quarter_turns() -> None:
    about_z = [0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)]
    about_x = [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)]
    # z after x: (0.5, 0.5, 0.5, 0.5), the turn taking x -> y -> z -> x
    np.testing.assert_allclose(rot.quaternion_multiply(about_z, about_x), [0.5, 0.5, 0.5, 0.5])
    np.testing.assert_allclose(rot.quaternion_to_matrix([0.5, 0.5, 0.5, 0.5]) @ [1, 0, 0],
                               [0, 1, 0], atol=1e-15)


def test_conjugate_is_the_inverse() -> None:
    q = RANDOM[0].as_quat()
    np.testing.assert_allclose(rot.quaternion_multiply(q, rot.quaternion_conjugate(q)),
                               [0, 0, 0, 1], atol=1e-15)


def test_axis_angle_round_trip_and_scipy_rotvec() -> None:
    for r in RANDOM:
        rotvec = r.as_rotvec()
        angle = float(np.linalg.norm(rotvec))
        q = rot.quaternion_from_axis_angle(rotvec / angle, angle)
        assert same_rotation(q, r.as_quat())
        axis, back = rot.quaternion_to_axis_angle(q)
        np.testing.assert_allclose(axis * back, rotvec, atol=1e-10)
    axis, angle = rot.quaternion_to_axis_angle([0, 0, 0, 1.0])
    assert angle == 0.0 and np.linalg.norm(axis) == 1.0


def test_angle_between_and_slerp_match_scipy() -> None:
    from scipy.spatial.transform import Slerp

    a, b = RANDOM[3], RANDOM[4]
    assert rot.quaternion_angle(a.as_quat(), b.as_quat()) == pytest.approx(
        (a.inv() * b).magnitude(), abs=1e-10)
    assert rot.quaternion_angle(a.as_quat(), -a.as_quat()) == pytest.approx(0.0, abs=1e-6)
    reference = Slerp([0.0, 1.0], Rotation.concatenate([a, b]))
    for s in (0.0, 0.25, 0.5, 0.9, 1.0):
        assert same_rotation(rot.slerp(a.as_quat(), b.as_quat(), s), reference([s]).as_quat()[0],
                             atol=1e-10)


def test_mean_quaternion_ignores_signs_and_recovers_a_symmetric_spread() -> None:
    centre = RANDOM[5]
    turns = [Rotation.from_rotvec(v) for v in 0.05 * np.eye(3)] + [
        Rotation.from_rotvec(v) for v in -0.05 * np.eye(3)]
    quats = [(centre * t).as_quat() * (-1) ** i for i, t in enumerate(turns)]
    assert same_rotation(rot.mean_quaternion(quats), centre.as_quat(), atol=1e-6)


def test_wxyz_conversion_and_rotation_z_and_poses() -> None:
    q = np.array([0.1, 0.2, 0.3, 0.9])
    np.testing.assert_array_equal(rot.to_wxyz(q), [0.9, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(rot.from_wxyz(rot.to_wxyz(q)), q)
    np.testing.assert_allclose(rot.rotation_z(0.3), Rotation.from_euler("z", 0.3).as_matrix(),
                               atol=1e-15)
    pose = rot.pose_matrix([0.3, -0.1, 0.2], RANDOM[6].as_quat())
    np.testing.assert_allclose(rot.invert_pose(pose) @ pose, np.eye(4), atol=1e-12)


def test_bad_input_names_the_field_and_value() -> None:
    with pytest.raises(ValueError, match=r"orientation = \[0.0, 0.0, 0.0, 0.0\] is zero"):
        rot.unit_quaternion([0, 0, 0, 0], "orientation")
    with pytest.raises(ValueError, match="expected 4 finite numbers"):
        rot.quaternion_to_matrix([0, 0, np.nan, 1])
    with pytest.raises(ValueError, match="expected a finite 3×3 matrix"):
        rot.matrix_to_quaternion(np.eye(4))
    with pytest.raises(ValueError, match="non-zero 3-vector"):
        rot.quaternion_from_axis_angle([0, 0, 0], 1.0)
