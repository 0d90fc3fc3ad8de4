"""Typed configuration of the simulated harness board (config/board.yaml), validated at load.

Frames: every position is in the board frame, which coincides with panda_link0 while the board
is at its configured pose (z = 0 is the table surface). Units: metres [m], radians [rad],
kilograms [kg], newtons [N], seconds [s].
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml


class BoardConfigError(ValueError):
    """A board.yaml entry is missing or out of range; the message names key and value."""


def _get(d: dict, key: str, where: str) -> Any:
    if not isinstance(d, dict):
        raise BoardConfigError(f"{where}: expected a mapping, got {d!r}")
    if key not in d:
        raise BoardConfigError(f"{where}.{key}: missing")
    return d[key]


def _num(d: dict, key: str, where: str, lo: float | None = None, hi: float | None = None,
         strict_lo: bool = False) -> float:
    v = _get(d, key, where)
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise BoardConfigError(f"{where}.{key} = {v!r}: not a number") from None
    if not math.isfinite(x):
        raise BoardConfigError(f"{where}.{key} = {v!r}: not finite")
    if lo is not None and (x <= lo if strict_lo else x < lo):
        rel = ">" if strict_lo else ">="
        raise BoardConfigError(f"{where}.{key} = {v!r}: must be {rel} {lo}")
    if hi is not None and x > hi:
        raise BoardConfigError(f"{where}.{key} = {v!r}: must be <= {hi}")
    return x


def _pos(d: dict, key: str, where: str) -> float:
    return _num(d, key, where, lo=0.0, strict_lo=True)


def _vec(d: dict, key: str, where: str, n: int) -> tuple[float, ...]:
    v = _get(d, key, where)
    if not isinstance(v, list | tuple) or len(v) != n:
        raise BoardConfigError(f"{where}.{key} = {v!r}: expected a list of {n} numbers")
    try:
        out = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise BoardConfigError(f"{where}.{key} = {v!r}: expected numbers") from None
    if not all(math.isfinite(x) for x in out):
        raise BoardConfigError(f"{where}.{key} = {v!r}: not finite")
    return out


@dataclass(frozen=True)
class BoardArea:
    """The chequered board on the table: x ∈ [x_min, x_max], y ∈ [y_min, y_max] [m]."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    cell: float                 # [m] side of one chequerboard cell
    texture_px_per_m: float     # [px/m] resolution of the board texture
    colour_seed: int            # seed of the random cell colours
    marker_id: int              # ArUco id (DICT_4X4_50)
    marker_size: float          # [m] black square side
    marker_position: tuple[float, float]  # [m] marker centre

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        return (self.x_min + margin <= x <= self.x_max - margin
                and self.y_min + margin <= y <= self.y_max - margin)


@dataclass(frozen=True)
class CableConfig:
    """One bundle: an elastic rod fixed at its connector block, lying straight along `yaw`."""

    name: str
    poles: int
    length: float               # [m]
    diameter: float             # [m]
    mass: float                 # [kg] whole bundle
    bend_stiffness: float       # [N·m²] EI
    twist_stiffness: float      # [N·m²] GJ
    damping: float              # [N·m·s/rad] per joint
    armature: float             # [kg·m²] added rotor inertia per joint (numerical stability)
    segments: int
    rgb: tuple[float, float, float]
    connector_position: tuple[float, float]  # [m] where the bundle leaves its block
    connector_yaw: float        # [rad] direction the bundle leaves the block in
    connector_size: tuple[float, float, float]  # [m] block extent along, across, height


@dataclass(frozen=True)
class ClipConfig:
    """A U-channel clip with a chamfered mouth and two sprung lips closing it from above."""

    name: str
    position: tuple[float, float]  # [m] centre
    yaw: float                  # [rad] direction of the channel
    length: float               # [m] along the channel
    channel_width: float        # [m] between the inner walls
    channel_height: float       # [m] floor to the lips
    floor: float                # [m] thickness of the floor
    wall: float                 # [m] wall thickness
    chamfer: float              # [m] height of the 45° guide above the lips
    lip_thickness: float        # [m]
    lip_stiffness: float        # [N·m/rad] hinge spring of each lip
    lip_damping: float          # [N·m·s/rad]
    lip_preload: float          # [rad] spring pre-load pressing the closed lip on its stop
    lip_max_angle: float        # [rad] largest opening of a lip
    routing: tuple[str, ...]    # cables routed through this clip, in order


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
class BoardConfig:
    area: BoardArea
    cables: dict[str, CableConfig]
    clips: dict[str, ClipConfig]
    contact: ContactConfig
    fingers: FingersConfig
    sensor: SensorConfig
    top_camera: CameraConfig
    wrist_camera: CameraConfig

    def with_sensor(self, **changes: Any) -> BoardConfig:
        """A copy with sensor fields replaced (e.g. force_noise=0.0)."""
        return dataclasses.replace(self, sensor=dataclasses.replace(self.sensor, **changes))


def _area(d: dict) -> BoardArea:
    w = "board"
    a = BoardArea(
        x_min=_num(d, "x_min", w), x_max=_num(d, "x_max", w),
        y_min=_num(d, "y_min", w), y_max=_num(d, "y_max", w),
        cell=_pos(d, "cell", w), texture_px_per_m=_pos(d, "texture_px_per_m", w),
        colour_seed=int(_num(d, "colour_seed", w, lo=0)),
        marker_id=int(_num(d, "marker_id", w, lo=0, hi=49)),
        marker_size=_pos(d, "marker_size", w),
        marker_position=_vec(d, "marker_position", w, 2),  # type: ignore[arg-type]
    )
    if a.x_max <= a.x_min:
        raise BoardConfigError(f"board.x_max = {a.x_max}: must be > board.x_min = {a.x_min}")
    if a.y_max <= a.y_min:
        raise BoardConfigError(f"board.y_max = {a.y_max}: must be > board.y_min = {a.y_min}")
    if not a.contains(*a.marker_position, margin=0.6 * a.marker_size):
        raise BoardConfigError(f"board.marker_position = {list(a.marker_position)}: "
                               "marker off the board")
    return a


def _cable(name: str, d: dict, area: BoardArea) -> CableConfig:
    w = f"cables.{name}"
    rgb = _vec(d, "rgb", w, 3)
    if not all(0.0 <= c <= 1.0 for c in rgb):
        raise BoardConfigError(f"{w}.rgb = {list(rgb)}: components must lie in [0, 1]")
    c = CableConfig(
        name=name, poles=int(_num(d, "poles", w, lo=1)),
        length=_pos(d, "length", w), diameter=_pos(d, "diameter", w), mass=_pos(d, "mass", w),
        bend_stiffness=_pos(d, "bend_stiffness", w),
        twist_stiffness=_pos(d, "twist_stiffness", w),
        damping=_num(d, "damping", w, lo=0.0), armature=_num(d, "armature", w, lo=0.0),
        segments=int(_num(d, "segments", w, lo=4, hi=200)), rgb=rgb,  # type: ignore[arg-type]
        connector_position=_vec(d, "connector_position", w, 2),  # type: ignore[arg-type]
        connector_yaw=_num(d, "connector_yaw", w),
        connector_size=_vec(d, "connector_size", w, 3),  # type: ignore[arg-type]
    )
    if min(c.connector_size) <= 0:
        raise BoardConfigError(f"{w}.connector_size = {list(c.connector_size)}: must be > 0")
    if not area.contains(*c.connector_position):
        raise BoardConfigError(f"{w}.connector_position = {list(c.connector_position)}: "
                               "connector off the board")
    return c


def _clip(name: str, d: dict, area: BoardArea, cables: dict[str, CableConfig]) -> ClipConfig:
    w = f"clips.{name}"
    routing = _get(d, "routing", w)
    if not isinstance(routing, list) or not routing:
        raise BoardConfigError(f"{w}.routing = {routing!r}: expected a list of cable names")
    for r in routing:
        if r not in cables:
            raise BoardConfigError(f"{w}.routing: unknown cable name {r!r} "
                                   f"(known: {sorted(cables)})")
    c = ClipConfig(
        name=name, position=_vec(d, "position", w, 2), yaw=_num(d, "yaw", w),  # type: ignore
        length=_pos(d, "length", w), channel_width=_pos(d, "channel_width", w),
        channel_height=_pos(d, "channel_height", w), floor=_pos(d, "floor", w),
        wall=_pos(d, "wall", w), chamfer=_pos(d, "chamfer", w),
        lip_thickness=_pos(d, "lip_thickness", w), lip_stiffness=_pos(d, "lip_stiffness", w),
        lip_damping=_num(d, "lip_damping", w, lo=0.0),
        lip_preload=_num(d, "lip_preload", w, lo=0.0),
        lip_max_angle=_num(d, "lip_max_angle", w, lo=0.0, hi=math.pi / 2, strict_lo=True),
        routing=tuple(routing),
    )
    half = 0.5 * c.channel_width + c.wall + c.chamfer
    if not area.contains(*c.position, margin=half):
        raise BoardConfigError(f"{w}.position = {list(c.position)}: clip off the board")
    for r in routing:
        if cables[r].diameter >= c.channel_width:
            raise BoardConfigError(f"{w}.channel_width = {c.channel_width}: cable {r!r} of "
                                   f"diameter {cables[r].diameter} m does not fit")
    return c


def board_config_from_dict(raw: dict) -> BoardConfig:
    """Build and validate a BoardConfig from the parsed YAML mapping."""
    area = _area(_get(raw, "board", "board.yaml"))
    cables_raw = _get(raw, "cables", "board.yaml")
    if not isinstance(cables_raw, dict) or not cables_raw:
        raise BoardConfigError(f"cables = {cables_raw!r}: expected a mapping of cables")
    cables = {n: _cable(n, d, area) for n, d in cables_raw.items()}
    clips_raw = _get(raw, "clips", "board.yaml")
    if not isinstance(clips_raw, dict) or not clips_raw:
        raise BoardConfigError(f"clips = {clips_raw!r}: expected a mapping of clips")
    clips = {n: _clip(n, d, area, cables) for n, d in clips_raw.items()}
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
    return BoardConfig(area=area, cables=cables, clips=clips, contact=contact, fingers=fingers,
                       sensor=sensor, **cams)


def load_board_config(path: str | Path) -> BoardConfig:
    """Load and validate config/board.yaml; raises BoardConfigError naming key and value."""
    with open(path) as fh:
        raw = yaml.safe_load(fh)
    return board_config_from_dict(raw)


def default_board_yaml() -> Path:
    """Path of the package's config/board.yaml."""
    return Path(__file__).resolve().parents[3] / "config" / "board.yaml"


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
