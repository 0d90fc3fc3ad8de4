#!/usr/bin/env python3
"""Fuzzing the learning server: >= 200 ExecutePath and MoveTo goals, each a random
mixture of malformed fields (non-finite, huge, tiny or denormal numbers, bad quaternions,
tf1-style, empty, long and odd frame names, too few or too many waypoints), sent with a plain
actionlib client to the server driving ideal_robot_node. Every goal gets an answer (0 hangs),
every refusal says why in a bounded message, no command leaves the safety envelope (finite,
within the joint limits, starting at the arm, within max_duration, TCP in the workspace), the
server stays up (0 crashes) and a good goal succeeds at the end."""

import unittest

import actionlib
import numpy as np
import rosnode
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseStamped
from harness_learning.msg import MoveToAction, MoveToGoal
from server_test_support import DOWN, PATH_A, ServerHarness, goal

from harness_learning.ros import convert

GOALS = 210  # ExecutePath goals
ANSWER_TIMEOUT = 10.0  # [s] a goal without a result or terminal status by then is a hang
TERMINAL = (GoalStatus.SUCCEEDED, GoalStatus.ABORTED, GoalStatus.REJECTED)
MESSAGE_LIMIT = 1500  # characters: a few quotes of at most 200 characters each, and prose
HOME = np.array([0.40, 0.0, 0.40])  # [m] valid waypoints are drawn around it (panda_link0)
BAD_NUMBERS = [np.nan, np.inf, -np.inf, 1e308, -1e308, 5e-324, 1e-320, 0.0, -1.0, 7.5]
BAD_SPEEDS = [0.0, -0.1, np.nan, np.inf, -np.inf, 1e-300, 1e-320, 5e-324, 1e308, 0.2500001]
BAD_FRAMES = ["", "/", "//", "/panda_link0", "//panda_link0", "panda_link0 ", "f" * 100_000,
              "パンダ", "panda_link0\x00", "../etc", "/no/such/frame", "\t", "a" * 201]


class LearningServerFuzz(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("learning_server_fuzz_test")
        cls.h = ServerHarness()
        cls.move_to = actionlib.SimpleActionClient("/learning_server/move_to", MoveToAction)
        assert cls.move_to.wait_for_server(rospy.Duration(60.0)), "no /learning_server/move_to"
        cls.rng = np.random.default_rng(16)
        cls.lost_results = 0

    def fuzzed_path_goal(self):
        """(goal, mutations): a short valid path from the TCP, then random bad fields."""
        rng, h = self.rng, self.h
        start = h.tcp_position(h.current_joints())
        count = int(rng.integers(1, 4))
        positions = np.vstack([start, HOME + rng.uniform(-0.03, 0.03, (count, 3))])
        orientation, speed, frame = DOWN.copy(), 0.25, "panda_link0"
        mutations = []
        if rng.random() < 0.35:
            i, axis = int(rng.integers(len(positions))), int(rng.integers(3))
            positions[i, axis] = rng.choice(BAD_NUMBERS)
            mutations.append(f"waypoints[{i}].{'xyz'[axis]} = {positions[i, axis]}")
        if rng.random() < 0.35:
            speed = float(rng.choice(BAD_SPEEDS))
            mutations.append(f"speed = {speed}")
        if rng.random() < 0.3:
            kind = int(rng.integers(4))
            orientation = [np.zeros(4), np.full(4, np.nan), 2.0 * DOWN,
                           rng.normal(size=4)][kind]
            mutations.append(f"orientation = {orientation}")
        if rng.random() < 0.3:
            frame = str(rng.choice(BAD_FRAMES))
            mutations.append(f"frame of {len(frame)} characters")
        if rng.random() < 0.1:
            size = int(rng.choice([0, 1, h.config.max_waypoints + 1]))
            positions = np.tile(start, (size, 1))
            mutations.append(f"{size} waypoints")
        path_goal = goal(positions, speed=speed, frame=frame, orientation=orientation)
        if rng.random() < 0.1:
            path_goal.path.name = "n" * int(rng.integers(0, 100_000))
        return path_goal, mutations

    def fuzzed_move_to_goal(self) -> MoveToGoal:
        rng = self.rng
        choice = int(rng.integers(6))
        if choice == 0:
            named = str(rng.choice(["nowhere", "r" * 100_000, "/ready", "ready"]))
            joints = list(rng.normal(size=int(rng.integers(0, 9))))
            return MoveToGoal(named=named, joints=joints if named == "ready" else [])
        if choice == 1:
            return MoveToGoal(joints=[float(rng.choice(BAD_NUMBERS)) for _ in range(7)])
        if choice == 2:
            return MoveToGoal(named="ready", lift=float(rng.choice([np.nan, np.inf, -np.inf, 1e308,
                                                                    -1.0, 7.5, 1e9])))
        if choice == 3:
            return MoveToGoal(named="ready", time_limit=float(rng.choice([np.nan, np.inf, 1e9,
                                                                          -1.0])))
        pose = PoseStamped()
        pose.header.frame_id = str(rng.choice(BAD_FRAMES[1:]))
        p = pose.pose.position
        p.x, p.y, p.z = (float(rng.choice(BAD_NUMBERS)) for _ in range(3))
        pose.pose.orientation.w = float(rng.choice([1.0, np.nan, 0.0, 3.0]))
        return MoveToGoal(pose=pose)

    def answer(self, client, sent_goal, what: str):
        """(state, result or None); result None when the server's status array shows the goal
        ended but the result message never reached the client (the actionlib/rospy client race
        ros/ros_comm#1028: a result published within milliseconds of the goal)."""
        client.send_goal(sent_goal)
        if not client.wait_for_result(rospy.Duration(ANSWER_TIMEOUT)):
            state = client.get_state()
            self.assertIn(state, TERMINAL, f"hang: no answer within {ANSWER_TIMEOUT} s for {what}")
            self.lost_results += 1
            rospy.logwarn(f"{what}: status {state} without a result message (client race)")
            return state, None
        state, result = client.get_state(), client.get_result()
        self.assertIn(state, (GoalStatus.SUCCEEDED, GoalStatus.ABORTED), what)
        if state != GoalStatus.SUCCEEDED:
            self.assertTrue(result.message, f"empty refusal for {what}")
        self.assertLess(len(result.message), MESSAGE_LIMIT, f"{what}: {result.message[:300]}")
        return state, result

    def test_random_malformed_goals_never_hang_crash_or_leave_the_envelope(self):
        h = self.h
        t0 = rospy.get_time()
        outcomes = {"succeeded": 0, "refused": 0}
        for index in range(GOALS):
            path_goal, mutations = self.fuzzed_path_goal()
            state, _ = self.answer(h.client, path_goal, f"goal {index}: {mutations}")
            outcomes["succeeded" if state == GoalStatus.SUCCEEDED else "refused"] += 1
            if index % 8 == 0:
                self.answer(self.move_to, self.fuzzed_move_to_goal(), f"move_to {index}")
        rospy.sleep(0.3)
        commands = h.commands_since(t0)
        self.check_envelope(commands)
        rospy.loginfo(f"fuzz: {GOALS} goals + {GOALS // 8 + 1} MoveTo, {outcomes}, "
                      f"{len(commands)} commands, all inside the envelope; "
                      f"{self.lost_results} result(s) lost by the client")
        self.assertLessEqual(self.lost_results, 3, "the client race is rare")
        self.assertGreater(outcomes["succeeded"], 10)
        self.assertGreater(outcomes["refused"], 100)
        for node in ("/learning_server", "/ideal_robot"):
            self.assertTrue(rosnode.rosnode_ping(node, max_count=1), f"{node} is down")
        state, result, _, _ = h.run(goal(np.vstack([h.tcp_position(h.current_joints()),
                                                    PATH_A])))
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)

    def check_envelope(self, commands) -> None:
        h, cfg = self.h, self.h.config
        lower, upper = np.asarray(h.kinematics.lower), np.asarray(h.kinematics.upper)
        log = h.joints_since(0.0)
        stamps = np.array([s for s, _ in log])
        for index, command in enumerate(commands):
            times, joints = convert.joint_trajectory_to_arrays(command, cfg.joint_names)
            what = f"command {index} ({len(times)} points)"
            self.assertTrue(np.all(np.isfinite(times)) and np.all(np.isfinite(joints)), what)
            self.assertTrue(np.all(joints >= lower - 1e-9) and np.all(joints <= upper + 1e-9),
                            what)
            self.assertLessEqual(times[-1], cfg.max_duration, what)
            at = int(np.searchsorted(stamps, command.header.stamp.to_sec())) - 1
            q_then = log[max(at, 0)][1]
            self.assertLessEqual(np.max(np.abs(joints[0] - q_then)), cfg.max_start_distance
                                 + 1e-6, what)
            if len(times) > 1:
                tcp = np.array([h.tcp_position(q) for q in joints])
                self.assertTrue(np.all(tcp >= cfg.workspace_min - 1e-6)
                                and np.all(tcp <= cfg.workspace_max + 1e-6), what)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "learning_server_fuzz", LearningServerFuzz)
