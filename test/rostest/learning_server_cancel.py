#!/usr/bin/env python3
"""learning_server against ideal_robot_node: cancels at random moments stop the arm at once."""

import unittest

import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from server_test_support import PATH_A, PATH_B, ServerHarness, goal

from harness_learning.ros import convert

CANCELS = 20


class LearningServerCancel(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("learning_server_cancel_test")
        cls.h = ServerHarness()

    def test_each_cancel_holds_the_arm_and_the_next_goal_succeeds(self):
        h = self.h
        rng = np.random.default_rng(20)
        names = h.config.joint_names
        latencies = []
        for trial in range(CANCELS):
            path = PATH_A if trial % 2 == 0 else PATH_B
            t_sent = rospy.get_time()
            h.client.send_goal(goal(path))
            trajectory = h.wait_for_trajectory(t_sent)
            times, _ = convert.joint_trajectory_to_arrays(trajectory, names)
            rospy.sleep(float(rng.uniform(0.0, 0.9 * times[-1])))
            t_cancel = rospy.get_time()
            h.client.cancel_goal()
            self.assertTrue(h.client.wait_for_result(rospy.Duration(5.0)), f"trial {trial}")
            self.assertEqual(h.client.get_state(), GoalStatus.PREEMPTED, f"trial {trial}")
            result = h.client.get_result()
            self.assertFalse(result.success)
            self.assertEqual(list(result.forces), [], "samples must be discarded")
            holds = h.holds_since(t_cancel)
            self.assertEqual(len(holds), 1, f"trial {trial}: one hold command after the cancel")
            latencies.append(holds[0].header.stamp.to_sec() - t_cancel)
            # The arm stays at the hold point once hold_time has passed.
            rospy.sleep(h.config.hold_time + 0.1)
            _, hold_q = convert.joint_trajectory_to_arrays(holds[0], names)
            first = h.current_joints()
            rospy.sleep(0.1)
            np.testing.assert_allclose(h.current_joints(), first, atol=1e-9)
            np.testing.assert_allclose(first, hold_q[0], atol=1e-9)
            state, result, _, _ = h.run(goal(PATH_B if trial % 2 == 0 else PATH_A))
            self.assertEqual(state, GoalStatus.SUCCEEDED, f"trial {trial}: {result.message}")
            self.assertEqual(len(result.forces), h.config.n_r)
        rospy.loginfo(f"cancel -> hold command: median {1e3 * np.median(latencies):.1f} ms, "
                      f"max {1e3 * np.max(latencies):.1f} ms over {CANCELS} cancels")


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "learning_server_cancel", LearningServerCancel)
