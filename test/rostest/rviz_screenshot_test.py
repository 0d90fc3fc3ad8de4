#!/usr/bin/env python3
"""rviz (rviz/learn.rviz) under Xvfb: the screenshot is not blank and shows the board's, the
cables' and the learned paths' colours in the 3D view.

The test starts its own Xvfb (a free display), then rviz on it, and takes screenshots with
ImageMagick's `import` until the colours appear (or the time runs out). The last screenshot
is kept as $ROS_HOME/rviz_screenshot.png.
"""

import os
import subprocess
import tempfile
import time
import unittest
from pathlib import Path

import cv2
import numpy as np
import rospy
import rostest
from visualization_msgs.msg import MarkerArray

from harness_learning.ros import board_markers, path_markers

PACKAGE = Path(__file__).resolve().parents[2]
WIDTH, HEIGHT = 1400, 900  # rviz/learn.rviz's window, on a screen of that size
# The 3D view: right of the left dock (displays, camera images), below the tool bar.
VIEW = (slice(int(0.10 * HEIGHT), int(0.94 * HEIGHT)), slice(int(0.30 * WIDTH), WIDTH - 30))
TPC_BLUE = (0.10, 0.25, 0.80)  # config/board.yaml cables.tpc.rgb
MIN_PIXELS = {"board": 20000, "clips": 100, "tpc cable": 100, "best path": 20}


def rgb(c) -> tuple[float, float, float]:
    return (c.r, c.g, c.b) if hasattr(c, "r") else tuple(c)


COLOURS = {"board": rgb(board_markers.BOARD_COLOUR), "clips": rgb(board_markers.CLIP_COLOUR),
           "tpc cable": TPC_BLUE, "best path": rgb(path_markers.GREEN)}


def matching_pixels(image: np.ndarray, colour: tuple[float, float, float]) -> int:
    """Pixels of `image` (H, W, 3 RGB uint8) of `colour` (RGB 0..1) under any shading: the same
    direction in RGB space (within ~4.5 degrees), 35 %..125 % of its brightness."""
    p = image.reshape(-1, 3).astype(float) / 255.0
    c = np.asarray(colour, dtype=float)
    norm_p = np.linalg.norm(p, axis=1)
    cos = (p @ c) / np.maximum(norm_p * np.linalg.norm(c), 1e-9)
    ratio = norm_p / np.linalg.norm(c)
    return int(np.count_nonzero((cos > 0.997) & (ratio > 0.35) & (ratio < 1.25)))


class RvizScreenshotTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("rviz_screenshot_test")
        cls.procs: list[subprocess.Popen] = []
        read, write = os.pipe()
        cls.procs.append(subprocess.Popen(
            ["Xvfb", "-displayfd", str(write), "-screen", "0", f"{WIDTH}x{HEIGHT}x24",
             "-nolisten", "tcp"], pass_fds=(write,), stderr=subprocess.DEVNULL))
        os.close(write)
        with os.fdopen(read) as f:
            cls.display = f":{f.readline().strip()}"
        cls.env = dict(os.environ, DISPLAY=cls.display)
        cls.rviz_log = tempfile.TemporaryFile()
        cls.procs.append(subprocess.Popen(
            ["rviz", "-d", str(PACKAGE / "rviz" / "learn.rviz")], env=cls.env,
            stdout=cls.rviz_log, stderr=subprocess.STDOUT))
        cls.shot = Path(os.environ.get("ROS_HOME", tempfile.gettempdir())) / "rviz_screenshot.png"

    @classmethod
    def tearDownClass(cls) -> None:
        for proc in reversed(cls.procs):
            proc.terminate()
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()

    def screenshot(self) -> np.ndarray:
        subprocess.run(["import", "-display", self.display, "-window", "root", str(self.shot)],
                       check=True, timeout=60, env=self.env)
        image = cv2.imread(str(self.shot))
        self.assertIsNotNone(image, f"no image in {self.shot}")
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)

    def test_the_view_shows_the_board_the_cables_and_the_paths(self) -> None:
        # The learning run's paths with a best path (after its first generation).
        deadline = time.monotonic() + 600.0
        while time.monotonic() < deadline:
            try:
                paths = rospy.wait_for_message("/harness/paths", MarkerArray, timeout=10.0)
            except rospy.ROSException:
                continue
            if any(m.ns == "best" for m in paths.markers):
                break
        else:
            self.fail("no best path on /harness/paths within 600 s of the learning run")
        counts: dict[str, int] = {}
        deadline = time.monotonic() + 180.0
        while time.monotonic() < deadline:
            self.assertIsNone(self.procs[1].poll(), "rviz exited")
            view = self.screenshot()[VIEW]
            counts = {name: matching_pixels(view, c) for name, c in COLOURS.items()}
            if all(counts[k] >= n for k, n in MIN_PIXELS.items()):
                break
            time.sleep(5.0)
        self.rviz_log.seek(0)
        log = self.rviz_log.read().decode(errors="replace")[-2000:]
        self.assertGreater(float(view.std()), 10.0, f"blank view in {self.shot}\n{log}")
        self.assertGreater(len(np.unique(view.reshape(-1, 3), axis=0)), 200,
                           f"blank view in {self.shot}")
        for name, least in MIN_PIXELS.items():
            self.assertGreaterEqual(counts[name], least,
                                    f"{name} colour {COLOURS[name]}: {counts[name]} pixels in the "
                                    f"3D view of {self.shot} (all: {counts})\n{log}")
        rospy.loginfo("rviz screenshot %s: pixels per colour %s", self.shot, counts)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "rviz_screenshot_test", RvizScreenshotTest)
