#!/usr/bin/env python3
"""MoveTo in the MuJoCo simulation: execute spc1 from its start, release, move_to the picture
pose (lifting out of the clip first), back to ready, then to the approach pose above spc1's
start. Every joint state of the transits (1 kHz of simulated time) keeps the planner margin
from the board scene, and at the picture pose no part of the arm's capsules projects into any
clip region of the top camera image (World.clip_region_px)."""

import threading
import unittest

import actionlib
import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from harness_learning.msg import ExecutePathAction, ExecutePathGoal, MoveToAction, MoveToGoal
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from harness_learning.board import scene
from harness_learning.robot.config import DEFAULT_ROBOT_YAML
from harness_learning.robot.transit import TransitConfig
from harness_learning.ros import convert
from harness_learning.sim import World
from harness_learning.tasks.path import load_task

LIFT = 0.06  # [m] out of the clip before the picture transit
APPROACH = 0.05  # [m] above the start of spc1


class MoveToSim(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("move_to_sim_test")
        cls.transit = TransitConfig.from_dict(rospy.get_param("/learning_server"))
        cls.names = rospy.get_param("/learning_server/robot/joint_names")
        cls.model = scene.collision_model(rospy.get_param("/robot_description"),
                                          scene.load_scene())
        cls.task = load_task(DEFAULT_ROBOT_YAML.parent / "tasks" / "spc1.yaml")
        cls.lock = threading.Lock()
        cls.states: list[tuple[float, np.ndarray]] = []
        rospy.Subscriber("/joint_states", JointState, cls._on_joints, queue_size=2000)
        cls.move_to = actionlib.SimpleActionClient("/learning_server/move_to", MoveToAction)
        cls.execute = actionlib.SimpleActionClient("/learning_server/execute_path",
                                                   ExecutePathAction)
        for client in (cls.move_to, cls.execute):
            assert client.wait_for_server(rospy.Duration(120.0)), "learning server not up"
        rospy.wait_for_service("/sim_node/release", 60.0)
        cls.release = rospy.ServiceProxy("/sim_node/release", Trigger)
        deadline = rospy.get_time() + 60.0
        while rospy.get_time() < deadline and len(cls.states) < 100:
            rospy.sleep(0.01)  # the server's joint states are fresh by then too

    @classmethod
    def _on_joints(cls, msg: JointState) -> None:
        q = convert.joint_positions(msg, cls.names)
        with cls.lock:
            cls.states.append((msg.header.stamp.to_sec(), q))

    def states_between(self, t0: float, t1: float) -> list[tuple[float, np.ndarray]]:
        with self.lock:
            return [(t, q) for t, q in self.states if t0 <= t <= t1]

    def run_goal(self, client, goal, timeout: float = 120.0):
        t0 = rospy.get_time()
        client.send_goal(goal)
        self.assertTrue(client.wait_for_result(rospy.Duration(timeout)), "no result")
        result = client.get_result()
        self.assertEqual(client.get_state(), GoalStatus.SUCCEEDED, result.message)
        rospy.sleep(0.05)
        return result, t0, rospy.get_time()

    def check_transit(self, t0: float, t1: float, skip_lift_from: np.ndarray | None = None):
        """Every joint state in [t0, t1] keeps the margin (the lift above skip_lift_from, a TCP
        position, is exempt: it starts inside the clip); returns the checked count."""
        states = self.states_between(t0, t1)
        rate = len(states) / max(t1 - t0, 1e-9)
        self.assertGreater(rate, 900.0, "joint states must come at 1 kHz of simulated time")
        checked = 0
        for t, q in states:
            if skip_lift_from is not None:
                p = self.tcp(q)
                if (np.linalg.norm(p[:2] - skip_lift_from[:2]) < 0.003
                        and p[2] <= skip_lift_from[2] + LIFT + 0.001):
                    continue
            clearance, link, obj = self.model.nearest(q)
            self.assertGreaterEqual(clearance, self.transit.margin,
                                    f"t = {t:.3f} s: {link} {clearance * 1e3:.2f} mm from {obj}")
            checked += 1
        return checked

    def tcp(self, q: np.ndarray) -> np.ndarray:
        from harness_learning.robot.description import panda_kinematics

        if not hasattr(self, "_kin"):
            self._kin = panda_kinematics()
        return np.asarray(self._kin.forward(q))[:3, 3]

    def test_transits_keep_the_margin_and_the_picture_shows_no_arm_over_a_clip(self):
        path = self.task.initial_path
        self.run_goal(self.execute, ExecutePathGoal(path=convert.tool_path_to_msg(path)))
        self.assertTrue(self.release().success)
        end = np.asarray(self.task.end)
        _, t0, t1 = self.run_goal(self.move_to, MoveToGoal(named="picture", lift=LIFT))
        self.assertGreater(self.check_transit(t0, t1, skip_lift_from=end), 500)

        q_picture = self.states_between(t1 - 0.05, t1)[-1][1]
        world = World.from_files(scene.default_board_yaml())
        regions = {clip: dict(zip(("x", "y", "width", "height"), world.clip_region_px(clip),
                                  strict=True)) for clip in world.board.clips}
        ring = np.array([[np.cos(a), np.sin(a), 0.0] for a in np.linspace(0, 2 * np.pi, 12)])
        for capsule in self.model.capsules_at(q_picture):
            axis = np.linspace(capsule.a, capsule.b, 20)
            points = (axis[:, None, :] + capsule.radius * ring[None]).reshape(-1, 3)
            up = np.array([0.0, 0.0, capsule.radius])
            points = np.vstack([points, axis + up, axis - up])
            uv = world.project("top", points)
            for clip, r in regions.items():
                inside = ((uv[:, 0] >= r["x"]) & (uv[:, 0] <= r["x"] + r["width"])
                          & (uv[:, 1] >= r["y"]) & (uv[:, 1] <= r["y"] + r["height"]))
                self.assertFalse(inside.any(), f"{capsule.link} over {clip} in the picture")
        world.close()

        _, t0, t1 = self.run_goal(self.move_to, MoveToGoal(named="ready"))
        self.assertGreater(self.check_transit(t0, t1), 500)
        goal = MoveToGoal()
        goal.pose.header.frame_id = "panda_link0"
        start = np.asarray(self.task.start) + np.array([0.0, 0.0, APPROACH])
        goal.pose.pose.position.x, goal.pose.pose.position.y, goal.pose.pose.position.z = start
        (goal.pose.pose.orientation.x, goal.pose.pose.orientation.y,
         goal.pose.pose.orientation.z, goal.pose.pose.orientation.w) = self.task.orientation
        _, t0, t1 = self.run_goal(self.move_to, goal)
        self.assertGreater(self.check_transit(t0, t1), 500)
        np.testing.assert_allclose(self.tcp(self.states_between(t1 - 0.05, t1)[-1][1]), start,
                                   atol=2e-3)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "move_to_sim", MoveToSim)
