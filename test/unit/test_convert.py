"""Round trips of harness_learning.ros.convert (messages <-> numpy), no roscore needed."""

import cv2
import numpy as np
import pytest
import rospy
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from harness_learning import msg as hl_msg
from harness_learning.common.rotations import quaternion_multiply
from harness_learning.execution.validation import PathRequest
from harness_learning.ros import convert
from harness_learning.tasks import path as hp

TASK = {
    "name": "spc1", "cable": "spc", "clip": "clip1", "frame": "panda_link0",
    "orientation": [1.0, 0.0, 0.0, 0.0], "speed": 0.05, "n_points": 10,
    "start": [0.45, 0.20, 0.03], "end": [0.55, -0.05, 0.02], "default_bound": 0.03,
    "reconstructed_mutable": True,
    "waypoints": [
        {"index": 4, "position": [0.5, 0.15, 0.08], "mutable": True, "bound": 0.04},
        {"index": 8, "position": [0.54, -0.02, 0.05], "mutable": False},
    ],
    "picture_position": [0.35, 0.35, 0.35], "initial_state": None,
}

NAMES = [f"panda_joint{i}" for i in range(1, 8)]


def test_path_round_trip_keeps_frame_positions_orientation_speed_and_flags() -> None:
    request = PathRequest(frame="board", positions=np.array([[0.4, 0.1, 0.05], [0.5, -0.2, 0.1],
                                                             [0.55, 0.0, 0.2]]),
                          orientation=np.array([1.0, 0.0, 0.0, 0.0]), speed=0.07, name="spc1")
    msg = convert.path_to_msg(request, mutable=[False, True, False])
    back = convert.path_from_msg(msg)
    assert back.frame == "board" and back.name == "spc1" and back.speed == 0.07
    np.testing.assert_array_equal(back.positions, request.positions)
    np.testing.assert_array_equal(back.orientation, request.orientation)
    assert [w.mutable for w in msg.waypoints] == [False, True, False]


def test_path_from_msg_with_no_waypoints_gives_an_empty_0x3_array() -> None:
    msg = convert.path_to_msg(PathRequest("panda_link0", np.zeros((0, 3)),
                                          np.array([0, 0, 0, 1.0]), 0.1))
    assert convert.path_from_msg(msg).positions.shape == (0, 3)


def test_path_to_msg_rejects_a_flag_count_that_differs_from_the_waypoints() -> None:
    with pytest.raises(ValueError, match="2 flags for 3 waypoints"):
        convert.path_to_msg(PathRequest("a", np.zeros((3, 3)), np.array([0, 0, 0, 1.0]), 0.1),
                            mutable=[True, False])


def test_joint_trajectory_round_trip_keeps_times_and_joints() -> None:
    rng = np.random.default_rng(1)
    times = np.array([0.0, 0.013, 0.5, 1.25])
    joints = rng.uniform(-2, 2, (4, 7))
    msg = convert.joint_trajectory(NAMES, times, joints, stamp=rospy.Time(12, 5))
    assert msg.header.stamp == rospy.Time(12, 5)
    back_times, back_joints = convert.joint_trajectory_to_arrays(msg, NAMES)
    np.testing.assert_allclose(back_times, times, atol=1e-9)
    np.testing.assert_array_equal(back_joints, joints)


def test_joint_trajectory_to_arrays_reorders_joints_by_name() -> None:
    msg = JointTrajectory(joint_names=list(reversed(NAMES)),
                          points=[JointTrajectoryPoint(positions=list(range(7, 0, -1)),
                                                       time_from_start=rospy.Duration(1))])
    _, joints = convert.joint_trajectory_to_arrays(msg, NAMES)
    np.testing.assert_array_equal(joints[0], np.arange(1, 8))


def test_joint_trajectory_to_arrays_names_a_missing_joint_and_a_short_point() -> None:
    msg = convert.joint_trajectory(NAMES[:6], [0.0], [np.zeros(6)])
    with pytest.raises(ValueError, match="panda_joint7"):
        convert.joint_trajectory_to_arrays(msg, NAMES)
    msg = convert.joint_trajectory(NAMES, [0.0], [np.zeros(7)])
    msg.points[0].positions = [0.0] * 5
    with pytest.raises(ValueError, match=r"points\[0\].positions has 5 values"):
        convert.joint_trajectory_to_arrays(msg, NAMES)


def test_joint_state_round_trip_and_extra_joints_are_ignored() -> None:
    q = np.linspace(-1, 1, 7)
    msg = convert.joint_state_msg(NAMES, q, stamp=rospy.Time(3))
    np.testing.assert_array_equal(convert.joint_positions(msg, NAMES), q)
    with_fingers = JointState(name=["panda_finger_joint1", *reversed(NAMES)],
                              position=[0.04, *reversed(q.tolist())])
    np.testing.assert_array_equal(convert.joint_positions(with_fingers, NAMES), q)
    with pytest.raises(ValueError, match="panda_joint1"):
        convert.joint_positions(JointState(name=NAMES[1:], position=[0.0] * 6), NAMES)


def test_wrench_round_trip_keeps_order_fx_fy_fz_tx_ty_tz_and_frame() -> None:
    values = np.array([1.5, -2.0, 3.25, 0.1, -0.2, 0.3])
    msg = convert.array_to_wrench(values, "ft_sensor", stamp=rospy.Time(7))
    assert msg.header.frame_id == "ft_sensor" and msg.wrench.torque.y == -0.2
    np.testing.assert_array_equal(convert.wrench_to_array(msg), values)
    np.testing.assert_array_equal(convert.wrench_to_array(msg.wrench), values)


def test_transform_round_trip_and_rotation_matches_the_quaternion_product() -> None:
    angle = 0.7
    quat = np.array([0.0, 0.0, np.sin(angle / 2), np.cos(angle / 2)])
    tilt = np.array([np.sin(0.2), 0.0, 0.0, np.cos(0.2)])
    composed = quaternion_multiply(quat, tilt)
    msg = convert.matrix_to_transform(np.eye(4), "panda_link0", "board")
    msg.transform.rotation.x, msg.transform.rotation.y = composed[0], composed[1]
    msg.transform.rotation.z, msg.transform.rotation.w = composed[2], composed[3]
    msg.transform.translation.x = 0.3
    matrix = convert.transform_to_matrix(msg)
    rz = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0],
                   [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.cos(0.4), -np.sin(0.4)], [0, np.sin(0.4), np.cos(0.4)]])
    np.testing.assert_allclose(matrix[:3, :3], rz @ rx, atol=1e-12)
    np.testing.assert_allclose(matrix[:3, 3], [0.3, 0, 0])
    back = convert.transform_to_matrix(convert.matrix_to_transform(matrix, "a", "b"))
    np.testing.assert_allclose(back, matrix, atol=1e-12)


def test_tool_path_round_trip_keeps_every_field_with_a_template_or_a_default_bound() -> None:
    path = hp.task_from_dict(TASK).initial_path.moved(2, [0.47, 0.18, 0.06])
    msg = convert.tool_path_to_msg(path)
    assert isinstance(msg, hl_msg.Path)
    assert msg.header.frame_id == "panda_link0"
    assert [m.mutable for m in msg.waypoints] == [wp.mutable for wp in path.waypoints]
    assert convert.tool_path_from_msg(msg, template=path) == path
    bare = convert.tool_path_from_msg(msg, default_bound=0.02)
    np.testing.assert_array_equal(bare.positions, path.positions)
    assert bare.waypoints[2].bound == 0.02 and bare.waypoints[2].centre == (0.47, 0.18, 0.06)
    with pytest.raises(ValueError, match="message has 10 waypoints, template path 3"):
        convert.tool_path_from_msg(msg, template=hp.Path(path.waypoints[:2] + path.waypoints[-1:]))


def test_the_server_reads_a_tool_path_message_as_the_same_request() -> None:
    path = hp.task_from_dict(TASK).initial_path
    request = convert.path_from_msg(convert.tool_path_to_msg(path))
    np.testing.assert_array_equal(request.positions, path.positions)
    assert request.frame == path.frame and request.speed == path.speed
    np.testing.assert_array_equal(request.orientation, path.orientation)


def test_pose_round_trip() -> None:
    msg = convert.pose_stamped([0.3, -0.1, 0.2], [0.0, 1.0, 0.0, 0.0], "board", rospy.Time(2))
    position, orientation = convert.pose_from_msg(msg)
    assert msg.header.frame_id == "board" and msg.header.stamp == rospy.Time(2)
    np.testing.assert_array_equal(position, [0.3, -0.1, 0.2])
    np.testing.assert_array_equal(orientation, [0.0, 1.0, 0.0, 0.0])


def _picture() -> np.ndarray:
    rng = np.random.default_rng(3)
    return rng.integers(0, 256, (7, 5, 3), dtype=np.uint8)


def test_bgr_image_round_trip_and_other_colour_encodings_through_cv_bridge() -> None:
    bgr = _picture()
    msg = convert.bgr_to_image(bgr, "top_camera", rospy.Time(4))
    assert (msg.encoding, msg.width, msg.height, msg.header.frame_id) == ("bgr8", 5, 7,
                                                                           "top_camera")
    np.testing.assert_array_equal(convert.image_to_bgr(msg), bgr)
    rgb = Image(height=7, width=5, encoding="rgb8", step=15,
                data=np.ascontiguousarray(bgr[:, :, ::-1]).tobytes())
    np.testing.assert_array_equal(convert.image_to_bgr(rgb), bgr)
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    mono = Image(height=7, width=5, encoding="mono8", step=5, data=grey.tobytes())
    np.testing.assert_array_equal(convert.image_to_bgr(mono), np.dstack([grey] * 3))
    padded = np.zeros((7, 16, 3), dtype=np.uint8)
    padded[:, :5] = bgr
    np.testing.assert_array_equal(convert.image_to_bgr(Image(
        height=7, width=5, encoding="bgr8", step=48, data=padded.tobytes())), bgr)
    with pytest.raises(ValueError, match=r"encoding '32FC1'\) cannot be read as bgr8"):
        convert.image_to_bgr(Image(height=1, width=1, encoding="32FC1", step=4, data=bytes(4)))
    with pytest.raises(ValueError, match="H×W×3 uint8"):
        convert.bgr_to_image(bgr.astype(float), "top_camera")


def test_mask_round_trip_drops_row_padding_and_refuses_colour() -> None:
    mask = np.where(_picture()[:, :, 0] > 127, 255, 0).astype(np.uint8)
    header = Header(frame_id="top_camera", stamp=rospy.Time(5))
    msg = convert.mask_to_image(mask, header)
    assert msg.encoding == "mono8" and msg.header.frame_id == "top_camera"
    np.testing.assert_array_equal(convert.mask_to_array(msg), mask)
    padded = np.zeros((7, 8), dtype=np.uint8)
    padded[:, :5] = mask
    np.testing.assert_array_equal(convert.mask_to_array(Image(
        height=7, width=5, encoding="mono8", step=8, data=padded.tobytes())), mask)
    with pytest.raises(ValueError, match="step 5 and 35 data bytes are too few"):
        convert.mask_to_array(Image(height=8, width=5, encoding="mono8", step=5,
                                    data=mask.tobytes()))
    with pytest.raises(ValueError, match="mask encoding must be mono8, got 'bgr8'"):
        convert.mask_to_array(convert.bgr_to_image(_picture(), "top_camera"))


def test_camera_info_round_trip_of_an_ideal_pinhole() -> None:
    k = np.array([[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]])
    msg = convert.camera_info_msg(640, 480, k, "wrist_camera_optical", rospy.Time(6))
    assert (msg.width, msg.height, msg.header.frame_id) == (640, 480, "wrist_camera_optical")
    assert msg.P[3] == 0.0 and msg.P[2] == 320.0
    back, dist = convert.camera_info_to_arrays(msg)
    np.testing.assert_array_equal(back, k)
    np.testing.assert_array_equal(dist, np.zeros(5))
    msg.D = []
    assert convert.camera_info_to_arrays(msg)[1] is None
