#!/usr/bin/env python3
"""Calibrate in the simulation with the fingers closed on a bundle (sim_node's start state)."""

import json
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger, TriggerResponse

from harness_learning.board.layout import load_board


class AlignmentCalibrateSimTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("alignment_calibrate_sim")
        cls.jammed = rospy.Service("/jammed_gripper/release", Trigger,
                                   lambda _: TriggerResponse(False, "gripper jammed"))
        cls.srv = {}
        for name in ("/sim_node/reset", "/alignment_node/calibrate",
                     "/alignment_no_release/calibrate", "/alignment_bad_release/calibrate",
                     "/alignment_no_clock/calibrate"):
            rospy.wait_for_service(name, 180.0)
            cls.srv[name] = rospy.ServiceProxy(name, Trigger)

    def calibrate(self, node: str) -> tuple[bool, dict]:
        self.assertTrue(self.srv["/sim_node/reset"]().success)  # fingers closed on the bundle
        reply = self.srv[f"/{node}/calibrate"]()
        return reply.success, json.loads(reply.message)

    def test_1_without_a_release_service_the_failure_names_the_bundle(self) -> None:
        ok, reply = self.calibrate("alignment_no_release")
        self.assertFalse(ok, reply)
        self.assertIn("force", reply["error"])
        self.assertIn("the fingers may still hold a cable bundle", reply["error"])
        self.assertIn("release the bundle", reply["error"])

    def test_2_calibrate_opens_the_fingers_first(self) -> None:
        ok, reply = self.calibrate("alignment_node")
        self.assertTrue(ok, reply)
        marker = np.array([*load_board().area.marker_position, 0.0])
        self.assertLess(np.linalg.norm(np.array(reply["marker_position"]) - marker), 3e-3)

    def test_3_a_failing_release_refuses_saying_to_release_the_bundle(self) -> None:
        ok, reply = self.calibrate("alignment_bad_release")
        self.assertFalse(ok, reply)
        self.assertEqual(reply["error"], "could not open the fingers through "
                         "/jammed_gripper/release: gripper jammed; release the bundle before "
                         "calibrating")

    def test_4_without_a_running_clock_the_cycle_is_refused_naming_clock(self) -> None:
        """alignment_no_clock's rospy clock reads 0 (use_sim_time, no /clock): its cycle must
        not take 0 as an instant (the old code moved the arm, counting any joint state as
        fresh, then hung in the settle sleep): it waits 10 s (wall) for /clock, refuses, and
        sends no move (the arm stays where it is)."""
        before = rospy.wait_for_message("/joint_states", JointState, 10.0)
        reply: list = []
        begin = time.monotonic()
        call = threading.Thread(
            target=lambda: reply.append(self.srv["/alignment_no_clock/calibrate"]()), daemon=True)
        call.start()
        call.join(40.0)  # wall [s]: the old code never answered
        wall = time.monotonic() - begin
        self.assertTrue(reply, "alignment_no_clock did not answer within 40 s (wall)")
        self.assertFalse(reply[0].success, reply[0].message)
        error = json.loads(reply[0].message)["error"]
        self.assertIn("no /clock within 10 s (wall)", error)
        self.assertIn("alignment_node", error)
        self.assertGreaterEqual(wall, 10.0)
        after = rospy.wait_for_message("/joint_states", JointState, 10.0)
        arm = [f"panda_joint{i}" for i in range(1, 8)]
        q0, q1 = (np.array([dict(zip(m.name, m.position, strict=True))[j] for j in arm])
                  for m in (before, after))
        moved = float(np.max(np.abs(q1 - q0)))
        self.assertLess(moved, 1e-3, f"the arm moved {moved:.4f} rad")


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "alignment_calibrate_sim", AlignmentCalibrateSimTest)
