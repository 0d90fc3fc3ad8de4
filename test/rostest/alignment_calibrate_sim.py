#!/usr/bin/env python3
"""Calibrate in the simulation with the fingers closed on a bundle (sim_node's start state)."""

import json
import unittest

import numpy as np
import rospy
import rostest
from std_srvs.srv import Trigger, TriggerResponse

from harness_learning.board import load_board


class AlignmentCalibrateSimTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("alignment_calibrate_sim")
        cls.jammed = rospy.Service("/jammed_gripper/release", Trigger,
                                   lambda _: TriggerResponse(False, "gripper jammed"))
        cls.srv = {}
        for name in ("/sim_node/reset", "/alignment_node/calibrate",
                     "/alignment_no_release/calibrate", "/alignment_bad_release/calibrate"):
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


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "alignment_calibrate_sim", AlignmentCalibrateSimTest)
