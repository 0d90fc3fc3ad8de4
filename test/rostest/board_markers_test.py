#!/usr/bin/env python3
"""board_markers: statics in panda_link0 without a board frame, in `board` once it exists;
a realigned board frame moves the clips where the shifted board puts them."""

import math
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from visualization_msgs.msg import MarkerArray

from harness_learning.board.layout import load_board
from harness_learning.board.scene import clip_box
from harness_learning.ros.board_markers import nominal_marker_pose
from harness_learning.ros.convert import matrix_to_transform


def pose_of(m) -> np.ndarray:
    q, p = m.pose.orientation, m.pose.position
    x, y, z, w = q.x, q.y, q.z, q.w
    t = np.eye(4)
    t[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    t[:3, 3] = [p.x, p.y, p.z]
    return t


class BoardMarkersTest(unittest.TestCase):
    def setUp(self) -> None:
        rospy.init_node("board_markers_test")
        self.board = load_board()
        self.latest: MarkerArray | None = None
        rospy.Subscriber("/harness/board", MarkerArray, self._on_board, queue_size=10)

    def _on_board(self, msg: MarkerArray) -> None:
        self.latest = msg

    def wait_for_frame(self, frame: str, timeout: float = 60.0) -> MarkerArray:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.latest
            if msg and msg.markers and msg.markers[0].header.frame_id == frame:
                return msg
            time.sleep(0.05)
        got = self.latest.markers[0].header.frame_id if self.latest else "nothing"
        self.fail(f"/harness/board not in frame {frame} within {timeout} s (got {got})")

    def test_statics_follow_the_board_frame(self) -> None:
        msg = self.wait_for_frame("panda_link0")
        clips = [m for m in msg.markers if m.ns == "clips"]
        for m, clip in zip(clips, self.board.clips.values(), strict=True):
            np.testing.assert_allclose(pose_of(m), clip_box(clip).pose(), atol=1e-9)
        # alignment_node's broadcast after a realign: the board 2 cm along x, 1 cm along -y,
        # turned 3 degrees about the marker.
        shift = np.eye(4)
        c, s = math.cos(math.radians(3.0)), math.sin(math.radians(3.0))
        shift[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
        shift[:3, 3] = [0.02, -0.01, 0.0]
        T_link0_marker = nominal_marker_pose(self.board.area) @ shift
        broadcaster = tf2_ros.StaticTransformBroadcaster()
        broadcaster.sendTransform(matrix_to_transform(T_link0_marker, "panda_link0", "board",
                                                      rospy.Time.now()))
        msg = self.wait_for_frame("board")
        moved = T_link0_marker @ np.linalg.inv(nominal_marker_pose(self.board.area))
        clips = [m for m in msg.markers if m.ns == "clips"]
        self.assertEqual(len(clips), len(self.board.clips))
        for m, clip in zip(clips, self.board.clips.values(), strict=True):
            self.assertTrue(m.frame_locked)
            np.testing.assert_allclose(T_link0_marker @ pose_of(m), moved @ clip_box(clip).pose(),
                                       atol=1e-9)
        plate = next(m for m in msg.markers if m.ns == "board")
        centre = (T_link0_marker @ pose_of(plate))[:3, 3]
        a = self.board.area
        nominal_centre = np.array([(a.x_min + a.x_max) / 2, (a.y_min + a.y_max) / 2, -0.005])
        self.assertGreater(np.linalg.norm(centre - nominal_centre), 0.01)  # it did move


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "board_markers_test", BoardMarkersTest)
