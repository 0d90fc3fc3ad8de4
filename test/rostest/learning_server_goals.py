#!/usr/bin/env python3
"""learning_server against ideal_robot_node: a good path succeeds, bad goals never move it."""

import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from actionlib_msgs.msg import GoalStatus
from server_test_support import DOWN, PATH_A, PATH_B, ServerHarness, goal

from harness_learning import core
from harness_learning.common.rotations import matrix_to_quaternion
from harness_learning.ros import convert


class LearningServerGoals(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("learning_server_goals_test")
        cls.h = ServerHarness()
        profile = rospy.get_param("/ideal_robot/profile")
        cls.anchor = np.array(profile["anchor"])
        cls.stiffness = float(profile["stiffness"])

    def test_a_four_waypoint_path_succeeds_and_returns_the_forces_the_robot_published(self):
        h = self.h
        feedback_before = len(h.feedback)
        state, result, t_sent, _ = h.run(goal(PATH_A))
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)
        self.assertTrue(result.success)
        self.assertEqual(result.message, "")
        self.assertEqual(len(result.forces), h.config.n_r)
        commands = h.commands_since(t_sent)
        self.assertEqual(len(commands), 1, "exactly one trajectory, no hold")
        times, joints = convert.joint_trajectory_to_arrays(commands[0], h.config.joint_names)
        self.assertAlmostEqual(result.duration, times[-1], delta=0.3)
        rospy.sleep(0.05)
        reached = h.tcp_position(h.current_joints())
        self.assertLess(np.linalg.norm(reached - PATH_A[-1]), 1e-3, f"final TCP {reached}")
        # The forces, recomputed from the published wrenches through DESIGN §6–7: those
        # stamped from the command to the arrival at the last waypoint, on a uniform time grid.
        t_start = commands[0].header.stamp.to_sec()
        end = t_start + result.waypoint_times[-1]
        stamped = [(s, w) for s, w in h.stamped_wrenches_since(t_start) if s <= end]
        stamps = np.array([s for s, _ in stamped])
        wrenches = np.array([w for _, w in stamped])
        raw = core.contact_force(wrenches, h.config.d_sc)
        on_grid = np.interp(np.linspace(stamps[0], stamps[-1], len(raw)), stamps, raw)
        expected = core.resample_forces(on_grid, h.config.n_r)
        forces = np.asarray(result.forces)
        mean_gap = float(np.mean(np.abs(forces - expected)))
        rospy.loginfo(f"{len(wrenches)} wrenches; mean |forces - recomputed| = {mean_gap:.4f} N")
        self.assertLess(mean_gap, 0.05 * float(np.mean(expected)))
        # ... and the profile: spring force at the path's end (noise averages out in a bin).
        # Where recording ends depends on scheduling too: against the profile's last 5 %.
        last = joints[-max(2, len(joints) // 20):]
        end_profile = [self.stiffness * np.linalg.norm(h.tcp_position(q) - self.anchor)
                       for q in last]
        self.assertGreaterEqual(float(np.mean(forces[-5:])), min(end_profile) - 0.15)
        self.assertLessEqual(float(np.mean(forces[-5:])), max(end_profile) + 0.15)
        # Where recording begins depends on scheduling (a loaded machine delays the first
        # samples), so the start is checked against the profile over the first quarter.
        first_quarter = joints[: max(2, len(joints) // 4)]
        profile = [self.stiffness * np.linalg.norm(h.tcp_position(q) - self.anchor)
                   for q in first_quarter]
        self.assertGreaterEqual(float(np.mean(forces[:5])), min(profile) - 0.15)
        self.assertLessEqual(float(np.mean(forces[:5])), max(profile) + 0.15)
        feedback = h.feedback[feedback_before:]
        self.assertGreaterEqual(len(feedback) / result.duration, 10.0, "feedback below 10 Hz")
        progress = [p for _, p, _ in feedback]
        self.assertEqual(progress, sorted(progress))
        self.assertTrue(all(0.0 <= p <= 1.0 for p in progress))

    def test_a_path_in_a_known_frame_is_moved_to_the_base(self):
        h = self.h
        broadcaster = tf2_ros.StaticTransformBroadcaster()
        offset = np.eye(4)
        offset[:3, 3] = [0.40, 0.0, 0.30]
        broadcaster.sendTransform(convert.matrix_to_transform(offset, "panda_link0", "board",
                                                              rospy.Time.now()))
        local = PATH_B - offset[:3, 3]
        state, result, _, _ = h.run(goal(local, frame="board"))
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)
        rospy.sleep(0.05)
        reached = h.tcp_position(h.current_joints())
        self.assertLess(np.linalg.norm(reached - PATH_B[-1]), 1e-3, f"final TCP {reached}")

    def test_bad_goals_are_rejected_with_a_specific_message_and_nothing_is_commanded(self):
        h = self.h
        a, b = PATH_A[0], PATH_A[1]
        q = h.current_joints()  # the arm rests: the ideal robot's joint states are exact
        here = h.tcp_position(q)
        at_rest = matrix_to_quaternion(h.kinematics.forward(q)[:3, :3])  # no turn either
        cases = [
            # Paths that would not move the arm (they used to end after the "motion" with no
            # wrench sample while moving): refused before anything is commanded.
            ("at the start", goal([here, here], speed=0.01, orientation=at_rest),
             "path.waypoints lie within 0.000 mm of the start (the TCP at "),
            ("0.1 mm there and back", goal([here, here + np.array([0.0, 1e-4, 0.0]), here],
                                           speed=0.01, orientation=at_rest),
             "path.waypoints lie within 0.100 mm of the start"),
            ("empty", goal(np.zeros((0, 3))), "path.waypoints has 0 point(s)"),
            ("one point", goal([a]), "path.waypoints has 1 point(s)"),
            ("NaN", goal([a, [b[0], np.nan, b[2]]]), "path.waypoints[1].position.y is nan"),
            ("inf", goal([[np.inf, a[1], a[2]], b]), "path.waypoints[0].position.x is inf"),
            ("unknown frame", goal([a, b], frame="no_such_frame"),
             "path.header.frame_id 'no_such_frame' is unknown"),
            ("empty frame", goal([a, b], frame=""), "path.header.frame_id is empty"),
            ("outside workspace", goal([a, [0.95, 0.0, 0.3]]),
             "path.waypoints[1].position.x = 0.9500 m (in panda_link0) is outside the workspace"),
            ("below the table", goal([[0.4, 0.0, -0.05], b]),
             "path.waypoints[0].position.z = -0.0500 m"),
            ("unreachable", goal([a, [0.85, 0.6, 0.0]]),
             "planning failed: waypoint 1 at (0.850, 0.600, 0.000) m is unreachable"),
            ("zero speed", goal([a, b], speed=0.0), "path.speed is 0.0 m/s; it must be > 0"),
            ("negative speed", goal([a, b], speed=-0.05), "path.speed is -0.05 m/s"),
            ("over-speed", goal([a, b], speed=0.5),
             f"path.speed is 0.5 m/s; it must be > 0 and <= max_speed {h.config.max_speed}"),
            ("non-unit quaternion", goal([a, b], orientation=2.0 * DOWN),
             "path.orientation (x, y, z, w) = (2, 0, 0, 0) has norm 2.000000"),
            ("zero quaternion", goal([a, b], orientation=np.zeros(4)),
             "has norm 0.000000; a unit quaternion"),
        ]
        t0 = rospy.get_time()
        for name, bad_goal, message in cases:
            with self.subTest(name):
                state, result, _, _ = h.run(bad_goal, timeout=10.0)
                self.assertEqual(state, GoalStatus.ABORTED, name)
                self.assertFalse(result.success)
                self.assertEqual(list(result.forces), [])
                self.assertIn(message, result.message)
                if name in ("at the start", "0.1 mm there and back"):
                    self.assertIn("nothing to execute", result.message)
        rospy.sleep(0.2)
        self.assertEqual(h.commands_since(t0), [], "a rejected goal published a command")
        state, result, _, _ = h.run(goal(PATH_A))
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "learning_server_goals", LearningServerGoals)
