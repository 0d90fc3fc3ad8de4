#!/usr/bin/env python3
"""view_robot.launch: robot_description is the generated URDF; TF matches the C++ FK."""

import unittest

import numpy as np
import rospy
import rostest
import tf2_ros

from harness_learning.robot_description import panda_kinematics, urdf_xml

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])  # the launch's default [rad]


def lookup(buffer: tf2_ros.Buffer, child: str) -> np.ndarray:
    """(4, 4) pose of `child` in panda_link0 from TF."""
    t = buffer.lookup_transform("panda_link0", child, rospy.Time(0), rospy.Duration(20.0))
    x, y, z, w = (getattr(t.transform.rotation, a) for a in "xyzw")
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = [getattr(t.transform.translation, a) for a in "xyz"]
    return pose


class ViewRobotTest(unittest.TestCase):
    def test_robot_description_is_the_generated_urdf(self) -> None:
        self.assertEqual(rospy.get_param("/robot_description"), urdf_xml())

    def test_tf_of_the_tool_frames_matches_forward_kinematics(self) -> None:
        buffer = tf2_ros.Buffer()
        tf2_ros.TransformListener(buffer)
        kin = panda_kinematics()
        for link in ("panda_link4", "panda_link8", "ft_sensor", "fingers", "tcp"):
            expected = kin.forward_link(READY, link)
            np.testing.assert_allclose(lookup(buffer, link), expected, atol=1e-6, err_msg=link)


if __name__ == "__main__":
    rospy.init_node("view_robot_test")
    rostest.rosrun("harness_learning", "view_robot_test", ViewRobotTest)
