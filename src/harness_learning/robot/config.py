"""The robot configuration (config/robot.yaml), read once into typed sections.

Sections: ``robot`` (:class:`ArmConfig`), ``tool`` (:class:`ToolConfig`), ``kinematics``
(:class:`KinematicsConfig`), ``server`` (the learning server's
:class:`harness_learning.execution.server_config.ServerConfig`, which also takes the robot, tool and
kinematics keys it needs), ``planner`` with ``poses`` (the transit planner's
:class:`harness_learning.robot.transit.TransitConfig`). Every consumer — the learning server, the
transit planner, the URDF and the kinematics, the simulated world and its runner, the ideal
robot — takes the one :class:`RobotConfig`; nothing else parses robot.yaml.

Units: m, rad, s, N. Frames: panda_link0 is the robot base; the tool offsets are along the
flange / F/T sensor z axis. Errors name the file, the key and the value.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from harness_learning.common.quoting import quote_repr
from harness_learning.execution.server_config import ServerConfig
from harness_learning.robot.transit import NamedPose, TransitConfig

__all__ = [
    "DEFAULT_ROBOT_YAML",
    "ArmConfig",
    "KinematicsConfig",
    "RobotConfig",
    "ToolConfig",
    "default_robot_config",
    "load_robot_config",
]

DEFAULT_ROBOT_YAML = Path(__file__).resolve().parents[3] / "config" / "robot.yaml"


def _section(data: dict[str, Any], name: str, keys: tuple[str, ...], source: str
             ) -> dict[str, Any]:
    section = data.get(name)
    if not isinstance(section, dict):
        raise ValueError(f"{source}: section '{name}' is missing or not a mapping, "
                         f"got {quote_repr(section)}")
    unknown = sorted(set(section) - set(keys))
    if unknown:
        raise ValueError(f"{source}: {name}: unknown key {unknown[0]!r} (known: {', '.join(keys)})")
    return section


def _number(section: dict[str, Any], key: str, where: str, *, positive: bool = False) -> float:
    if key not in section:
        raise ValueError(f"{where}.{key} is missing")
    value = section[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{where}.{key} must be a finite number, got {quote_repr(value)}")
    if positive and value <= 0:
        raise ValueError(f"{where}.{key} must be > 0, got {value!r}")
    return float(value)


def _count(section: dict[str, Any], key: str, where: str) -> int:
    value = section.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{where}.{key} must be an integer >= 0, got {quote_repr(value)}")
    return value


@dataclass(frozen=True)
class ArmConfig:
    """``robot:`` — base_frame: the robot base, frame of every path; tcp_frame: the TCP link;
    joint_names: the 7 arm joints in command order; ready_pose (7,) [rad]: start and rest
    posture."""

    base_frame: str
    tcp_frame: str
    joint_names: tuple[str, ...]
    ready_pose: tuple[float, ...]

    KEYS = ("base_frame", "tcp_frame", "joint_names", "ready_pose")

    @classmethod
    def from_dict(cls, section: dict[str, Any], where: str) -> ArmConfig:
        frames = {}
        for key in ("base_frame", "tcp_frame"):
            value = section.get(key)
            if not isinstance(value, str) or not value:
                raise ValueError(f"{where}.{key} must be a frame name, got {quote_repr(value)}")
            frames[key] = value
        names = section.get("joint_names")
        if (not isinstance(names, list) or len(names) != 7
                or not all(isinstance(n, str) and n for n in names)):
            raise ValueError(f"{where}.joint_names must be a list of 7 names, "
                             f"got {quote_repr(names)}")
        ready = section.get("ready_pose")
        if not isinstance(ready, list) or len(ready) != 7:
            raise ValueError(f"{where}.ready_pose must be a list of 7 angles [rad], "
                             f"got {quote_repr(ready)}")
        pose = tuple(_number({"ready_pose": v}, "ready_pose", where) for v in ready)
        return cls(frames["base_frame"], frames["tcp_frame"], tuple(names), pose)


@dataclass(frozen=True)
class ToolConfig:
    """``tool:`` — the tool mounted on the flange, every offset along the sensor z axis.

    ft_sensor_thickness [m]: flange face to the sensor origin along flange z.
    finger_length [m]: sensor origin to the fingertips.
    tcp_depth [m]: sensor origin to the TCP (grip point).
    d_sc [m]: sensor origin to the finger–cable contact (DESIGN §6), at most finger_length.
    flange_to_sensor_yaw [rad]: sensor frame rotation about flange z.
    """

    ft_sensor_thickness: float
    finger_length: float
    tcp_depth: float
    d_sc: float
    flange_to_sensor_yaw: float

    KEYS = ("ft_sensor_thickness", "finger_length", "tcp_depth", "d_sc", "flange_to_sensor_yaw")

    @classmethod
    def from_dict(cls, section: dict[str, Any], where: str) -> ToolConfig:
        tool = cls(*(_number(section, key, where, positive=key != "flange_to_sensor_yaw")
                     for key in cls.KEYS))
        if tool.d_sc > tool.finger_length:
            raise ValueError(f"{where}.d_sc = {tool.d_sc} m is beyond the fingertips "
                             f"({where}.finger_length = {tool.finger_length} m)")
        return tool


@dataclass(frozen=True)
class KinematicsConfig:
    """``kinematics:`` — IK and interpolation settings, and the rest posture.

    cartesian_step [m], angular_step [rad], max_joint_step [rad], ik_restarts [-],
    ik_position_tolerance [m], ik_orientation_tolerance [rad], rest_posture_weight [-],
    rest_posture (7,) [rad] (``robot.ready_pose``), ik_time_limit [s] wall-clock budget of one
    IK solve (optional key, default 0.005 s).
    """

    cartesian_step: float
    angular_step: float
    max_joint_step: float
    ik_restarts: int
    ik_position_tolerance: float
    ik_orientation_tolerance: float
    rest_posture_weight: float
    rest_posture: tuple[float, ...]
    ik_time_limit: float = 0.005

    KEYS = ("cartesian_step", "angular_step", "max_joint_step", "ik_restarts",
            "ik_position_tolerance", "ik_orientation_tolerance", "rest_posture_weight",
            "ik_time_limit")

    @classmethod
    def from_dict(cls, section: dict[str, Any], where: str, rest_posture: tuple[float, ...]
                  ) -> KinematicsConfig:
        weight = _number(section, "rest_posture_weight", where)
        if weight < 0:
            raise ValueError(f"{where}.rest_posture_weight must be >= 0, got {weight!r}")
        return cls(
            cartesian_step=_number(section, "cartesian_step", where, positive=True),
            angular_step=_number(section, "angular_step", where, positive=True),
            max_joint_step=_number(section, "max_joint_step", where, positive=True),
            ik_restarts=_count(section, "ik_restarts", where),
            ik_position_tolerance=_number(section, "ik_position_tolerance", where,
                                          positive=True),
            ik_orientation_tolerance=_number(section, "ik_orientation_tolerance", where,
                                             positive=True),
            rest_posture_weight=weight,
            rest_posture=rest_posture,
            ik_time_limit=_number({"ik_time_limit": 0.005, **section}, "ik_time_limit", where,
                                  positive=True),
        )


@dataclass(frozen=True)
class RobotConfig:
    """All of robot.yaml, validated; ``source`` names where it came from (file or parameters)."""

    arm: ArmConfig
    tool: ToolConfig
    kinematics: KinematicsConfig
    server: ServerConfig
    planner: TransitConfig
    source: str = "robot.yaml"

    @property
    def poses(self) -> dict[str, NamedPose]:
        """The named transit targets of ``poses:``."""
        return self.planner.poses

    @classmethod
    def from_dict(cls, data: Any, source: str = "robot.yaml") -> RobotConfig:
        """Validate a parsed robot.yaml mapping (or a ROS parameter namespace holding its keys;
        other top-level keys are ignored). ValueError names the source, the key and the value."""
        if not isinstance(data, dict):
            raise ValueError(f"{source}: expected a mapping at the top level, "
                             f"got {quote_repr(data)}")
        arm = ArmConfig.from_dict(_section(data, "robot", ArmConfig.KEYS, source),
                                  f"{source}: robot")
        tool = ToolConfig.from_dict(_section(data, "tool", ToolConfig.KEYS, source),
                                    f"{source}: tool")
        kinematics = KinematicsConfig.from_dict(
            _section(data, "kinematics", KinematicsConfig.KEYS, source), f"{source}: kinematics",
            arm.ready_pose)
        try:
            server = ServerConfig.from_dict(data)
            planner = TransitConfig.from_dict(data)
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"{source}: {error}") from error
        return cls(arm, tool, kinematics, server, planner, source)


def load_robot_config(path: str | Path | None = None) -> RobotConfig:
    """Read and validate robot.yaml (default: the package's config/robot.yaml)."""
    filename = Path(path) if path is not None else DEFAULT_ROBOT_YAML
    with open(filename, encoding="utf-8") as stream:
        data = yaml.safe_load(stream)
    return RobotConfig.from_dict(data, str(filename))


@functools.lru_cache(maxsize=1)
def default_robot_config() -> RobotConfig:
    """The package's config/robot.yaml, read once per process."""
    return load_robot_config(DEFAULT_ROBOT_YAML)
