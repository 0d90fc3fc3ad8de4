"""The geometry of routing a board's cables: every sub-path's points, the fingers' turn, the top
camera's view of the clips, and the checks that need the robot or the camera.

A cable is laid along its route (``cables.<c>.route`` of board.yaml, harness_learning.board
.layout): one sub-path per clip. Sub-path 1 starts with the fingers closed on the bundle where
it lies, ``PathShape.grasp_offset`` along it from the connector block; each later sub-path
starts where the one before ended, the fingers still closed in the previous clip. Every
sub-path then lifts the bundle (sub-path 1: off the board; later: out along the channel it
leaves, low), carries it to a point before its clip on the channel axis (so that the held
stretch arrives along the channel), goes up above the clip (the approach), down into the
chamfer (the entry) and presses the bundle into the channel (the end: the bundle's axis
``PathShape.press_clearance`` above where it comes to rest on the bundles laid before it).
The fingers point down with the held stretch (sensor x) along the clip's channel
(:func:`finger_orientation`).

:func:`check_reach_and_view` refuses, naming the field and the value, a board whose points
the Panda cannot reach with the fingers so turned (IK of harness_learning.core through
robot.description) or whose clip regions leave the top camera's image (:class:`TopCamera`, the
pinhole of board.yaml's ``top_camera``, as the simulation renders it).

Frames: panda_link0 = the board frame at its configured pose (z = 0 the board's top).
Quaternions x, y, z, w. Units: m, rad, px.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import yaml

from harness_learning.board.fields import BoardConfigError, number, require, vector
from harness_learning.board.layout import Board, ClipConfig, default_board_yaml
from harness_learning.board.routes import leg_turns
from harness_learning.common.rotations import matrix_to_quaternion, pose_matrix
from harness_learning.robot.config import RobotConfig
from harness_learning.robot.description import panda_kinematics

Vec3 = tuple[float, float, float]

#: [m] the clip regions reach this far beyond the clip along its channel (config/camera.yaml's).
REGION_MARGIN = 0.025
#: [rad] yaw of the fingers' x axis that keeps the wrist (panda_joint7) furthest from its limits
#: with the fingers pointing down (the ready pose's 0.785 rad, less its 0 rad TCP yaw).
WRIST_CENTRE_YAW = math.pi / 4
#: [s] IK time per checked pose (the restarts end a failed search well before: deterministic).
IK_TIME_LIMIT = 0.05


@dataclass(frozen=True)
class PathShape:
    """How the generated sub-paths are shaped (all [m]); the defaults are the ones measured to
    insert the thesis board's six sub-paths in the simulation (README, "Generated tasks").

    grasp_offset: from the connector's exit point along the lying bundle to the grasp.
    grasp_height: TCP above the bundle's axis at the grasp.
    lift_along, lift_height: sub-path 1's lift-off point, along the leg and above the grasp.
    exit_run, exit_rise: a later sub-path's first point, beyond the previous clip's centre along
      its channel and above its end (low: the clip it leaves keeps holding the bundle).
    transport_before, transport_before_later: the transport point lies this far before the
      clip (at most `transport_fraction` of the leg), at the approach height, in sub-path 1
      and in the later ones: for a later sub-path on the straight line from its exit point to
      the clip (on the channel axis where the two clips' channels are aligned, as on the
      thesis' board); for sub-path 1 before the clip along its channel and beside it, on the
      side where the bundle lies, its held axis `transport_side` beyond the clip's footprint
      (or on the lying bundle's line when that is nearer the axis), so that the stretch ahead
      of the fingers, still lying on the board, is not dragged into the clip's mouth before
      the fingers are over it.
    press_clearance: the end, the bundle's axis above where it rests on the bundles below.
    entry_rise: the entry point (into the chamfer) above the end.
    approach_rise, approach_rise_later: the approach point above the entry, for sub-path 1 and
      for the later ones (whose bundle's free end hangs ahead of the fingers).
    """

    grasp_offset: float = 0.10
    grasp_height: float = 0.001
    lift_along: float = 0.02
    lift_height: float = 0.025
    exit_run: float = 0.055
    exit_rise: float = 0.008
    transport_before: float = 0.06
    transport_before_later: float = 0.08
    transport_fraction: float = 0.4
    transport_side: float = 0.004
    press_clearance: float = 0.0
    entry_rise: float = 0.02
    approach_rise: float = 0.015
    approach_rise_later: float = 0.04


DEFAULT_SHAPE = PathShape()


@dataclass(frozen=True)
class SubPathPoints:
    """The points of one generated sub-path: `cable` into `clip` (the `index`-th of its route).

    start: the grasp (sub-path 1) or the previous sub-path's end. free: the mutable points in
    order (lift-off or exit, transport). approach, entry, end: above the clip, into its chamfer,
    pressed in. orientation: the fingers turned to the channel. through (2,): the direction the
    bundle runs through the clip. rest_height: its axis at rest in the clip [m].
    """

    cable: str
    clip: str
    index: int
    start: Vec3
    free: tuple[Vec3, ...]
    approach: Vec3
    entry: Vec3
    end: Vec3
    orientation: tuple[float, float, float, float]
    through: tuple[float, float]
    rest_height: float

    @property
    def name(self) -> str:
        """The task's name: cable and the clip's place in its route, from 1 (spc1, spc2)."""
        return f"{self.cable}{self.index + 1}"

    @property
    def first(self) -> bool:
        """Sub-path 1 of its cable (the fingers close on the bundle at its start)."""
        return self.index == 0

    def points(self) -> list[tuple[str, Vec3]]:
        """(what, position) of every point in path order."""
        free = ["lift-off" if self.first else "exit", "transport"][:len(self.free)]
        return [("start", self.start), *zip(free, self.free, strict=True),
                ("approach", self.approach), ("entry", self.entry), ("end", self.end)]


def finger_orientation(direction: Sequence[float]) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the TCP pointing down (z = −z of panda_link0) with its x axis along the
    plane direction (2,) taken either way, the way nearer WRIST_CENTRE_YAW."""
    yaw = math.atan2(direction[1], direction[0])
    if abs(math.remainder(yaw - WRIST_CENTRE_YAW, 2 * math.pi)) > math.pi / 2:
        yaw += math.pi
    c, s = math.cos(yaw), math.sin(yaw)
    q = matrix_to_quaternion(np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]]))
    lead = next(v for v in (q[3], q[0], q[1], q[2]) if abs(v) > 1e-12)
    q = q if lead > 0 else -q
    return tuple(float(v) for v in q)  # type: ignore[return-value]


def stack_height(board: Board, clip: str, cable: str) -> float:
    """[m] the cable's axis at rest in the clip: on the floor, on the bundles laid before it."""
    c = board.clips[clip]
    below = c.routing[:c.routing.index(cable)]
    return c.floor + sum(board.cables[b].diameter for b in below) \
        + 0.5 * board.cables[cable].diameter


def hinge_height(clip: ClipConfig) -> float:
    """[m] the lips' hinge line above the board (the simulation's clip_top)."""
    return clip.floor + clip.channel_height


def grasp_point(board: Board, cable: str, shape: PathShape = DEFAULT_SHAPE) -> Vec3:
    """(3,) [m] where sub-path 1's fingers close on the bundle lying straight from its block."""
    c = board.cables[cable]
    dx, dy = c.exit_direction
    x, y = c.connector_position
    return (x + shape.grasp_offset * dx, y + shape.grasp_offset * dy,
            0.5 * c.diameter + shape.grasp_height)


def _plane(p: Sequence[float]) -> np.ndarray:
    return np.array([float(p[0]), float(p[1])])


def _beside(board: Board, cable: str, clip: ClipConfig, through: np.ndarray,
            shape: PathShape) -> float:
    """[m] signed offset across the channel (along its left normal) of sub-path 1's transport
    point: towards the line the bundle lies on, at most to the clip's side plus the bundle's
    radius and shape.transport_side."""
    c = board.cables[cable]
    a, d = np.asarray(c.connector_position), np.asarray(c.exit_direction)
    centre = _plane(clip.position)
    on_line = a + max(0.0, float(np.dot(centre - a, d))) * d
    across = float(np.dot(on_line - centre, np.array([-through[1], through[0]])))
    reach = clip.half_across + 0.5 * c.diameter + shape.transport_side
    return math.copysign(min(abs(across), reach), across)


def sub_path_points(board: Board, shape: PathShape = DEFAULT_SHAPE) -> list[SubPathPoints]:
    """Every sub-path of the board in harness order (cables as laid, each along its route);
    see the module docstring. Deterministic: plain arithmetic on the board's numbers."""
    out: list[SubPathPoints] = []
    for cable in board.cables.values():
        legs = leg_turns(cable, board.clips)
        start = grasp_point(board, cable.name, shape)
        before: tuple[float, float] | None = None  # direction through the previous clip
        for leg in legs:
            clip = board.clips[leg.clip]
            centre = _plane(clip.position)
            rest = stack_height(board, clip.name, cable.name)
            end = (*clip.position, rest + shape.press_clearance)
            entry = (*clip.position, end[2] + shape.entry_rise)
            rise = shape.approach_rise if before is None else shape.approach_rise_later
            approach = (*clip.position, entry[2] + rise)
            through = np.asarray(leg.through)
            if before is None:
                d = _plane(start) - centre
                d_leg = -d / max(np.linalg.norm(d), 1e-12)
                lift = _plane(start) + shape.lift_along * d_leg
                first: Vec3 = (float(lift[0]), float(lift[1]), start[2] + shape.lift_height)
            else:
                out_of = _plane(start) + shape.exit_run * np.asarray(before)
                first = (float(out_of[0]), float(out_of[1]), start[2] + shape.exit_rise)
            before_clip = shape.transport_before if before is None else \
                shape.transport_before_later
            ahead = min(before_clip, shape.transport_fraction * leg.length)
            if before is None:
                t = centre - ahead * through
            else:  # on the straight line from the exit: the bundle held in the clip it left
                d = centre - np.asarray(first[:2])  # is not dragged across that channel
                t = centre - ahead * d / max(float(np.linalg.norm(d)), 1e-12)
            if before is None:
                t = t + _beside(board, cable.name, clip, through, shape) * np.array(
                    [-through[1], through[0]])
            transport: Vec3 = (float(t[0]), float(t[1]), approach[2])
            out.append(SubPathPoints(
                cable=cable.name, clip=clip.name, index=leg.index, start=start,
                free=(first, transport), approach=approach, entry=entry, end=end,
                orientation=finger_orientation(clip.axis),
                through=(float(through[0]), float(through[1])), rest_height=rest))
            start, before = end, leg.through
    return out


# --- the top camera ----------------------------------------------------------------------------


class PinholeCamera(Protocol):
    """A camera of board.yaml (``top_camera``): width, height [px], fovy [deg], position [m]."""

    width: int
    height: int
    fovy: float
    position: tuple[float, float, float]


@dataclass(frozen=True)
class TopCamera:
    """board.yaml's ``top_camera``: a pinhole at `position` [m] in panda_link0 looking straight
    down, image x along −y and image y along −x of panda_link0 (the simulation's "top"
    camera, xyaxes 0 −1 0 1 0 0), square pixels, vertical field of view fovy [deg]."""

    width: int
    height: int
    fovy: float
    position: tuple[float, float, float]

    @classmethod
    def of(cls, camera: PinholeCamera) -> TopCamera:
        return cls(int(camera.width), int(camera.height), float(camera.fovy),
                   tuple(float(v) for v in camera.position))  # type: ignore[arg-type]

    @property
    def focal(self) -> float:
        """[px] focal length."""
        return 0.5 * self.height / math.tan(math.radians(self.fovy) / 2)

    def project(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) pixel coordinates (u right, v down) of (N, 3) points [m] in panda_link0."""
        p = np.atleast_2d(np.asarray(points, dtype=float)) - np.asarray(self.position)
        depth = -p[:, 2]
        u = self.focal * (-p[:, 1]) / depth + 0.5 * self.width
        v = self.focal * (-p[:, 0]) / depth + 0.5 * self.height
        return np.stack([u, v], axis=1)

    def clip_region_px(self, clip: ClipConfig, margin: float = REGION_MARGIN
                       ) -> tuple[int, int, int, int]:
        """(x, y, width, height) [px] of the clip in the image, `margin` [m] beyond it along
        its channel (as the simulation's World.clip_region_px on the board at its pose)."""
        c, s = math.cos(clip.yaw), math.sin(clip.yaw)
        hx, hy = 0.5 * clip.length + margin, clip.half_across
        top = hinge_height(clip) + clip.chamfer
        corners = np.array([[clip.position[0] + c * u - s * v, clip.position[1] + s * u + c * v, z]
                            for u in (-hx, hx) for v in (-hy, hy) for z in (0.0, top)])
        uv = self.project(corners)
        x0, y0 = np.floor(uv.min(axis=0)).astype(int)
        x1, y1 = np.ceil(uv.max(axis=0)).astype(int)
        return int(x0), int(y0), int(x1 - x0), int(y1 - y0)


def load_top_camera(path: str | Path | None = None) -> TopCamera:
    """``top_camera`` of board.yaml (default: the package's); BoardConfigError naming the key."""
    with open(path or default_board_yaml()) as fh:
        raw = yaml.safe_load(fh)
    d = require(raw, "top_camera", "board.yaml")
    w = "top_camera"
    return TopCamera(width=int(number(d, "width", w, lo=16, hi=4096)),
                     height=int(number(d, "height", w, lo=16, hi=4096)),
                     fovy=number(d, "fovy", w, lo=1.0, hi=170.0),
                     position=vector(d, "position", w, 3))  # type: ignore[arg-type]


# --- the checks that need the robot or the camera ----------------------------------------------


def reachable(kinematics: Any, position: Sequence[float],
              orientation: Sequence[float], seed: np.ndarray) -> str:
    """'' when the TCP pose is reachable (IK within the joint limits), else the IK's reason."""
    try:
        kinematics.inverse(pose_matrix(position, orientation), seed, IK_TIME_LIMIT)
    except ValueError as error:
        return str(error)
    return ""


def check_reach_and_view(board: Board, robot: RobotConfig, camera: PinholeCamera,
                         shape: PathShape = DEFAULT_SHAPE,
                         picture_position: Sequence[float] | None = None) -> None:
    """Refuse (BoardConfigError naming the field and the value) a board with a sub-path point
    the Panda cannot reach with the fingers turned to its clip's channel, or a clip whose
    region (REGION_MARGIN along the channel) leaves the top camera's image; also a
    picture position (where the fingers wait while the camera looks) in the image's view or
    out of reach."""
    kinematics = panda_kinematics(robot)
    seed = np.asarray(robot.arm.ready_pose, dtype=float)
    for sub in sub_path_points(board, shape):
        field = f"cables.{sub.cable}.route[{sub.index}] = {sub.clip!r}"
        for what, point in sub.points():
            if what == "start" and not sub.first:
                continue  # the previous sub-path's end, checked there
            why = reachable(kinematics, point, sub.orientation, seed)
            if why:
                where = ("the grasp on the bundle" if what == "start"
                         else f"its {what} point")
                raise BoardConfigError(
                    f"{field}: {where} {[round(v, 4) for v in point]} m is out of the Panda's "
                    f"reach with the fingers turned to the channel ({why})")
    cam = TopCamera.of(camera)
    for name, clip in board.clips.items():
        x, y, w, h = cam.clip_region_px(clip)
        if x < 0 or y < 0 or x + w > cam.width or y + h > cam.height:
            raise BoardConfigError(
                f"clips.{name}.position = {list(clip.position)}: its region in the top camera "
                f"image (x {x}..{x + w}, y {y}..{y + h} px) leaves the {cam.width}x{cam.height} "
                f"image (top_camera.position = {list(cam.position)})")
    if picture_position is not None:
        u, v = cam.project(np.asarray(picture_position, dtype=float))[0]
        if 0 <= u < cam.width and 0 <= v < cam.height:
            raise BoardConfigError(f"picture_position = {list(picture_position)}: the fingers "
                                   f"would be in the top camera's image (at {u:.0f}, {v:.0f} px)")
        for orientation in sorted({sub.orientation for sub in sub_path_points(board, shape)}):
            why = reachable(kinematics, picture_position, orientation, seed)
            if why:
                raise BoardConfigError(f"picture_position = {list(picture_position)}: out of "
                                       f"the Panda's reach with the fingers as at {orientation}"
                                       f" ({why})")
