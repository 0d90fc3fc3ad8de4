#!/usr/bin/env python3
"""MoveTo at /learning_server/move_to against ideal_robot_node: named, joint and TCP pose goals
are reached along trajectories that keep the planner margin from the board scene (sampled every
millisecond of trajectory time), bad goals are refused with their reason, cancel holds."""

import threading
import unittest

import actionlib
import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseStamped
from harness_learning.msg import MoveToAction, MoveToGoal
from server_test_support import ServerHarness
from visualization_msgs.msg import Marker, MarkerArray

from harness_learning.board import scene
from harness_learning.common.rotations import pose_matrix
from harness_learning.execution.planning import interpolate_joints
from harness_learning.robot.transit import TransitConfig, make_planner
from harness_learning.ros import convert


class MoveTo(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("move_to_test")
        cls.h = ServerHarness()
        cls.transit = TransitConfig.from_dict(rospy.get_param("/learning_server"))
        cls.model = scene.collision_model(rospy.get_param("/robot_description"),
                                          scene.load_scene())
        cls.planner = make_planner(cls.model, cls.transit)
        cls.client = actionlib.SimpleActionClient("/learning_server/move_to", MoveToAction)
        assert cls.client.wait_for_server(rospy.Duration(60.0)), "no /learning_server/move_to"
        cls.markers: list[MarkerArray] = []
        cls.marker_lock = threading.Lock()
        rospy.Subscriber("/harness/transit", MarkerArray, cls._on_markers, queue_size=10)

    @classmethod
    def _on_markers(cls, msg: MarkerArray) -> None:
        with cls.marker_lock:
            cls.markers.append(msg)

    def move(self, goal: MoveToGoal, timeout: float = 60.0):
        """(state, result, trajectory or None) of one goal."""
        t_sent = rospy.get_time()
        self.client.send_goal(goal)
        self.assertTrue(self.client.wait_for_result(rospy.Duration(timeout)), "no result")
        multi = [m for m in self.h.commands_since(t_sent) if len(m.points) > 1]
        return self.client.get_state(), self.client.get_result(), (multi[0] if multi else None)

    def check_trajectory(self, trajectory) -> np.ndarray:
        """Margin at every ms of trajectory time, joint speeds; returns the final joints."""
        names = self.h.config.joint_names
        times, joints = convert.joint_trajectory_to_arrays(trajectory, names)
        clearance = min(self.model.clearance(interpolate_joints(times, joints, t))
                        for t in np.arange(0.0, times[-1] + 1e-9, 0.001))
        self.assertGreaterEqual(clearance, self.transit.margin)
        speeds = np.abs(np.diff(joints, axis=0)) / np.diff(times)[:, None]
        limit = self.transit.velocity_scale * np.asarray(self.h.kinematics.velocity_limits)
        self.assertTrue(np.all(speeds <= limit * (1 + 1e-6)), f"{speeds.max(axis=0)} > {limit}")
        return joints[-1]

    def assert_reached(self, goal_joints: np.ndarray) -> None:
        rospy.sleep(0.2)
        q = self.h.current_joints()
        self.assertLessEqual(np.max(np.abs(q - goal_joints)), self.h.config.joint_tolerance)

    def test_1_named_poses_are_reached_keeping_the_margin(self):
        for name in ("picture", "marker_view", "ready"):
            state, result, trajectory = self.move(MoveToGoal(named=name))
            self.assertEqual(state, GoalStatus.SUCCEEDED, f"{name}: {result.message}")
            self.assertTrue(result.success)
            self.assertGreater(result.duration, 0.0)
            self.assertIsNotNone(trajectory, name)
            final = self.check_trajectory(trajectory)
            np.testing.assert_allclose(final, result.goal_joints, atol=1e-9)
            self.assert_reached(np.asarray(result.goal_joints))
            pose = self.transit.poses[name]
            if pose.joints is not None:
                np.testing.assert_allclose(result.goal_joints, pose.joints, atol=1e-9)
            else:
                tcp = self.h.kinematics.forward(np.asarray(result.goal_joints))
                np.testing.assert_allclose(tcp, pose_matrix(pose.position, pose.orientation),
                                           atol=1e-4)

    def test_2_joint_and_tcp_pose_goals_are_reached(self):
        q = np.array([0.5, -0.4, 0.1, -2.0, 0.0, 1.7, 0.6])
        state, result, trajectory = self.move(MoveToGoal(joints=q.tolist()))
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)
        self.check_trajectory(trajectory)
        self.assert_reached(q)
        goal = MoveToGoal()
        goal.pose = PoseStamped()
        goal.pose.header.frame_id = "panda_link0"
        goal.pose.pose.position.x, goal.pose.pose.position.y, goal.pose.pose.position.z = (
            0.45, 0.20, 0.08)
        goal.pose.pose.orientation.x = 1.0
        state, result, trajectory = self.move(goal)
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)
        self.check_trajectory(trajectory)
        tcp = self.h.kinematics.forward(np.asarray(result.goal_joints))[:3, 3]
        np.testing.assert_allclose(tcp, [0.45, 0.20, 0.08], atol=1e-4)
        self.assert_reached(np.asarray(result.goal_joints))

    def test_3_the_planned_path_is_drawn_in_the_transit_namespace(self):
        state, result, _ = self.move(MoveToGoal(named="picture"))
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)
        with self.marker_lock:
            latest = self.markers[-1]
        marker = latest.markers[0]
        self.assertEqual((marker.ns, marker.type), ("transit", Marker.LINE_STRIP))
        end = self.h.kinematics.forward(np.asarray(result.goal_joints))[:3, 3]
        p = marker.points[-1]
        np.testing.assert_allclose([p.x, p.y, p.z], end, atol=1e-6)

    def test_4_bad_goals_are_refused_with_their_reason_and_nothing_moves(self):
        inside_clip = MoveToGoal()
        inside_clip.pose.header.frame_id = "panda_link0"
        inside_clip.pose.pose.position.x, inside_clip.pose.pose.position.y = 0.5, 0.02
        inside_clip.pose.pose.position.z = 0.02
        inside_clip.pose.pose.orientation.x = 1.0
        beyond = np.asarray(self.transit.poses["ready"].joints).copy()
        beyond[3] = 0.3
        cases = [(MoveToGoal(named="nowhere"), "move_to.named = 'nowhere' is not a pose"),
                 (inside_clip, "no collision-free IK solution"),
                 (MoveToGoal(joints=beyond.tolist()), "goal[3] (panda_joint4) = 0.3000 rad is "
                                                       "outside the joint limits"),
                 (MoveToGoal(named="ready", joints=beyond.tolist()), "exactly one of"),
                 (MoveToGoal(named="ready", lift=5.0), "move_to.lift")]
        for goal, text in cases:
            t_sent = rospy.get_time()
            state, result, _ = self.move(goal, timeout=10.0)
            self.assertEqual(state, GoalStatus.ABORTED, text)
            self.assertIn(text, result.message)
            self.assertFalse(result.success)
            self.assertEqual(self.h.commands_since(t_sent), [], text)

    def test_5_cancel_holds_the_arm(self):
        state, result, _ = self.move(MoveToGoal(named="ready"))
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)
        t_sent = rospy.get_time()
        self.client.send_goal(MoveToGoal(named="picture"))
        trajectory = self.h.wait_for_trajectory(t_sent)
        times, _ = convert.joint_trajectory_to_arrays(trajectory, self.h.config.joint_names)
        rospy.sleep(0.4 * times[-1])
        t_cancel = rospy.get_time()
        self.client.cancel_goal()
        self.assertTrue(self.client.wait_for_result(rospy.Duration(5.0)))
        self.assertEqual(self.client.get_state(), GoalStatus.PREEMPTED)
        self.assertEqual(len(self.h.holds_since(t_cancel)), 1)
        rospy.sleep(0.3)
        q_held = self.h.current_joints()
        rospy.sleep(0.3)
        self.assertLess(np.max(np.abs(self.h.current_joints() - q_held)), 1e-3)
        state, result, _ = self.move(MoveToGoal(named="ready"))
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "move_to", MoveTo)
