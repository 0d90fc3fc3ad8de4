#!/usr/bin/env python3
"""The harness supervisor's robot start states (sim false) against the simulated stack.

The robot branch of :class:`~harness_learning.ros.harness_supervisor.HarnessSupervisor`
(robot cells; grasp and release are sim_node's services, as a robot's gripper adapter's), run
in this test's process on sim.launch (sim_node starts in spc1's start state: nothing routed,
the fingers closed on spc, i.e. the harness start). A new harness: spc1 starts without a move;
spc2's start is spc1's learned path executed; tpc1's start is spc2's learned path executed, then
release and grasp of tpc at tpc1's start (where it lies when spc moved it: ~cables_topic is
sim_node's cable markers; sim_node's grasp then closes on tpc). A resume (the
board not known): nothing moves (no ExecutePath or MoveTo goal) until ~start_ready is called,
which is refused while nothing waits for it. Then rviz with rviz/harness.rviz under Xvfb (as
rviz_screenshot_test) shows the supervisor's /harness/harness_paths: spc1's learned path green.
"""

import os
import subprocess
import sys
import tempfile
import threading
import time
import unittest
from pathlib import Path as FsPath

import cv2
import rospkg
import rospy
import rostest
from rospy import AnyMsg
from std_srvs.srv import Trigger

from harness_learning.harness import directory as harness_dir
from harness_learning.harness import start as harness_start
from harness_learning.ros import path_markers
from harness_learning.ros.harness_supervisor import HarnessSupervisor
from harness_learning.ros.supervisor_params import SupervisorParams

PACKAGE = FsPath(rospkg.RosPack().get_path("harness_learning"))
GOAL_TOPICS = ("/learning_server/execute_path/goal", "/learning_server/move_to/goal")
sys.path.insert(0, str(FsPath(__file__).resolve().parent))
import rviz_screenshot_test as shots  # noqa: E402 (beside this file, not a package module)

GREEN = shots.rgb(path_markers.GREEN)
MIN_GREEN = 20  # [px] of the learned path in the 3D view


class HarnessRobotStartTest(unittest.TestCase):
    node: HarnessSupervisor

    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("harness_robot_start_test")
        base = SupervisorParams(task_file="-", run_dir=str(rospy.get_param("~run_dir")),
                                learner_config=str(PACKAGE / "config" / "learner.yaml"),
                                camera_config=str(PACKAGE / "config" / "camera.yaml"),
                                sim=False, grasp_service="/sim_node/grasp",
                                release_service="/sim_node/release", report=False)
        cls.node = HarnessSupervisor(str(PACKAGE / "config" / "harness.yaml"), base.run_dir,
                                     base, resume=False)
        cls.node.connect()

    def test_moves_from_the_learned_paths_and_the_operator_confirmation(self):
        node = self.node
        goals: list[str] = []
        for topic in GOAL_TOPICS:
            rospy.Subscriber(topic, AnyMsg, lambda _m, t=topic: goals.append(t))
        subs = {s.name: s for s in node.plan.sub_paths}
        ready = rospy.ServiceProxy(rospy.resolve_name("~start_ready"), Trigger)
        ready.wait_for_service(30.0)
        refused = ready()
        self.assertFalse(refused.success)
        self.assertIn("nothing to confirm", refused.message)

        time.sleep(1.0)  # the goal subscribers connected
        node.robot_start(subs["spc1"])  # the harness start: no move
        self.assertEqual(goals, [])
        self.assertEqual(node.world, harness_start.at_start("spc1"))

        node.robot_start(subs["spc2"])  # spc1's learned path
        self.assertEqual(node.world, harness_start.at_start("spc2"))
        self.assertEqual(goals, [GOAL_TOPICS[0]])

        node.robot_start(subs["tpc1"])  # spc2's learned path, release, tpc grasped at its start
        self.assertEqual(node.world, harness_start.at_start("tpc1"))
        self.assertEqual(goals[1], GOAL_TOPICS[0])
        self.assertIn(GOAL_TOPICS[1], goals[2:])  # MoveTo above tpc1's start
        held = rospy.ServiceProxy("/sim_node/grasp", Trigger)()
        self.assertTrue(held.success, held.message)
        self.assertIn("tpc", held.message)

        # A resume: the board is not known; nothing moves before the operator confirms.
        node.world = None
        moved_before = len(goals)
        errors: list[BaseException] = []

        def start() -> None:
            try:
                node.robot_start(subs["tpc2"])
            except BaseException as error:  # reported by the test thread
                errors.append(error)

        waiting = threading.Thread(target=start, daemon=True)
        waiting.start()
        time.sleep(5.0)
        self.assertTrue(waiting.is_alive(), f"did not wait for the operator: {errors}")
        self.assertEqual(len(goals), moved_before, "moved before the operator confirmed")
        confirmed = ready()
        self.assertTrue(confirmed.success, confirmed.message)
        self.assertIn("sub-path tpc2", confirmed.message)
        waiting.join(30.0)
        self.assertFalse(waiting.is_alive())
        self.assertEqual(errors, [])
        self.assertEqual(len(goals), moved_before, "a confirmed start state needs no move")
        self.assertEqual(node.world, harness_start.at_start("tpc2"))

    def test_rviz_shows_the_harness_paths(self):
        self.node.state = harness_dir.HarnessState({"spc1": {"reasons": {}, "trials": 0,
                                                         "time": 0.0}})
        self.node.publish_paths()  # spc1 learned (its initial path here), none dimmed
        read, write = os.pipe()
        procs = [subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0",
                                   f"{shots.WIDTH}x{shots.HEIGHT}x24", "-nolisten", "tcp"],
                                  pass_fds=(write,), stderr=subprocess.DEVNULL)]
        os.close(write)
        with os.fdopen(read) as f:
            display = f":{f.readline().strip()}"
        env = dict(os.environ, DISPLAY=display)
        log = tempfile.TemporaryFile()
        shot = FsPath(tempfile.mkdtemp()) / "harness_rviz.png"
        try:
            procs.append(subprocess.Popen(["rviz", "-d", str(PACKAGE / "rviz" / "harness.rviz")],
                                          env=env, stdout=log, stderr=subprocess.STDOUT))
            green, deadline = 0, time.monotonic() + 180.0
            while green < MIN_GREEN and time.monotonic() < deadline:
                self.assertIsNone(procs[1].poll(), "rviz exited")
                time.sleep(5.0)
                subprocess.run(["import", "-display", display, "-window", "root", str(shot)],
                               check=True, timeout=60, env=env)
                image = cv2.cvtColor(cv2.imread(str(shot)), cv2.COLOR_BGR2RGB)
                green = shots.matching_pixels(image[shots.VIEW], GREEN)
            log.seek(0)
            self.assertGreaterEqual(green, MIN_GREEN, f"the learned path's green in {shot}: "
                                    f"{green} px\n{log.read().decode(errors='replace')[-2000:]}")
        finally:
            for proc in reversed(procs):
                proc.terminate()
                try:
                    proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    proc.kill()


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "harness_robot_start", HarnessRobotStartTest)
