"""Typed configuration of the simulated harness board (config/board.yaml), validated at load.

The board's objects (area, connector blocks, clips, cables) are board.layout's; this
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

from harness_learning.board.layout import (  # noqa: F401  (board types re-exported for sim importers)
    Board,
    BoardArea,
    BoardConfigError,
    CableConfig,
    ClipConfig,
    board_from_dict,
    default_board_yaml,
)
from harness_learning.board.layout import number as _num
from harness_learning.board.layout import positive as _pos
from harness_learning.board.layout import require as _get
from harness_learning.board.layout import vector as _vec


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


GRASP_MODES = ("friction", "weld")


@dataclass(frozen=True)
class FingersConfig:
    """The fingers below the wrist sensor and how they hold a bundle (thesis ch. 2.4).

    grasp "friction": two compliant pads on spring-loaded slide joints squeeze the bundle with
    `pad_preload` and hold it by contact friction (`pad_friction`); rigid strikers above and
    below it keep it between the pads; the bundle slides through when pulled along its axis.
    grasp "weld": the fingers weld to one cable segment (tests; no sliding).
    The pads' frame is the sensor frame: x along the held bundle, y across the pads, z along
    the fingers; the bundle axis is held at d_sc.
    """

    gap: float                  # [m] between the two finger plates (= open pads' faces)
    plate: tuple[float, float]  # [m] plate thickness, width
    mass: float                 # [kg] fingers below the sensor
    grasp_radius: float         # [m] weld grasp: farthest cable axis from the grip point
    grasp: str                  # "friction" or "weld"
    hand_mass: float            # [kg] flange + sensor body driven by the arm (gravity-compensated)
    hand_solref: tuple[float, float]  # [s, 1] stiffness of the arm's drive of the hand
    pad_size: tuple[float, float, float]  # [m] along the bundle, thickness, height
    pad_mass: float             # [kg] each pad
    pad_preload: float          # [N] squeeze of each pad on the bundle at contact
    pad_stiffness: float        # [N/m] pad spring (soft: long preload travel)
    pad_damping: float          # [N·s/m] pad slide joint damping
    pad_friction: float         # [1] sliding friction pad–bundle
    pad_solref: tuple[float, float]  # [s, 1] pad–bundle contact (>= 6 timesteps)
    pad_travel: float           # [m] a closed pad yields this far outwards, then the finger holds
    striker_clearance: float    # [m] play between the largest bundle and each striker
    striker_length: float       # [m] lower striker lips' reach inwards from the pad faces
    striker_friction: float     # [1] sliding friction striker–bundle
    striker_solref: tuple[float, float]  # [s, 1] striker–bundle contact (rigid part: stiff)
    striker_width: float        # [m] strikers' extent along the bundle (short: it may tilt)
    upper_striker_thickness: float  # [m] upper striker (thick: a bundle cannot pass through it)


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
    """The board's objects (area, cables, clips; board.layout.Board) and the physics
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
    (harness_learning.board.layout) and the simulation's physics sections."""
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
    fingers = _fingers(_get(raw, "fingers", "board.yaml"), contact, board)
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


def _fingers(f: dict, contact: ContactConfig, board: Board) -> FingersConfig:
    w = "fingers"
    grasp = _get(f, "grasp", w)
    if grasp not in GRASP_MODES:
        raise BoardConfigError(f"fingers.grasp = {grasp!r}: expected one of {list(GRASP_MODES)}")
    fingers = FingersConfig(
        gap=_pos(f, "gap", w), plate=_vec(f, "plate", w, 2),  # type: ignore[arg-type]
        mass=_pos(f, "mass", w), grasp_radius=_pos(f, "grasp_radius", w), grasp=grasp,
        hand_mass=_pos(f, "hand_mass", w),
        hand_solref=_vec(f, "hand_solref", w, 2),  # type: ignore[arg-type]
        pad_size=_vec(f, "pad_size", w, 3),  # type: ignore[arg-type]
        pad_mass=_pos(f, "pad_mass", w), pad_preload=_pos(f, "pad_preload", w),
        pad_stiffness=_pos(f, "pad_stiffness", w), pad_damping=_num(f, "pad_damping", w, lo=0.0),
        pad_friction=_pos(f, "pad_friction", w),
        pad_solref=_vec(f, "pad_solref", w, 2),  # type: ignore[arg-type]
        pad_travel=_pos(f, "pad_travel", w),
        striker_clearance=_num(f, "striker_clearance", w, lo=0.0),
        striker_length=_pos(f, "striker_length", w),
        striker_friction=_pos(f, "striker_friction", w),
        striker_solref=_vec(f, "striker_solref", w, 2),  # type: ignore[arg-type]
        striker_width=_pos(f, "striker_width", w),
        upper_striker_thickness=_pos(f, "upper_striker_thickness", w),
    )
    if min(fingers.pad_size) <= 0:
        raise BoardConfigError(f"fingers.pad_size = {list(fingers.pad_size)}: must be > 0")
    for key in ("hand_solref", "pad_solref", "striker_solref"):
        ref = getattr(fingers, key)
        if ref[0] < 2 * contact.timestep:
            raise BoardConfigError(f"fingers.{key} = {list(ref)}: time constant must be >= "
                                   f"2 * timestep = {2 * contact.timestep}")
    widest = max(c.diameter for c in board.cables.values())
    if fingers.gap - 2 * fingers.striker_length <= widest:
        raise BoardConfigError(f"fingers.striker_length = {fingers.striker_length}: the open "
                               f"strikers leave {fingers.gap - 2 * fingers.striker_length:.4g} m, "
                               f"less than the widest bundle ({widest} m)")
    return fingers


def load_board_config(path: str | Path) -> BoardConfig:
    """Load and validate config/board.yaml; raises BoardConfigError naming key and value."""
    with open(path) as fh:
        raw = yaml.safe_load(fh)
    return board_config_from_dict(raw)
