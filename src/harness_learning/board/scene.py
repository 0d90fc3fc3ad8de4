"""The transit planner's scene: the table, the connector blocks and the clips as boxes.

Everything is read from config/board.yaml through harness_learning.board.layout, so the planner sees
the same objects as the simulation. Frame: panda_link0 (the board frame at its configured
pose; z = 0 is the table top). Units: metres, radians. Pure Python (no ROS).

Each clip is one solid box enclosing its floor, walls, lips and 45° guides: a transit never
enters a clip (the learned paths do that, with ExecutePath).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness_learning.board.layout import (
    Board,
    CableConfig,
    ClipConfig,
    default_board_yaml,
    load_board,
)

# The table the robot and the board stand on, larger than the simulated one (x in [-0.1, 1.1],
# y in [-0.8, 0.8]) so that the space behind and beside the robot is kept clear too.
TABLE_MIN = (-0.60, -0.80, -0.06)  # [m] in panda_link0
TABLE_MAX = (1.10, 0.80, 0.0)  # [m]; the top is z = 0


@dataclass(frozen=True)
class SceneBox:
    """An upright box: centre [m] in panda_link0, half side lengths [m], yaw about z [rad]."""

    name: str
    centre: tuple[float, float, float]
    half_extents: tuple[float, float, float]
    yaw: float = 0.0

    def pose(self) -> np.ndarray:
        """(4, 4) transform of the box centre and axes in panda_link0."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        t = np.eye(4)
        t[:2, :2] = [[c, -s], [s, c]]
        t[:3, 3] = self.centre
        return t

    def contains(self, point: np.ndarray, margin: float = 0.0) -> bool:
        """True when `point` (3,) [m] is inside the box grown by margin [m]."""
        local = np.linalg.inv(self.pose()) @ np.append(np.asarray(point, dtype=float), 1.0)
        return bool(np.all(np.abs(local[:3]) <= np.asarray(self.half_extents) + margin))


def _place(x: float, y: float, yaw: float, board_pose: tuple[float, float, float],
           centre: tuple[float, float]) -> tuple[float, float, float]:
    """(x, y, yaw) of a board point after the board shift (dx, dy, dyaw) about `centre`."""
    dx, dy, dyaw = board_pose
    c, s = math.cos(dyaw), math.sin(dyaw)
    rx, ry = x - centre[0], y - centre[1]
    return centre[0] + c * rx - s * ry + dx, centre[1] + s * rx + c * ry + dy, yaw + dyaw


def connector_box(cable: CableConfig) -> SceneBox:
    """The cable's connector block: it lies behind the exit point, against connector_yaw."""
    along, across, height = cable.connector_size
    x, y = cable.connector_position
    yaw = cable.connector_yaw
    return SceneBox(name=f"connector_{cable.name}",
                    centre=(x - 0.5 * along * math.cos(yaw), y - 0.5 * along * math.sin(yaw),
                            0.5 * height),
                    half_extents=(0.5 * along, 0.5 * across, 0.5 * height), yaw=yaw)


def clip_box(clip: ClipConfig) -> SceneBox:
    """A box enclosing the whole clip: length along its channel (yaw), the channel, both walls
    and guides across it, from the board up to the top of the 45° guides."""
    half_across = 0.5 * clip.channel_width + clip.wall + clip.chamfer
    top = clip.floor + clip.channel_height + clip.lip_thickness + clip.chamfer + 0.5 * clip.wall
    return SceneBox(name=clip.name, centre=(*clip.position, 0.5 * top),
                    half_extents=(0.5 * clip.length, half_across, 0.5 * top), yaw=clip.yaw)


def scene_boxes(board: Board,
                board_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> list[SceneBox]:
    """The table, every connector block and every clip, in panda_link0.

    board_pose: (dx [m], dy [m], dyaw [rad]) shift of the board relative to its configured
    pose, rotating about the board area's centre (as World.set_board_pose).
    """
    a = board.area
    centre = (0.5 * (a.x_min + a.x_max), 0.5 * (a.y_min + a.y_max))
    lo, hi = np.asarray(TABLE_MIN), np.asarray(TABLE_MAX)
    boxes = [SceneBox("table", tuple(0.5 * (lo + hi)), tuple(0.5 * (hi - lo)))]
    on_board = [connector_box(c) for c in board.cables.values()]
    on_board += [clip_box(c) for c in board.clips.values()]
    for b in on_board:
        x, y, yaw = _place(b.centre[0], b.centre[1], b.yaw, board_pose, centre)
        boxes.append(SceneBox(b.name, (x, y, b.centre[2]), b.half_extents, yaw))
    return boxes


def load_scene(board_yaml: str | Path | None = None,
               board_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> list[SceneBox]:
    """scene_boxes() of config/board.yaml (default: the package's)."""
    return scene_boxes(load_board(board_yaml or default_board_yaml()), board_pose)


def core_boxes(boxes: list[SceneBox]) -> list:
    """The boxes as harness_learning.core.Box for ArmCollisionModel."""
    from harness_learning import core

    return [core.Box(b.name, b.pose(), np.asarray(b.half_extents, dtype=float)) for b in boxes]


def collision_model(urdf_xml: str, boxes: list[SceneBox], self_collision: bool = True):
    """core.ArmCollisionModel of the arm in the URDF (panda_link0 -> tcp) against `boxes`."""
    from harness_learning import core

    return core.ArmCollisionModel(urdf_xml, core_boxes(boxes), "panda_link0", "tcp",
                                  self_collision)
