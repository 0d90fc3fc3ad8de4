#!/usr/bin/env python3
"""learning_server against ideal_robot_node: tiny speeds, NaN joint states and
wrenches, a far first point, tf1-style frames, long names; and the result's measured
waypoint times and tare bias."""

import unittest

import actionlib
import numpy as np
import rospy
import rostest
import tf2_ros
from actionlib_msgs.msg import GoalStatus
from harness_learning.msg import MoveToAction, MoveToGoal
from server_test_support import PATH_A, PATH_B, ServerHarness, goal

from harness_learning.ros import convert

HOLD_LATENCY = 0.25  # [s] a non-finite sample must be held within this
LONG = 100_000  # characters of a long input name


class LearningServerHardening(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("learning_server_hardening_test")
        cls.h = ServerHarness()
        cls.move_to = actionlib.SimpleActionClient("/learning_server/move_to", MoveToAction)
        assert cls.move_to.wait_for_server(rospy.Duration(60.0)), "no /learning_server/move_to"
        cls.trial = 0

    def tearDown(self) -> None:
        self.h.clear_faults()
        rospy.sleep(0.1)
        self.assert_move_to_ready()
        state, result, _, _ = self.h.run(goal(self.next_path()))
        self.assertEqual(state, GoalStatus.SUCCEEDED, f"after the test: {result.message}")
        self.assertEqual(len(result.forces), self.h.config.n_r)

    def next_path(self) -> np.ndarray:
        LearningServerHardening.trial += 1
        return PATH_A if self.trial % 2 else PATH_B

    def assert_move_to_ready(self) -> None:
        self.move_to.send_goal(MoveToGoal(named="ready"))
        self.assertTrue(self.move_to.wait_for_result(rospy.Duration(60.0)))
        result = self.move_to.get_result()
        self.assertEqual(self.move_to.get_state(), GoalStatus.SUCCEEDED, result.message)

    def refused(self, path_goal) -> str:
        """Runs a goal that must be refused before anything moves; returns its message."""
        state, result, t_sent, _ = self.h.run(path_goal, timeout=20.0)
        self.assertEqual(state, GoalStatus.ABORTED, result.message)
        self.assertFalse(result.success)
        self.assertEqual(list(result.forces), [])
        rospy.sleep(0.2)
        self.assertEqual([m for m in self.h.commands_since(t_sent) if len(m.points) > 1], [])
        return result.message

    def test_1_tiny_speeds_are_refused_naming_speed_and_duration_then_goals_succeed(self):
        for speed in (1e-300, 1e-320):
            with self.subTest(speed=speed):
                message = self.refused(goal(PATH_A, speed=speed))
                self.assertIn(f"path.speed is {speed:g} m/s", message)
                self.assertIn("take at least", message)
                self.assertIn(f"> max_duration {self.h.config.max_duration:g} s", message)
        state, result, _, _ = self.h.run(goal(PATH_A))
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)
        self.assert_move_to_ready()

    def nan_fault(self, fault: str):
        """Starts a path, switches the fault on mid-way; returns (result, hold, t_fault)."""
        h = self.h
        t_sent = rospy.get_time()
        h.client.send_goal(goal(self.next_path()))
        h.wait_for_trajectory(t_sent)
        rospy.sleep(0.3)
        t_fault = rospy.get_time()
        h.fault(fault, True)
        self.assertTrue(h.client.wait_for_result(rospy.Duration(10.0)))
        self.assertEqual(h.client.get_state(), GoalStatus.ABORTED)
        result = h.client.get_result()
        self.assertFalse(result.success)
        holds = h.holds_since(t_fault)
        self.assertEqual(len(holds), 1, "one hold command")
        _, held = convert.joint_trajectory_to_arrays(holds[0], h.config.joint_names)
        self.assertTrue(np.all(np.isfinite(held)), f"hold {held}")
        lower, upper = np.asarray(h.kinematics.lower), np.asarray(h.kinematics.upper)
        self.assertTrue(np.all(held[0] >= lower) and np.all(held[0] <= upper))
        return result, holds[0], t_fault

    def test_2_a_nan_joint_state_holds_at_the_last_finite_one_at_once(self):
        h = self.h
        result, hold, t_fault = self.nan_fault("nan_joint_state")
        joint = h.config.joint_names[rospy.get_param("/ideal_robot/nan_joint")]
        self.assertIn("non-finite joint state on /joint_states", result.message)
        self.assertIn(f"{joint} = nan", result.message)
        log = h.joints_since(t_fault - 0.5)
        first_nan = next(s for s, q in log if not np.all(np.isfinite(q)))
        last_finite = [q for s, q in log if s < first_nan and np.all(np.isfinite(q))][-1]
        latency = hold.header.stamp.to_sec() - first_nan
        rospy.loginfo(f"NaN joint state -> hold: {1e3 * latency:.1f} ms")
        self.assertLess(latency, HOLD_LATENCY)
        _, held = convert.joint_trajectory_to_arrays(hold, h.config.joint_names)
        np.testing.assert_allclose(held[0], last_finite, atol=1e-9)

    def test_3_a_nan_in_one_wrench_component_holds_at_once(self):
        h = self.h
        result, hold, t_fault = self.nan_fault("nan_wrench")
        self.assertIn("non-finite wrench on /ft_sensor/wrench: force.x = nan", result.message)
        first_nan = next(s for s, w in h.stamped_wrenches_since(t_fault - 0.5)
                         if not np.all(np.isfinite(w)))
        latency = hold.header.stamp.to_sec() - first_nan
        rospy.loginfo(f"NaN wrench force.x -> hold: {1e3 * latency:.1f} ms")
        self.assertLess(latency, HOLD_LATENCY)

    def test_4_a_far_first_point_is_refused_by_the_server_and_by_the_robot(self):
        h = self.h
        h.fault("creep", True)  # the arm drifts on joint 1 during the tare: plan start is stale
        message = self.refused(goal(self.next_path()))
        h.fault("creep", False)
        self.assertRegex(message, r"the trajectory's first point \(.*\) rad is [\d.]+ rad "
                                  r"\(panda_joint1\) from the current joints \(.*\) rad > "
                                  rf"max_start_distance {h.config.max_start_distance:g} rad")
        # The robot's controller refuses a command that would jump, as ros_control's would.
        rospy.sleep(0.2)
        q = h.current_joints()
        far = q.copy()
        far[0] += 0.3
        command = convert.joint_trajectory(h.config.joint_names, [0.0, 1.0], [far, far],
                                           stamp=rospy.Time.now())
        publisher = rospy.Publisher(h.config.command_topic, type(command), queue_size=1)
        deadline = rospy.get_time() + 5.0
        while publisher.get_num_connections() < 1 and rospy.get_time() < deadline:
            rospy.sleep(0.05)
        publisher.publish(command)
        rospy.sleep(0.5)
        np.testing.assert_allclose(h.current_joints(), q, atol=1e-9)
        publisher.unregister()

    def test_5_tf1_style_frames_are_accepted_as_their_tf2_name(self):
        h = self.h
        state, result, _, _ = h.run(goal(self.next_path(), frame="/panda_link0"))
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)
        broadcaster = tf2_ros.StaticTransformBroadcaster()
        offset = np.eye(4)
        offset[:3, 3] = [0.40, 0.0, 0.30]
        broadcaster.sendTransform(convert.matrix_to_transform(offset, "panda_link0", "board",
                                                              rospy.Time.now()))
        state, result, _, _ = h.run(goal(PATH_B - offset[:3, 3], frame="/board"))
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)
        rospy.sleep(0.05)
        reached = h.tcp_position(h.current_joints())
        self.assertLess(np.linalg.norm(reached - PATH_B[-1]), 1e-3, f"final TCP {reached}")

    def test_6_long_names_are_quoted_in_at_most_200_characters(self):
        message = self.refused(goal(PATH_A, frame="f" * LONG))
        self.assertIn(f"({LONG} characters)", message)
        self.assertLess(len(message), 800)
        self.move_to.send_goal(MoveToGoal(named="n" * LONG))
        self.assertTrue(self.move_to.wait_for_result(rospy.Duration(10.0)))
        self.assertEqual(self.move_to.get_state(), GoalStatus.ABORTED)
        message = self.move_to.get_result().message
        self.assertIn(f"({LONG} characters)", message)
        self.assertLess(len(message), 800)

    def test_7_the_result_carries_measured_waypoint_times_and_the_tare(self):
        h = self.h
        path = self.next_path()
        state, result, t_sent, _ = h.run(goal(path))
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)
        times = np.asarray(result.waypoint_times)
        self.assertEqual(times.shape, (len(path),))
        self.assertTrue(np.all(np.diff(times) > 0.0), times)
        self.assertLessEqual(times[-1], result.duration)
        trajectory = h.wait_for_trajectory(t_sent)
        start = trajectory.header.stamp.to_sec()
        log = h.joints_since(start)
        stamps = np.array([s for s, _ in log]) - start
        for index, (when, position) in enumerate(zip(times, path, strict=True)):
            q = log[int(np.argmin(np.abs(stamps - when)))][1]
            gap = np.linalg.norm(h.tcp_position(q) - position)
            self.assertLess(gap, 3e-3, f"waypoint {index} at {when:.3f} s: TCP {gap} m away")
        window = h.config.tare_window
        stamped = h.stamped_wrenches_since(start - window - 0.2)
        before = [s for s, _ in stamped if s < start]
        tare = [w for s, w in stamped if s < start and s > before[-1] - window - 0.05]
        expected = np.mean(tare, axis=0)  # the last tare window before the trajectory
        bias = convert.wrench_to_array(result.bias)
        rospy.loginfo(f"bias {np.round(bias, 3)} N, published mean {np.round(expected, 3)} N")
        np.testing.assert_allclose(bias[:3], expected[:3], atol=0.05)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "learning_server_hardening", LearningServerHardening)
