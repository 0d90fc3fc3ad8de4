#!/usr/bin/env python3
"""Realignment in simulation (alignment_realign.test): sim_node, learning server and
alignment_node, driven through their ROS interfaces only.

calibrate → move the board by (+20 mm, −15 mm, 5°) with /sim_node/set_board_pose → spc1's
initial path as configured misses the moved bundle and clip (no insertion) → realign → the
realigned spc1 inserts the bundle; the realigned clip positions are within 1.5 mm of where the
board's motion put them; each cycle takes under 10 s of simulated time. Insertion is judged
geometrically from the sim's cable points (/sim/board_markers) inside the moved clip channel.
"""

import json
import math
import unittest
from pathlib import Path as FsPath

import actionlib
import numpy as np
import rospy
import rostest
from harness_learning.msg import ExecutePathAction, ExecutePathGoal
from harness_learning.srv import SetBoardPose
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from harness_learning.alignment.realignment import AlignmentRecord
from harness_learning.common.rotations import rotation_z
from harness_learning.ros import convert
from harness_learning.sim import load_board_config
from harness_learning.sim.model import board_centre, clip_top
from harness_learning.tasks import path as hl_path

SHIFT = (0.020, -0.015, math.radians(5.0))  # [m, m, rad] board motion
UP = np.array([0.0, 0.0, 1.0])
APPROACH = 0.06  # [m] above the grasp point before descending
FREE_SPEED = 0.15  # [m/s]


def board_motion(board, x, y, yaw):
    """4×4 world motion of World.set_board_pose(x, y, yaw): rotation about the board centre."""
    c = np.array([*board_centre(board), 0.0])
    motion = np.eye(4)
    motion[:3, :3] = rotation_z(yaw)
    motion[:3, 3] = c + np.array([x, y, 0.0]) - motion[:3, :3] @ c
    return motion


def cable_in_clip(points, clip, motion):
    """World.cable_in_clip for the moved clip: does the cable axis run through the channel?"""
    T = np.eye(4)
    T[:3, :3] = rotation_z(clip.yaw)
    T[:3, 3] = [*clip.position, 0.0]
    T = motion @ T
    fine = np.vstack([points[:-1] + s * (points[1:] - points[:-1]) for s in np.linspace(0, 1, 8)])
    local = (fine - T[:3, 3]) @ T[:3, :3]
    inside = ((np.abs(local[:, 0]) <= 0.5 * clip.length)
              & (np.abs(local[:, 1]) <= 0.5 * clip.channel_width)
              & (local[:, 2] >= clip.floor) & (local[:, 2] <= clip_top(clip)))
    return bool(np.any(inside))


class AlignmentRealignTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("alignment_realign_test")
        cls.board = load_board_config(rospy.get_param("~board"))
        cls.task = hl_path.load_task(rospy.get_param("~task_file"))
        cls.store = FsPath(rospy.get_param("~store_dir"))
        cls.execute = actionlib.SimpleActionClient("/learning_server/execute_path",
                                                   ExecutePathAction)
        assert cls.execute.wait_for_server(rospy.Duration(120.0)), "no learning server"
        names = ["/sim_node/reset", "/sim_node/grasp", "/sim_node/release",
                 "/alignment_node/calibrate", "/alignment_node/realign"]
        for name in [*names, "/sim_node/set_board_pose"]:
            rospy.wait_for_service(name, 120.0)
        cls.srv = {n.rsplit("/", 1)[1]: rospy.ServiceProxy(n, Trigger) for n in names}
        cls.set_board_pose = rospy.ServiceProxy("/sim_node/set_board_pose", SetBoardPose)

    def _call(self, name):
        reply = self.srv[name]()
        self.assertTrue(reply.success, f"{name}: {reply.message}")
        return reply.message

    def _fresh_world(self, shift):
        """spc1's start state (bundles at rest), released, then the board moved by shift
        (x, y [m], yaw [rad]): the reset is done on the unmoved board, where the state's grasp
        weld was made, and the released bundles then move with the board. (A reset to the named
        "initial" state would move sim time backwards.)"""
        for pose in ((0.0, 0.0, 0.0), None, shift):
            if pose is None:
                self._call("reset")
                self._call("release")
                continue
            reply = self.set_board_pose(*pose)
            self.assertTrue(reply.success, reply.message)
        self.motion = board_motion(self.board, *shift)
        rospy.sleep(0.3)

    def _move(self, positions, orientation, speed, name):
        waypoints = tuple(hl_path.Waypoint(tuple(float(v) for v in p)) for p in positions)
        path = hl_path.Path(waypoints, name=name, frame="panda_link0",
                            orientation=orientation, speed=speed)
        self.execute.send_goal(ExecutePathGoal(path=convert.tool_path_to_msg(path)))
        self.assertTrue(self.execute.wait_for_result(rospy.Duration(120.0)), f"{name} timed out")
        return self.execute.get_result()

    def _trial(self, task):
        """Grasp at the task's start, run its initial path, release and lift; inserted?

        A grasp with no bundle between the fingers (the start off the moved bundle) fails,
        saying so: then nothing is inserted."""
        start = np.asarray(task.start)
        above = start + APPROACH * UP
        result = self._move([above + 0.01 * UP, above, start], task.orientation,
                            FREE_SPEED, "approach")
        self.assertTrue(result.success, f"approach: {result.message}")
        grasp = self.srv["grasp"]()
        if not grasp.success:
            rospy.loginfo("trial %s: grasp failed (%s): not inserted", task.name, grasp.message)
            self.assertIn("bundle", grasp.message)
            return False
        rospy.sleep(0.1)
        path = task.initial_path
        self.execute.send_goal(ExecutePathGoal(path=convert.tool_path_to_msg(path)))
        self.assertTrue(self.execute.wait_for_result(rospy.Duration(120.0)))
        run = self.execute.get_result()
        self._call("release")
        end = np.asarray(task.end)
        self._move([end + 0.02 * UP, end + 0.05 * UP], task.orientation,
                   FREE_SPEED, "lift")
        rospy.sleep(0.3)
        markers = rospy.wait_for_message("/sim/board_markers", MarkerArray, timeout=60.0)
        cable = next(m for m in markers.markers if m.ns == "cables"
                     and m.id == list(self.board.cables).index(task.cable))
        points = np.array([[p.x, p.y, p.z] for p in cable.points])
        inserted = cable_in_clip(points, self.board.clips[task.clip], self.motion)
        rospy.loginfo("trial %s: path success %s (%s), inserted %s", task.name, run.success,
                      run.message, inserted)
        return inserted

    def test_realigned_path_inserts_where_the_configured_one_misses(self):
        self._fresh_world((0.0, 0.0, 0.0))
        calibration = json.loads(self._call("calibrate"))
        rospy.loginfo("calibrate: %s", calibration)
        self.assertLess(calibration["cycle_time"], 10.0)
        marker = np.array([*self.board.area.marker_position, 0.0])
        self.assertLess(np.linalg.norm(np.array(calibration["marker_position"]) - marker), 2e-3)

        self._fresh_world(SHIFT)
        self.assertFalse(self._trial(self.task), "the configured path inserted on a moved board")

        self._fresh_world(SHIFT)
        realigned = json.loads(self._call("realign"))
        rospy.loginfo("realign: %s", realigned)
        self.assertLess(realigned["cycle_time"], 10.0)
        shift = realigned["shift"]
        self.assertAlmostEqual(shift["yaw_deg"], 5.0, delta=0.2)

        record = AlignmentRecord.load(self.store / "alignment.yaml")
        clips = np.array([[*c.position, 0.0] for c in self.board.clips.values()])
        estimated = clips @ record.shift[:3, :3].T + record.shift[:3, 3]
        actual = clips @ self.motion[:3, :3].T + self.motion[:3, 3]
        residual = np.linalg.norm(estimated - actual, axis=1)
        rospy.loginfo("clip residuals after realignment: %s mm", np.round(residual * 1e3, 3))
        self.assertLessEqual(float(residual.max()), 1.5e-3)

        task = hl_path.load_task(realigned["tasks"][self.task.name])
        self._fresh_world(SHIFT)
        self.assertTrue(self._trial(task), "the realigned path did not insert")


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "alignment_realign", AlignmentRealignTest)
