"""Typed configuration of the simulated harness board (config/board.yaml), validated at load.

The board's objects (area, connector blocks, clips, cables) are harness_learning.board's; this
module adds the physics sections (contact, fingers, sensor, cameras) and the tool.

Frames: every position is in the board frame, which coincides with panda_link0 while the board
is at its configured pose (z = 0 is the table surface). Units: metres [m], radians [rad],
kilograms [kg], newtons [N], seconds [s].
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from harness_learning.board import (  # noqa: F401  (board types re-exported for sim importers)
    Board,
    BoardArea,
    BoardConfigError,
    CableConfig,
    ClipConfig,
    board_from_dict,
    default_board_yaml,
)
from harness_learning.board import number as _num
from harness_learning.board import positive as _pos
from harness_learning.board import require as _get
from harness_learning.board import vector as _vec


@dataclass(frozen=True)
class ContactConfig:
    timestep: float             # [s]
    solref: tuple[float, float]  # [s, 1] time constant, damping ratio
    solimp: tuple[float, float, float]  # impedance d0, d_width, width [m]
    margin: float               # [m] contact detection margin
    friction: tuple[float, float, float]  # sliding, torsional, rolling
    iterations: int
    tolerance: float            # [1] solver stop on relative improvement
    weld_solref: tuple[float, float]  # [s, 1] of the grasp constraint


@dataclass(frozen=True)
class FingersConfig:
    gap: float                  # [m] between the two finger plates
    plate: tuple[float, float]  # [m] plate thickness, width
    mass: float                 # [kg] fingers below the sensor
    grasp_radius: float         # [m] farthest cable axis from the grip point that grasp() takes


@dataclass(frozen=True)
class SensorConfig:
    force_noise: float          # [N] std of Gaussian noise per force component
    torque_noise: float         # [N·m] std per torque component
    bias: tuple[float, ...]     # [N, N·m] constant offset [Fx, Fy, Fz, Tx, Ty, Tz]


@dataclass(frozen=True)
class CameraConfig:
    width: int
    height: int
    fovy: float                 # [deg] vertical field of view
    position: tuple[float, float, float]  # [m] top: in panda_link0; wrist: in the sensor frame


@dataclass(frozen=True)
class BoardConfig(Board):
    """The board's objects (area, cables, clips; harness_learning.board.Board) and the physics
    the simulation adds to them."""

    contact: ContactConfig
    fingers: FingersConfig
    sensor: SensorConfig
    top_camera: CameraConfig
    wrist_camera: CameraConfig

    def with_sensor(self, **changes: Any) -> BoardConfig:
        """A copy with sensor fields replaced (e.g. force_noise=0.0)."""
        return dataclasses.replace(self, sensor=dataclasses.replace(self.sensor, **changes))


def board_config_from_dict(raw: dict) -> BoardConfig:
    """Build and validate a BoardConfig from the parsed YAML mapping: the board's objects
    (harness_learning.board) and the simulation's physics sections."""
    board = board_from_dict(raw)
    ct = _get(raw, "contact", "board.yaml")
    w = "contact"
    solimp = _vec(ct, "solimp", w, 3)
    if not (0 < solimp[0] < 1 and 0 < solimp[1] < 1 and solimp[2] > 0):
        raise BoardConfigError(f"contact.solimp = {list(solimp)}: need 0 < d0, d_width < 1, "
                               "width > 0")
    contact = ContactConfig(
        timestep=_num(ct, "timestep", w, lo=0.0, hi=0.01, strict_lo=True),
        solref=_vec(ct, "solref", w, 2), solimp=solimp,  # type: ignore[arg-type]
        margin=_num(ct, "margin", w, lo=0.0), friction=_vec(ct, "friction", w, 3),  # type: ignore
        iterations=int(_num(ct, "iterations", w, lo=1)),
        tolerance=_num(ct, "tolerance", w, lo=0.0, hi=0.01, strict_lo=True),
        weld_solref=_vec(ct, "weld_solref", w, 2),  # type: ignore[arg-type]
    )
    for key in ("solref", "weld_solref"):
        ref = getattr(contact, key)
        if ref[0] < 2 * contact.timestep:
            raise BoardConfigError(f"contact.{key} = {list(ref)}: time constant must be >= "
                                   f"2 * timestep = {2 * contact.timestep}")
    f = _get(raw, "fingers", "board.yaml")
    fingers = FingersConfig(gap=_pos(f, "gap", "fingers"),
                            plate=_vec(f, "plate", "fingers", 2),  # type: ignore[arg-type]
                            mass=_pos(f, "mass", "fingers"),
                            grasp_radius=_pos(f, "grasp_radius", "fingers"))
    s = _get(raw, "sensor", "board.yaml")
    sensor = SensorConfig(force_noise=_num(s, "force_noise", "sensor", lo=0.0),
                          torque_noise=_num(s, "torque_noise", "sensor", lo=0.0),
                          bias=_vec(s, "bias", "sensor", 6))
    cams = {}
    for cam in ("top_camera", "wrist_camera"):
        c = _get(raw, cam, "board.yaml")
        cams[cam] = CameraConfig(width=int(_num(c, "width", cam, lo=16, hi=4096)),
                                 height=int(_num(c, "height", cam, lo=16, hi=4096)),
                                 fovy=_num(c, "fovy", cam, lo=1.0, hi=170.0),
                                 position=_vec(c, "position", cam, 3))  # type: ignore[arg-type]
    return BoardConfig(area=board.area, cables=board.cables, clips=board.clips, contact=contact,
                       fingers=fingers,
                       sensor=sensor, **cams)


def load_board_config(path: str | Path) -> BoardConfig:
    """Load and validate config/board.yaml; raises BoardConfigError naming key and value."""
    with open(path) as fh:
        raw = yaml.safe_load(fh)
    return board_config_from_dict(raw)


@dataclass(frozen=True)
class ToolConfig:
    """The tool below the Panda flange (config/robot.yaml `tool`), all along the sensor z."""

    ft_sensor_thickness: float  # [m] flange face to the sensor origin
    finger_length: float        # [m] sensor origin to the fingertips
    tcp_depth: float            # [m] sensor origin to the TCP
    d_sc: float                 # [m] sensor origin to the finger–cable contact (grasp point)
    flange_to_sensor_yaw: float  # [rad] sensor frame rotation about the flange z
    ready_pose: tuple[float, ...]  # [rad] initial joint positions


def default_robot_yaml() -> Path:
    """Path of the package's config/robot.yaml."""
    return Path(__file__).resolve().parents[3] / "config" / "robot.yaml"


def load_tool_config(robot_yaml: str | Path | None = None) -> ToolConfig:
    """Read the tool geometry and the ready pose from robot.yaml (default: the package's)."""
    path = Path(robot_yaml) if robot_yaml is not None else default_robot_yaml()
    with open(path) as fh:
        raw = yaml.safe_load(fh)
    t = _get(raw, "tool", str(path))
    w = "tool"
    tool = ToolConfig(
        ft_sensor_thickness=_num(t, "ft_sensor_thickness", w, lo=0.0),
        finger_length=_pos(t, "finger_length", w), tcp_depth=_pos(t, "tcp_depth", w),
        d_sc=_pos(t, "d_sc", w), flange_to_sensor_yaw=_num(t, "flange_to_sensor_yaw", w),
        ready_pose=_vec(_get(raw, "robot", str(path)), "ready_pose", "robot", 7),
    )
    if tool.d_sc > tool.finger_length:
        raise BoardConfigError(f"tool.d_sc = {tool.d_sc}: beyond the fingertips "
                               f"(tool.finger_length = {tool.finger_length})")
    return tool
