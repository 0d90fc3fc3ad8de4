#!/usr/bin/env python3
"""The tare against a drifting F/T bias: ideal_robot_node's bias_drift on, the
same path from the same start scored (chapter-6 score, harness_learning.learning.scoring) by a tared
learning server and by an untared one. With the tare the score under drift stays within 2 %
of its drift-free score; without it, it does not."""

import unittest

import actionlib
import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from harness_learning.msg import ExecutePathAction, MoveToAction, MoveToGoal
from server_test_support import ServerHarness, goal

from harness_learning.learning import scoring
from harness_learning.ros import convert

SCORE_KIND = "peak_mean_variance"  # the chapter-6 score (config/learner.yaml)
TOLERANCE = 0.02  # relative score change the tare must keep under drift
# From the ready pose's TCP (0.307, 0, 0.465) m in panda_link0 through a loop near it.
PATH = np.array([[0.307, 0.0, 0.465], [0.36, 0.05, 0.42], [0.42, 0.0, 0.38],
                 [0.38, -0.06, 0.42], [0.33, -0.02, 0.45]])
SERVERS = ("/learning_server", "/learning_server_untared")
RUNS = 2  # runs per server and condition; their mean is the score (the runs' jitter is logged)


class LearningServerTare(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("learning_server_tare_test")
        cls.h = ServerHarness()
        cls.clients = {}
        for name in SERVERS:
            client = actionlib.SimpleActionClient(f"{name}/execute_path", ExecutePathAction)
            assert client.wait_for_server(rospy.Duration(60.0)), name
            cls.clients[name] = client
        cls.move_to = actionlib.SimpleActionClient("/learning_server/move_to", MoveToAction)
        assert cls.move_to.wait_for_server(rospy.Duration(60.0))

    def score(self, server: str) -> tuple[float, np.ndarray]:
        """(score, bias (6,)) of one run of PATH from the ready pose on server."""
        self.move_to.send_goal(MoveToGoal(named="ready"))
        self.assertTrue(self.move_to.wait_for_result(rospy.Duration(60.0)))
        self.assertEqual(self.move_to.get_state(), GoalStatus.SUCCEEDED,
                         self.move_to.get_result().message)
        rospy.sleep(0.1)
        client = self.clients[server]
        client.send_goal(goal(PATH))
        self.assertTrue(client.wait_for_result(rospy.Duration(60.0)))
        result = client.get_result()
        self.assertEqual(client.get_state(), GoalStatus.SUCCEEDED, result.message)
        rospy.loginfo(f"{server}: waypoints passed at {np.round(result.waypoint_times, 3)} s, "
                      f"peak force {max(result.forces):.3f} N")
        return scoring.force_score(result.forces, SCORE_KIND), convert.wrench_to_array(
            result.bias)

    def mean_score(self, server: str) -> tuple[float, np.ndarray]:
        """(mean score, last bias) of RUNS runs of PATH on server."""
        runs = [self.score(server) for _ in range(RUNS)]
        scores = [score for score, _ in runs]
        rospy.loginfo(f"{server}: scores {np.round(scores, 4)}")
        return float(np.mean(scores)), runs[-1][1]

    def test_the_tare_keeps_the_score_under_a_drifting_bias(self):
        h = self.h
        free = {name: self.mean_score(name) for name in SERVERS}
        h.fault("bias_drift", True)
        try:
            drift = {name: self.mean_score(name) for name in SERVERS}
        finally:
            h.fault("bias_drift", False)
        change = {name: abs(drift[name][0] - free[name][0]) / abs(free[name][0])
                  for name in SERVERS}
        for name in SERVERS:
            before, after = np.round(free[name][1][:3], 3), np.round(drift[name][1][:3], 3)
            rospy.loginfo(f"{name}: score {free[name][0]:.4f} drift-free, {drift[name][0]:.4f} "
                          f"under drift ({100 * change[name]:.2f} %); bias {before} -> {after} N")
        tared, untared = SERVERS
        offset = rospy.get_param("/ideal_robot/bias_drift/offset")
        self.assertGreater(np.linalg.norm(drift[tared][1][:3] - free[tared][1][:3]),
                           0.8 * offset, "the tare did not see the bias")
        np.testing.assert_array_equal(drift[untared][1], np.zeros(6))
        self.assertLessEqual(change[tared], TOLERANCE)
        self.assertGreater(change[untared], TOLERANCE)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "learning_server_tare", LearningServerTare)
