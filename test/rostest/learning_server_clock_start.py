#!/usr/bin/env python3
"""A goal that reaches the learning server before its first /clock (use_sim_time) is planned
and sent only once the clock runs, stamped by it, and succeeds; without any /clock it is
refused naming /clock, nothing sent.

The failure this replays (rviz_screenshot.test at load 3-8): the server planned at t = 0 and
stamped the trajectory 0; the simulation started it at its own time (~5 s); at the server's
first /clock the monitor counted 5.6 s elapsed > duration + settle_time and stopped the arm
mid-motion with a "timeout". Here the test node is the robot: a wall-clock thread publishes
/joint_states and zero wrenches stamped on its simulated clock (SIM_START + wall time since
the start) and follows the commands with the project's TrajectoryFollower (started at
max(stamp, now), as sim_node's controller does); /clock is published only while `clock_on`.
All waits of this node are in wall time: its own rospy clock reads 0 until /clock runs.
"""

from __future__ import annotations

import threading
import time
import unittest

import actionlib
import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import WrenchStamped
from harness_learning.msg import ExecutePathAction
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from server_test_support import PATH_A, goal
from trajectory_msgs.msg import JointTrajectory

from harness_learning.execution.server_config import ServerConfig
from harness_learning.execution.trajectory_follower import TrajectoryFollower
from harness_learning.ros import convert
from harness_learning.ros.arm_channel import CLOCK_START_TIMEOUT

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])  # [rad] ideal_robot's start
SIM_START = 5.0  # [s] the robot's clock at the test's start (sim_node's was 4.79 in the run)
PERIOD = 0.004  # [s] wall period of the robot's streams (and of /clock while on)


class Robot:
    """The simulated robot of this test (see the module docstring)."""

    def __init__(self, config: ServerConfig) -> None:
        self.names = list(config.joint_names)
        self.follower = TrajectoryFollower(READY)
        self.wall0 = time.monotonic()
        self.clock_on = False
        self.first_clock: float | None = None  # [s] the first /clock published
        self.commands: list[tuple[float, JointTrajectory]] = []  # (robot time, command)
        self._lock = threading.Lock()
        self._joint_pub = rospy.Publisher("/joint_states", JointState, queue_size=10)
        self._wrench_pub = rospy.Publisher("/ft_sensor/wrench", WrenchStamped, queue_size=10)
        self._clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
        rospy.Subscriber(config.command_topic, JointTrajectory, self._on_command, queue_size=10)
        threading.Thread(target=self._loop, daemon=True).start()

    def now(self) -> float:
        """[s] the robot's simulated clock."""
        return SIM_START + time.monotonic() - self.wall0

    def _on_command(self, msg: JointTrajectory) -> None:
        now = self.now()
        times, joints = convert.joint_trajectory_to_arrays(msg, self.names)
        with self._lock:
            self.commands.append((now, msg))
        self.follower.command(msg.header.stamp.to_sec(), times, joints, now=now)

    def _loop(self) -> None:
        joints, wrench = JointState(name=self.names), WrenchStamped()
        wrench.header.frame_id = "ft_sensor"
        while not rospy.is_shutdown():
            now = self.now()
            stamp = rospy.Time.from_sec(now)
            joints.header.stamp = wrench.header.stamp = stamp
            joints.position = self.follower.position(now).tolist()
            try:
                self._wrench_pub.publish(wrench)
                self._joint_pub.publish(joints)
                if self.clock_on:
                    if self.first_clock is None:
                        self.first_clock = stamp.to_sec()  # as the server reads it [ns]
                    self._clock_pub.publish(Clock(clock=stamp))
            except rospy.ROSException:  # the node is shutting down
                return
            time.sleep(PERIOD)

    def commands_copy(self) -> list[tuple[float, JointTrajectory]]:
        with self._lock:
            return list(self.commands)


def wait_until(condition, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return condition()


class LearningServerClockStart(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("learning_server_clock_start")
        cls.config = ServerConfig.from_dict(rospy.get_param("/learning_server"))
        cls.robot = Robot(cls.config)
        cls.client = actionlib.SimpleActionClient("/learning_server/execute_path",
                                                  ExecutePathAction)
        if not cls.client.wait_for_server(rospy.Duration(60.0)):
            raise RuntimeError("/learning_server/execute_path did not come up within 60 s")
        if not wait_until(lambda: cls.robot._joint_pub.get_num_connections() > 0
                          and cls.robot._clock_pub.get_num_connections() > 0, 30.0):
            raise RuntimeError("the server did not subscribe /joint_states and /clock")

    def result(self, timeout: float):
        # The status and the result travel apart: wait for both.
        done = wait_until(lambda: self.client.get_state() not in (GoalStatus.PENDING,
                                                                  GoalStatus.ACTIVE)
                          and self.client.get_result() is not None, timeout)
        self.assertTrue(done, f"no result within {timeout} s (wall)")
        return self.client.get_state(), self.client.get_result()

    def test_1_without_a_clock_a_goal_is_refused_naming_clock_and_nothing_moves(self):
        robot = self.robot
        self.assertEqual(rospy.get_rostime().to_sec(), 0.0, "the test needs no /clock yet")
        self.client.send_goal(goal(PATH_A))
        state, result = self.result(CLOCK_START_TIMEOUT + 20.0)
        self.assertEqual(state, GoalStatus.ABORTED)
        self.assertIn("no /clock within", result.message)
        self.assertEqual(robot.commands_copy(), [])

    def test_2_a_goal_before_the_first_clock_waits_for_it_and_succeeds(self):
        robot = self.robot
        self.assertIsNone(robot.first_clock, "the test needs no /clock yet")
        self.client.send_goal(goal(PATH_A))
        time.sleep(1.0)  # the server had planned and sent at once at t = 0 (the failure)
        self.assertEqual(robot.commands_copy(), [], "nothing may be sent while the clock reads 0")
        robot.clock_on = True
        state, result = self.result(60.0)
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.message)
        commands = robot.commands_copy()
        self.assertEqual(len(commands), 1, "one trajectory, no hold")
        stamp = commands[0][1].header.stamp.to_sec()
        self.assertGreaterEqual(stamp, robot.first_clock)
        names = list(self.config.joint_names)
        _, joints = convert.joint_trajectory_to_arrays(commands[0][1], names)
        np.testing.assert_allclose(joints[0], READY, atol=1e-6)
        self.assertEqual(len(result.forces), self.config.n_r)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "learning_server_clock_start", LearningServerClockStart)
