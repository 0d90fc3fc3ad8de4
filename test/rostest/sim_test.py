#!/usr/bin/env python3
"""launch/sim.launch end to end: the streams sim_node publishes (simulation time), spc1's
initial path through /learning_server/execute_path, /sim_node/release, the camera node's mask
of the clips from config/camera.yaml, /sim_node/reset (also to a named state: the clock never
goes back), a path 3 cm beside clip1, and spc's whole cable path (spc1 + spc2 concatenated)
as one goal into both clips.

Pictures as the supervisor takes them: released, lifted 5 cm, at the task's picture position;
the static frame is the bundle at its start with the arm at the picture position."""

import threading
import unittest

import actionlib
import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import WrenchStamped
from harness_learning.msg import ExecutePathAction, ExecutePathGoal
from harness_learning.srv import GetMask
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, JointState
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from harness_learning.robot.config import DEFAULT_ROBOT_YAML
from harness_learning.ros import convert
from harness_learning.tasks import path as hl_path
from harness_learning.vision import clip_check

LIFT = 0.05  # [m] rise above the end before the picture move (the supervisor's default)
MOVE_SPEED = 0.2  # [m/s] of the picture moves
BESIDE = 0.03  # [m] the path moved this far across clip1's channel (along x)


class Stamps:
    """Header stamps [s] of one topic, kept in arrival order."""

    def __init__(self, topic: str, kind, clock: bool = False) -> None:
        self.lock = threading.Lock()
        self.stamps: list[float] = []
        self.latest = None
        self.clock = clock
        self.sub = rospy.Subscriber(topic, kind, self._on, queue_size=20000, tcp_nodelay=True)

    def _on(self, msg) -> None:
        t = (msg.clock if self.clock else msg.header.stamp).to_sec()
        with self.lock:
            self.stamps.append(t)
            self.latest = msg

    def between(self, t0: float, t1: float) -> np.ndarray:
        with self.lock:
            s = np.array(self.stamps)
        return s[(s >= t0) & (s <= t1)]


class SimLaunch(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("sim_test")
        cls.task = hl_path.load_task(DEFAULT_ROBOT_YAML.parent / "tasks" / "spc1.yaml")
        cls.camera = clip_check.load_camera_config()
        cls.clock = Stamps("/clock", Clock, clock=True)
        cls.joints = Stamps("/joint_states", JointState)
        cls.wrench = Stamps("/ft_sensor/wrench", WrenchStamped)
        cls.markers: list[MarkerArray] = []
        rospy.Subscriber("/sim/board_markers", MarkerArray, cls.markers.append, queue_size=10)
        cls.execute = actionlib.SimpleActionClient("/learning_server/execute_path",
                                                   ExecutePathAction)
        assert cls.execute.wait_for_server(rospy.Duration(120.0)), "learning server not up"
        for name in ("/sim_node/reset", "/sim_node/release", "/sim_node/save_state",
                     "/camera_node/get_mask"):
            rospy.wait_for_service(name, 60.0)
        cls.reset = rospy.ServiceProxy("/sim_node/reset", Trigger)
        cls.release = rospy.ServiceProxy("/sim_node/release", Trigger)
        cls.save_state = rospy.ServiceProxy("/sim_node/save_state", Trigger)
        cls.get_mask = rospy.ServiceProxy("/camera_node/get_mask", GetMask)
        rospy.wait_for_message("/contact_force", rospy.AnyMsg, 60.0)

    def trigger(self, proxy) -> None:
        response = proxy()
        self.assertTrue(response.success, f"{proxy.resolved_name}: {response.message}")

    def run_path(self, path: hl_path.Path):
        self.execute.send_goal(ExecutePathGoal(path=convert.tool_path_to_msg(path)))
        self.assertTrue(self.execute.wait_for_result(rospy.Duration(120.0)), "no result")
        result = self.execute.get_result()
        self.assertEqual(self.execute.get_state(), GoalStatus.SUCCEEDED, result.message)
        return result

    def move(self, positions, name: str) -> None:
        self.run_path(hl_path.Path(
            tuple(hl_path.Waypoint(tuple(map(float, p))) for p in positions), name=name,
            frame=self.task.frame, orientation=self.task.orientation, speed=MOVE_SPEED))

    def picture(self, from_position, new_static: bool = False) -> np.ndarray:
        """Releases, lifts above from_position, moves to the picture position; the mask."""
        self.trigger(self.release)
        lifted = np.asarray(from_position) + np.array([0.0, 0.0, LIFT])
        self.move([lifted, self.task.picture_position], "picture")
        response = self.get_mask(new_static=new_static)
        self.assertTrue(response.success, response.message)
        m = response.mask
        return np.frombuffer(m.data, np.uint8).reshape(m.height, m.step)[:, :m.width].copy()

    def inserted(self, mask: np.ndarray, clip: str) -> bool:
        return clip_check.insertion_detected(mask, self.camera.roi(clip),
                                             self.camera.opening_kernel,
                                             self.camera.min_blob_area).inserted

    def reset_and_cables(self, state: str = "") -> np.ndarray:
        """~reset (to `state` through ~reset_state, or the task's start); the cables' points
        [m] from the first /sim/board_markers stamped after it."""
        if state:
            rospy.set_param("/sim_node/reset_state", state)
        try:
            self.trigger(self.reset)
        finally:
            if state:
                rospy.delete_param("/sim_node/reset_state")
        after = rospy.get_time()
        deadline = rospy.get_time() + 5.0
        while rospy.get_time() < deadline:
            fresh = [m for m in self.markers if m.markers[0].header.stamp.to_sec() > after]
            if fresh:
                return np.array([[(p.x, p.y, p.z) for p in m.points] for m in fresh[0].markers])
            rospy.sleep(0.05)
        self.fail("no /sim/board_markers after the reset")

    def test_spc_whole_cable_path_as_one_goal_goes_into_both_clips(self):
        second = hl_path.load_task(DEFAULT_ROBOT_YAML.parent / "tasks" / "spc2.yaml")
        whole = hl_path.concatenate([self.task.initial_path, second.initial_path])
        self.reset_and_cables()
        result = self.run_path(whole)
        self.assertTrue(result.success, result.message)
        self.assertEqual(len(result.waypoint_times), len(whole))
        mask = self.picture(second.end)
        self.assertTrue(self.inserted(mask, "clip1"), "camera: spc not in clip1")
        self.assertTrue(self.inserted(mask, "clip2"), "camera: spc not in clip2")

    def test_streams_run_in_simulation_time(self):
        wall0, t0 = rospy.get_rostime(), rospy.get_time()
        info = rospy.wait_for_message("/wrist_camera/camera_info", CameraInfo, 60.0)
        self.assertGreater(info.width * info.height, 0)
        self.assertGreater(info.K[0], 0.0)
        self.assertEqual(info.header.frame_id, "wrist_camera")
        while rospy.get_time() < t0 + 1.5:
            rospy.sleep(0.05)
        t1 = rospy.get_time()
        self.assertGreater(t1, t0, f"/clock did not advance (wall {wall0})")
        window = (t0 + 0.2, t1 - 0.2)
        span = window[1] - window[0]
        joints = self.joints.between(*window)
        self.assertGreaterEqual(len(joints) / span, 100.0, "joint states below 100 Hz sim time")
        wrench = self.wrench.between(*window)
        self.assertAlmostEqual(float(np.median(np.diff(wrench))), 1e-3, delta=5e-5)
        self.assertGreaterEqual(len(wrench) / span, 900.0, "wrench below 1 kHz sim time")
        self.assertLessEqual(len(wrench) / span, 1100.0, "wrench above 1 kHz sim time")

    def test_spc1_inserts_into_clip1_only_reset_restores_and_a_path_beside_misses(self):
        task, end = self.task, np.asarray(self.task.end)
        start_cables = self.reset_and_cables()
        self.picture(task.start, new_static=True)  # the bundles at the start, arm away

        self.reset_and_cables()
        result = self.run_path(task.initial_path)
        self.assertTrue(result.success, result.message)
        self.assertLessEqual(max(result.forces), 40.0)
        mask = self.picture(end)
        self.assertTrue(self.inserted(mask, "clip1"), "camera: spc not in clip1")
        self.assertFalse(self.inserted(mask, "clip2"), "camera: a bundle in clip2 already")

        cables = self.reset_and_cables()
        error = np.linalg.norm(cables - start_cables, axis=2).max()
        self.assertLessEqual(error, 1e-3, f"reset left a cable point {error * 1e3:.2f} mm off")

        self.trigger(self.save_state)  # "saved": the start state, then back to it by name
        before = rospy.get_time()
        self.reset_and_cables(state="saved")
        self.assertGreaterEqual(rospy.get_time(), before)

        beside = task.initial_path.positions.copy()
        beside[1:, 0] -= BESIDE
        self.run_path(hl_path.Path(tuple(hl_path.Waypoint(tuple(map(float, p)))
                                         for p in beside), name="beside", frame=task.frame,
                                   orientation=task.orientation, speed=task.speed))
        mask = self.picture(beside[-1])
        self.assertFalse(self.inserted(mask, "clip1"), "camera: inserted from 3 cm beside")

        clock = np.array(self.clock.stamps)
        self.assertTrue(np.all(np.diff(clock) >= 0.0), "/clock went backwards")


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "sim", SimLaunch)
