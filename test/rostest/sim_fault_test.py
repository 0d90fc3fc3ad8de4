#!/usr/bin/env python3
"""A simulation fault through ROS: sim_node's world diverges during a path (a real blow-up,
diverging_sim_node.py); sim_node restores the trial's start state and reports it, and the
learning server fails the goal with a message naming the simulation — not a force limit, not
a success. The next goal, after the supervisor's reset, executes normally."""

import unittest

import actionlib
import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray
from harness_learning.msg import ExecutePathAction, ExecutePathGoal
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from harness_learning.robot.config import DEFAULT_ROBOT_YAML
from harness_learning.ros import convert
from harness_learning.tasks import path as hl_path


class SimulationFaultThroughRos(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("sim_fault_test")
        cls.task = hl_path.load_task(DEFAULT_ROBOT_YAML.parent / "tasks" / "spc1.yaml")
        cls.faults: list[str] = []
        rospy.Subscriber("/sim_node/fault", DiagnosticArray,
                         lambda m: cls.faults.append(m.status[0].message))
        cls.execute = actionlib.SimpleActionClient("/learning_server/execute_path",
                                                   ExecutePathAction)
        assert cls.execute.wait_for_server(rospy.Duration(120.0)), "learning server not up"
        rospy.wait_for_service("/sim_node/reset", 60.0)
        cls.reset = rospy.ServiceProxy("/sim_node/reset", Trigger)

    def run_path(self):
        self.execute.send_goal(ExecutePathGoal(path=convert.tool_path_to_msg(
            self.task.initial_path)))
        self.assertTrue(self.execute.wait_for_result(rospy.Duration(120.0)), "no result")
        return self.execute.get_state(), self.execute.get_result()

    def test_a_diverging_path_fails_naming_the_simulation_and_the_next_one_runs(self):
        self.assertTrue(self.reset().success)
        start = np.array(rospy.wait_for_message("/joint_states", JointState, 30.0).position)
        state, result = self.run_path()
        self.assertNotEqual(state, GoalStatus.SUCCEEDED)
        self.assertFalse(result.success)
        self.assertTrue(result.message.startswith("simulation fault: mjWARN_BADQACC"),
                        result.message)
        self.assertIn("in sim_node", result.message)
        self.assertNotIn("force limit", result.message)
        self.assertEqual(len(self.faults), 1, self.faults)
        # sim_node restored the trial's start state and the server held the arm there.
        rospy.sleep(0.5)
        after = np.array(rospy.wait_for_message("/joint_states", JointState, 30.0).position)
        np.testing.assert_allclose(after, start, atol=1e-4)
        # The next goal after a reset is an ordinary trial.
        self.assertTrue(self.reset().success)
        state, result = self.run_path()
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)
        self.assertTrue(result.success, result.message)
        self.assertEqual(len(self.faults), 1, self.faults)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "sim_fault", SimulationFaultThroughRos)
