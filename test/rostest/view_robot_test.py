#!/usr/bin/env python3
"""view_robot.launch: robot_description is the generated URDF; TF matches the C++ FK."""

import unittest

import numpy as np
import rospy
import rostest
import tf2_ros

from harness_learning.robot.description import panda_kinematics, urdf_xml
from harness_learning.ros import convert

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])  # the launch's default [rad]


def lookup(buffer: tf2_ros.Buffer, child: str) -> np.ndarray:
    """(4, 4) pose of `child` in panda_link0 from TF."""
    t = buffer.lookup_transform("panda_link0", child, rospy.Time(0), rospy.Duration(20.0))
    return convert.transform_to_matrix(t)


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
