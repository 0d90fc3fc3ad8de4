"""board_markers: the harness board for rviz, /harness/board (visualization_msgs/MarkerArray).

The board plate, the ArUco marker (white quiet zone, black square), the connector blocks and
the clips from config/board.yaml, and in the simulation every cable's current shape.

Frames. The `board` tf frame is the marker's frame (alignment_node broadcasts T_link0_marker on
calibrate/realign). board.yaml places everything in panda_link0 at the board's configured pose,
where the marker frame is nominal_marker_pose(): so the statics are published in `board` as
inv(nominal_marker_pose) · (their board.yaml pose), frame-locked, and follow every realignment.
While no `board` frame exists (alignment not running or not yet calibrated) they are published
in panda_link0 at their configured pose; no `board` frame is invented, so nothing contradicts
the one alignment_node broadcasts later. The node checks once a second which case holds.

Cables (simulation): sim_node's /sim/board_markers (LINE_STRIPs in panda_link0, ns "cables",
at its ~marker_rate) are copied into /harness/board, re-published at most at ~rate (10 Hz),
while /harness/board has a subscriber (no cost in headless runs).
The topic is latched and every message holds the whole board, so a late rviz sees all of it.

Parameters (private): board (config/board.yaml), board_frame (board), base_frame
(panda_link0), cables_topic (/sim/board_markers; "" = none), rate [Hz] (10).
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import rospy
import tf2_ros
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from harness_learning.board.layout import Board, BoardArea, load_board
from harness_learning.board.scene import SceneBox, clip_box, connector_box
from harness_learning.ros.convert import matrix_to_transform

PACKAGE_ROOT = Path(__file__).resolve().parents[3]
BOARD_COLOUR = ColorRGBA(0.90, 0.82, 0.62, 1.0)  # light wood
QUIET_ZONE_COLOUR = ColorRGBA(1.0, 1.0, 1.0, 1.0)
MARKER_COLOUR = ColorRGBA(0.02, 0.02, 0.02, 1.0)
CONNECTOR_COLOUR = ColorRGBA(0.30, 0.30, 0.36, 1.0)
CLIP_COLOUR = ColorRGBA(1.0, 0.55, 0.0, 0.95)
BOARD_THICKNESS = 0.010  # [m] drawn below z = 0 (the board's top)
PRINT_THICKNESS = 0.001  # [m] of the marker squares drawn on the top


def nominal_marker_pose(area: BoardArea) -> np.ndarray:
    """(4, 4) T_link0_marker at the configured board pose: the marker centre on the board top
    (z = 0), OpenCV's marker axes as the simulated texture lays them (image right = −y, image
    up = +x of panda_link0, z up out of the board)."""
    pose = np.eye(4)
    pose[:3, :3] = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    pose[:2, 3] = area.marker_position
    return pose


def box_marker(ns: str, marker_id: int, pose: np.ndarray, size: tuple[float, float, float],
               colour: ColorRGBA, frame: str) -> Marker:
    """A CUBE of `size` [m] (full side lengths) at `pose` (4, 4) in `frame`."""
    m = Marker()
    m.header.frame_id = frame
    m.ns, m.id, m.type, m.action = ns, marker_id, Marker.CUBE, Marker.ADD
    t = matrix_to_transform(pose, frame, ns).transform
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (
        t.translation.x, t.translation.y, t.translation.z)
    m.pose.orientation = t.rotation
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in size)
    m.color = colour
    m.frame_locked = True  # re-placed whenever the frame moves (realignment)
    return m


def _flat(x: float, y: float, z: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = (x, y, z)
    return pose


def board_statics(board: Board, frame: str, T_frame_link0: np.ndarray) -> list[Marker]:
    """The plate, the marker, the connector blocks and the clips in `frame`, where
    T_frame_link0 (4, 4) maps board.yaml's panda_link0 coordinates into `frame`."""
    a = board.area
    plate = _flat(0.5 * (a.x_min + a.x_max), 0.5 * (a.y_min + a.y_max), -0.5 * BOARD_THICKNESS)
    quiet = a.marker_size * (1.0 + 2.0 / 6.0)  # one marker cell of white around the square
    mx, my = a.marker_position
    markers = [
        box_marker("board", 0, T_frame_link0 @ plate,
                   (a.x_max - a.x_min, a.y_max - a.y_min, BOARD_THICKNESS), BOARD_COLOUR, frame),
        box_marker("marker", 0, T_frame_link0 @ _flat(mx, my, 0.5 * PRINT_THICKNESS),
                   (quiet, quiet, PRINT_THICKNESS), QUIET_ZONE_COLOUR, frame),
        box_marker("marker", 1, T_frame_link0 @ _flat(mx, my, 1.5 * PRINT_THICKNESS),
                   (a.marker_size, a.marker_size, PRINT_THICKNESS), MARKER_COLOUR, frame),
    ]

    def boxes(ns: str, items: list[SceneBox], colour: ColorRGBA) -> list[Marker]:
        return [box_marker(ns, i, T_frame_link0 @ b.pose(),
                           tuple(2.0 * h for h in b.half_extents), colour, frame)
                for i, b in enumerate(items)]

    markers += boxes("connectors", [connector_box(c) for c in board.cables.values()],
                     CONNECTOR_COLOUR)
    markers += boxes("clips", [clip_box(c) for c in board.clips.values()], CLIP_COLOUR)
    return markers


class BoardMarkers:
    """Publishes /harness/board; see the module docstring."""

    def __init__(self, board: Board, board_frame: str, base_frame: str, cables_topic: str,
                 rate: float) -> None:
        if not rate > 0.0:
            raise ValueError(f"board_markers ~rate = {rate!r} Hz: must be > 0")
        self.board, self.board_frame, self.base_frame = board, board_frame, base_frame
        self.period = 1.0 / rate
        self._marker_in_board = np.linalg.inv(nominal_marker_pose(board.area))
        self._lock = threading.Lock()
        self._cables: list[Marker] = []
        self._cables_new = False
        self._frame: str | None = None  # frame the statics were last published in
        self._buffer = tf2_ros.Buffer()
        self._listener = tf2_ros.TransformListener(self._buffer)
        self.pub = rospy.Publisher("/harness/board", MarkerArray, queue_size=1, latch=True)
        self.cables_topic = cables_topic
        self._sub: rospy.Subscriber | None = None
        self._next_frame_check = 0.0

    def _on_cables(self, msg: MarkerArray) -> None:
        cables = [m for m in msg.markers if m.ns == "cables"]
        with self._lock:
            self._cables, self._cables_new = cables, True

    def statics_frame(self) -> str:
        """board_frame when tf knows it (relative to base_frame), else base_frame."""
        known = self._buffer.can_transform(self.base_frame, self.board_frame, rospy.Time(0))
        return self.board_frame if known else self.base_frame

    def array(self, frame: str) -> MarkerArray:
        """The whole board: statics in `frame` and the latest cable shapes."""
        to_frame = self._marker_in_board if frame == self.board_frame else np.eye(4)
        with self._lock:
            cables, self._cables_new = list(self._cables), False
        return MarkerArray(markers=board_statics(self.board, frame, to_frame) + cables)

    def _follow_cables(self) -> None:
        """Subscribes to the cables only while someone looks at /harness/board (sim_node
        renders them only while subscribed)."""
        wanted = bool(self.cables_topic) and self.pub.get_num_connections() > 0
        if wanted and self._sub is None:
            self._sub = rospy.Subscriber(self.cables_topic, MarkerArray, self._on_cables,
                                         queue_size=1)
        elif not wanted and self._sub is not None:
            self._sub.unregister()
            self._sub = None

    def tick(self) -> None:
        """Publishes when the statics' frame changed or new cable shapes arrived."""
        self._follow_cables()
        now = rospy.get_time()
        frame = self._frame
        if frame is None or now >= self._next_frame_check:
            frame = self.statics_frame()
            self._next_frame_check = now + 1.0
        with self._lock:
            new_cables = self._cables_new
        if frame != self._frame or new_cables:
            if frame != self._frame:
                rospy.loginfo("board_markers: board statics in frame %s", frame)
            self.pub.publish(self.array(frame))
            self._frame = frame

    def spin(self) -> None:
        while not rospy.is_shutdown():
            self.tick()
            try:
                rospy.sleep(self.period)
            except rospy.ROSInterruptException:
                break


def main() -> None:
    """Entry point of nodes/board_markers."""
    rospy.init_node("board_markers")
    board_yaml = rospy.get_param("~board", str(PACKAGE_ROOT / "config" / "board.yaml"))
    try:
        node = BoardMarkers(load_board(board_yaml), rospy.get_param("~board_frame", "board"),
                            rospy.get_param("~base_frame", "panda_link0"),
                            rospy.get_param("~cables_topic", "/sim/board_markers"),
                            float(rospy.get_param("~rate", 10.0)))
    except (ValueError, OSError) as error:
        rospy.logfatal("board_markers: cannot start: %s", error)
        raise SystemExit(1) from error
    rospy.loginfo("board_markers: %s, %d connector blocks, %d clips", board_yaml,
                  len(node.board.cables), len(node.board.clips))
    node.spin()
