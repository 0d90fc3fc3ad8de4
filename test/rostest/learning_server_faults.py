#!/usr/bin/env python3
"""learning_server against ideal_robot_node's faults: every one stops the arm and fails."""

import re
import unittest

import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from server_test_support import PATH_A, PATH_B, ServerHarness, goal

from harness_learning import core

MARGIN = 0.3  # [s] allowed beyond a configured limit for the result to arrive


class LearningServerFaults(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("learning_server_faults_test")
        cls.h = ServerHarness()
        cls.trial = 0

    def tearDown(self) -> None:
        self.h.clear_faults()
        rospy.sleep(0.1)
        state, result, _, _ = self.h.run(goal(self.next_path()))
        self.assertEqual(state, GoalStatus.SUCCEEDED, f"after the fault: {result.message}")
        self.assertEqual(len(result.forces), self.h.config.n_r)

    def next_path(self) -> np.ndarray:
        LearningServerFaults.trial += 1
        return PATH_A if self.trial % 2 else PATH_B

    def fault_during_motion(self, fault: str, after: float = 0.3):
        """Starts a path, switches the fault on after [s]; returns result, t_fault, t_done."""
        h = self.h
        t_sent = rospy.get_time()
        h.client.send_goal(goal(self.next_path()))
        h.wait_for_trajectory(t_sent)
        rospy.sleep(after)
        t_fault = rospy.get_time()
        h.fault(fault, True)
        self.assertTrue(h.client.wait_for_result(rospy.Duration(10.0)))
        t_done = rospy.get_time()
        self.assertEqual(h.client.get_state(), GoalStatus.ABORTED)
        result = h.client.get_result()
        self.assertFalse(result.success)
        self.assertEqual(list(result.forces), [])
        holds = h.holds_since(t_fault)
        self.assertEqual(len(holds), 1, "one hold command before the result")
        self.assertLessEqual(holds[0].header.stamp.to_sec(), t_done)
        return result, holds[0], t_fault, t_done

    def test_a_force_spike_stops_the_arm_with_the_force_limit_message(self):
        h = self.h
        result, hold, t_fault, t_done = self.fault_during_motion("force_spike")
        match = re.fullmatch(r"force limit exceeded: ([\d.]+) N > ([\d.]+) N", result.message)
        self.assertIsNotNone(match, result.message)
        self.assertGreater(float(match.group(1)), h.config.force_limit)
        self.assertEqual(float(match.group(2)), h.config.force_limit)
        stamped = h.stamped_wrenches_since(t_fault - 0.05)
        limit = h.config.force_limit
        over = [s for s, w in stamped if core.contact_force(w, h.config.d_sc) > limit]
        self.assertTrue(over, "the test saw no wrench above the limit")
        latency = hold.header.stamp.to_sec() - over[0]
        later = sum(1 for s, _ in stamped if over[0] < s < hold.header.stamp.to_sec())
        rospy.loginfo(f"force limit crossing -> hold command: {1e3 * latency:.2f} ms, "
                      f"{later} later wrench(es) published before it")
        self.assertLess(latency, 0.1)
        self.assertLess(t_done - t_fault, MARGIN + 0.2)

    def test_dropped_wrenches_end_in_a_sensor_timeout(self):
        cfg = self.h.config
        result, _, t_fault, t_done = self.fault_during_motion("drop_wrench")
        self.assertIn("sensor timeout: no wrench on /ft_sensor/wrench for", result.message)
        self.assertIn(f"> sensor_timeout {cfg.sensor_timeout} s", result.message)
        self.assertGreaterEqual(t_done - t_fault, cfg.sensor_timeout)
        self.assertLess(t_done - t_fault, cfg.sensor_timeout + MARGIN)

    def test_frozen_joint_states_end_in_a_stale_joint_state_failure(self):
        cfg = self.h.config
        result, _, t_fault, t_done = self.fault_during_motion("freeze_joint_states")
        self.assertIn("joint states stale: no /joint_states for", result.message)
        self.assertIn(f"> joint_state_timeout {cfg.joint_state_timeout} s", result.message)
        self.assertGreaterEqual(t_done - t_fault, cfg.joint_state_timeout)
        self.assertLess(t_done - t_fault, cfg.joint_state_timeout + MARGIN)

    def test_a_goal_on_stale_joint_states_is_rejected_before_moving(self):
        h = self.h
        h.fault("freeze_joint_states", True)
        rospy.sleep(h.config.joint_state_timeout + 0.1)
        state, result, t_sent, _ = h.run(goal(self.next_path()))
        self.assertEqual(state, GoalStatus.ABORTED)
        self.assertIn("joint states stale: last /joint_states", result.message)
        rospy.sleep(0.1)
        self.assertEqual(h.commands_since(t_sent), [])

    def test_an_ignored_command_ends_in_a_timeout_after_duration_plus_settle_time(self):
        h = self.h
        h.fault("ignore_commands", True)
        state, result, t_sent, t_done = h.run(goal(self.next_path()))
        self.assertEqual(state, GoalStatus.ABORTED)
        self.assertFalse(result.success)
        match = re.match(r"timeout: final point not reached within ([\d.]+) s \(trajectory "
                         r"([\d.]+) s \+ settle_time ([\d.]+) s\); largest joint error "
                         r"([\d.]+) rad > joint_tolerance", result.message)
        self.assertIsNotNone(match, result.message)
        duration, settle = float(match.group(2)), float(match.group(3))
        self.assertEqual(settle, h.config.settle_time)
        self.assertGreater(float(match.group(4)), h.config.joint_tolerance)
        self.assertGreaterEqual(t_done - t_sent, duration + settle)
        # the server's clock starts with the trajectory, after the goal's tare window
        t_start = h.trajectory_received_at(t_sent)
        self.assertLess(t_done - t_start, duration + settle + MARGIN)
        holds = h.holds_since(t_sent)
        self.assertEqual(len(holds), 1)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "learning_server_faults", LearningServerFaults)
