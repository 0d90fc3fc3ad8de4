#!/usr/bin/env python3
"""camera_node, the real node, fed by an image publisher in this test.

The publisher repeats one frame at RATE; the test switches the frame (background, scene
with cables, a smaller frame) or stops it, and calls /camera_node/get_mask.
"""

import threading
import time
import unittest

import cv2
import numpy as np
import rospy
import rostest
from cv_bridge import CvBridge
from harness_learning.srv import GetMask
from sensor_msgs.msg import Image

from harness_learning.vision.clip_check import binarize

RATE = 20.0  # [Hz] of the test camera
TIMEOUT = 1.0  # [s] the node's timeout parameter in camera_node.test
HEIGHT, WIDTH = 480, 640  # [px]


def background() -> np.ndarray:
    rng = np.random.default_rng(0)
    cells = rng.integers(10, 246, (HEIGHT // 16, WIDTH // 16, 3), dtype=np.uint8)
    return np.repeat(np.repeat(cells, 16, axis=0), 16, axis=1)


def with_cable(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The image with a thick cable drawn on it, and the cable's pixels (0/255)."""
    points = np.array([(40, 60), (300, 200), (420, 120), (600, 420)], np.int32)
    scene, truth = image.copy(), np.zeros(image.shape[:2], np.uint8)
    cv2.polylines(scene, [points], False, (30, 170, 240), 22)
    cv2.polylines(truth, [points], False, 255, 22)
    return scene, truth


class Camera:
    """Publishes ``frame`` (BGR) on /top_camera/image_raw at RATE; None publishes nothing."""

    def __init__(self) -> None:
        self.bridge = CvBridge()
        self.lock = threading.Lock()
        self.frame: np.ndarray | None = None
        self.pub = rospy.Publisher("/top_camera/image_raw", Image, queue_size=1)
        self.timer = rospy.Timer(rospy.Duration(1.0 / RATE), self._tick)

    def show(self, frame: np.ndarray | None) -> None:
        with self.lock:
            self.frame = frame
        time.sleep(2.5 / RATE)  # let frames in flight before the switch arrive first

    def _tick(self, _event) -> None:
        with self.lock:
            frame = self.frame
        if frame is not None:
            msg = self.bridge.cv2_to_imgmsg(frame, encoding="bgr8")
            msg.header.stamp = rospy.Time.now()
            msg.header.frame_id = "top_camera"
            self.pub.publish(msg)


class CameraNodeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("camera_node_test")
        cls.bridge = CvBridge()
        cls.background = background()
        cls.scene, cls.truth = with_cable(cls.background)
        cls.masks: list[np.ndarray] = []
        cls.mask_sub = rospy.Subscriber("/camera_node/mask", Image, cls._on_mask, queue_size=5)
        cls.camera = Camera()
        cls.camera.show(cls.background)  # the only frame the node can take as its first
        rospy.wait_for_service("/camera_node/get_mask", timeout=30.0)
        cls.get_mask = rospy.ServiceProxy("/camera_node/get_mask", GetMask)
        cls.first = cls.get_mask(new_static=False)

    @classmethod
    def _on_mask(cls, msg: Image) -> None:
        cls.masks.append(cls.bridge.imgmsg_to_cv2(msg, desired_encoding="mono8"))

    def mask_of(self, response) -> np.ndarray:
        self.assertTrue(response.success, response.message)
        self.assertEqual(response.mask.encoding, "mono8")
        return self.bridge.imgmsg_to_cv2(response.mask, desired_encoding="mono8")

    def retake_background(self) -> None:
        self.camera.show(self.background)
        self.assertEqual(np.count_nonzero(self.mask_of(self.get_mask(new_static=True))), 0)

    def test_first_image_is_taken_as_the_static_frame(self) -> None:
        self.assertEqual(np.count_nonzero(self.mask_of(self.first)), 0)

    def test_mask_shows_the_cable_and_is_published(self) -> None:
        self.retake_background()
        self.camera.show(self.scene)
        mask = self.mask_of(self.get_mask(new_static=False))
        np.testing.assert_array_equal(mask, binarize(self.background, self.scene))
        both, either = (mask > 0) & (self.truth > 0), (mask > 0) | (self.truth > 0)
        self.assertGreaterEqual(both.sum() / either.sum(), 0.9)
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and not any(
                np.array_equal(m, mask) for m in list(self.masks)):
            time.sleep(0.05)
        self.assertTrue(any(np.array_equal(m, mask) for m in list(self.masks)),
                        "mask not published on /camera_node/mask")

    def test_new_static_retakes_the_background(self) -> None:
        self.retake_background()
        self.camera.show(self.scene)
        self.assertEqual(np.count_nonzero(self.mask_of(self.get_mask(new_static=True))), 0)
        self.camera.show(self.background)  # the cable removed: the difference is the cable
        mask = self.mask_of(self.get_mask(new_static=False))
        np.testing.assert_array_equal(mask, binarize(self.scene, self.background))
        self.assertGreater(np.count_nonzero(mask), 0.9 * np.count_nonzero(self.truth))
        self.retake_background()

    def test_stopped_camera_fails_within_the_timeout_with_a_clear_message(self) -> None:
        self.retake_background()
        self.camera.show(None)
        for new_static in (False, True):
            start = time.monotonic()
            response = self.get_mask(new_static=new_static)
            elapsed = time.monotonic() - start
            self.assertFalse(response.success)
            self.assertIn("no", response.message)
            self.assertIn("/top_camera/image_raw", response.message)
            self.assertIn(f"{TIMEOUT:g} s", response.message)
            self.assertGreaterEqual(elapsed, TIMEOUT - 0.05)
            self.assertLess(elapsed, TIMEOUT + 1.0)
        self.camera.show(self.background)
        self.retake_background()

    def test_frame_of_another_size_fails_and_the_next_good_frame_works(self) -> None:
        self.retake_background()
        self.camera.show(cv2.resize(self.scene, (320, 240)))
        response = self.get_mask(new_static=False)
        self.assertFalse(response.success)
        self.assertIn("320x240", response.message)
        self.assertIn("640x480", response.message)
        self.camera.show(self.scene)
        mask = self.mask_of(self.get_mask(new_static=False))
        np.testing.assert_array_equal(mask, binarize(self.background, self.scene))

    def test_mask_comes_from_a_frame_after_the_request(self) -> None:
        self.retake_background()
        self.camera.show(self.scene)
        with self.camera.lock:  # the scene was the latest frame; hold the next one back
            self.camera.frame = None
        time.sleep(2.5 / RATE)
        self.assertFalse(self.get_mask(new_static=False).success)  # stale scene not reused
        self.camera.show(self.background)
        self.assertEqual(np.count_nonzero(self.mask_of(self.get_mask(new_static=False))), 0)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "camera_node", CameraNodeTest)
