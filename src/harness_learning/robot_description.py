"""The Panda robot description (URDF) and the kinematics built from it.

`urdf_xml()` fills the template ``urdf/panda.urdf.in`` with the tool offsets of
``config/robot.yaml`` (``tool:`` keys, metres and radians); `panda_kinematics()` builds the
C++ ``harness_learning.core.PandaKinematics`` on that URDF with the ``kinematics:`` keys.
Frames: ``panda_link0`` is the robot base, ``ft_sensor`` the F/T sensor origin (z along the
fingers), ``tcp`` the grip point at ``tcp_depth`` along the sensor z axis.
"""

from __future__ import annotations

import argparse
import math
import string
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

PACKAGE_ROOT = Path(__file__).resolve().parents[2]
URDF_TEMPLATE = PACKAGE_ROOT / "urdf" / "panda.urdf.in"
DEFAULT_ROBOT_YAML = PACKAGE_ROOT / "config" / "robot.yaml"


def _number(section: dict[str, Any], key: str, where: str, *, positive: bool = False) -> float:
    if key not in section:
        raise ValueError(f"{where}.{key} is missing")
    value = section[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{where}.{key} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{where}.{key} must be > 0, got {value!r}")
    return float(value)


def _load(robot_yaml: str | Path | None) -> tuple[dict[str, Any], str]:
    path = Path(robot_yaml) if robot_yaml is not None else DEFAULT_ROBOT_YAML
    with open(path, encoding="utf-8") as f:
        data = yaml.safe_load(f)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level")
    return data, str(path)


def _section(data: dict[str, Any], name: str, where: str) -> dict[str, Any]:
    section = data.get(name)
    if not isinstance(section, dict):
        raise ValueError(f"{where}: section '{name}' is missing or not a mapping")
    return section


@dataclass(frozen=True)
class ToolConfig:
    """Offsets of the tool mounted on the flange (``tool:`` in robot.yaml).

    ft_sensor_thickness [m]: flange face to the sensor origin along flange z.
    finger_length [m]: sensor origin to the fingertips along sensor z.
    tcp_depth [m]: sensor origin to the TCP along sensor z.
    d_sc [m]: sensor origin to the finger-cable contact along sensor z (DESIGN §6).
    flange_to_sensor_yaw [rad]: sensor frame rotation about flange z.
    """

    ft_sensor_thickness: float
    finger_length: float
    tcp_depth: float
    d_sc: float
    flange_to_sensor_yaw: float

    @staticmethod
    def from_yaml(robot_yaml: str | Path | None = None) -> ToolConfig:
        data, path = _load(robot_yaml)
        where = f"{path}: tool"
        tool = _section(data, "tool", path)
        return ToolConfig(
            ft_sensor_thickness=_number(tool, "ft_sensor_thickness", where, positive=True),
            finger_length=_number(tool, "finger_length", where, positive=True),
            tcp_depth=_number(tool, "tcp_depth", where, positive=True),
            d_sc=_number(tool, "d_sc", where, positive=True),
            flange_to_sensor_yaw=_number(tool, "flange_to_sensor_yaw", where),
        )


@dataclass(frozen=True)
class KinematicsConfig:
    """IK and interpolation settings (``kinematics:`` in robot.yaml) and the rest posture.

    cartesian_step [m], angular_step [rad], max_joint_step [rad], ik_restarts [-],
    ik_position_tolerance [m],
    ik_orientation_tolerance [rad], ik_time_limit [s] (wall clock of one IK solve),
    rest_posture_weight [-], rest_posture (7,) [rad] (``robot.ready_pose``).
    """

    cartesian_step: float
    angular_step: float
    max_joint_step: float
    ik_restarts: int
    ik_position_tolerance: float
    ik_orientation_tolerance: float
    ik_time_limit: float
    rest_posture_weight: float
    rest_posture: tuple[float, ...]

    @staticmethod
    def from_yaml(robot_yaml: str | Path | None = None) -> KinematicsConfig:
        data, path = _load(robot_yaml)
        kin = _section(data, "kinematics", path)
        where = f"{path}: kinematics"
        restarts = kin.get("ik_restarts")
        if isinstance(restarts, bool) or not isinstance(restarts, int) or restarts < 0:
            raise ValueError(f"{where}.ik_restarts must be an integer >= 0, got {restarts!r}")
        weight = _number(kin, "rest_posture_weight", where)
        if weight < 0:
            raise ValueError(f"{where}.rest_posture_weight must be >= 0, got {weight!r}")
        ready = _section(data, "robot", path).get("ready_pose")
        if not isinstance(ready, list) or len(ready) != 7:
            raise ValueError(f"{path}: robot.ready_pose must be a list of 7 angles, got {ready!r}")
        rest = tuple(_number({"v": v}, "v", f"{path}: robot.ready_pose") for v in ready)
        return KinematicsConfig(
            cartesian_step=_number(kin, "cartesian_step", where, positive=True),
            angular_step=_number(kin, "angular_step", where, positive=True),
            max_joint_step=_number(kin, "max_joint_step", where, positive=True),
            ik_restarts=restarts,
            ik_position_tolerance=_number(kin, "ik_position_tolerance", where, positive=True),
            ik_orientation_tolerance=_number(kin, "ik_orientation_tolerance", where, positive=True),
            ik_time_limit=_number(kin, "ik_time_limit", where, positive=True),
            rest_posture_weight=weight,
            rest_posture=rest,
        )


def urdf_xml(robot_yaml: str | Path | None = None) -> str:
    """The Panda URDF text with the tool offsets of `robot_yaml` (default config/robot.yaml)."""
    tool = ToolConfig.from_yaml(robot_yaml)
    values = {
        "ft_sensor_thickness": tool.ft_sensor_thickness,
        "sensor_visual_z": -0.5 * tool.ft_sensor_thickness,
        "flange_to_sensor_yaw": tool.flange_to_sensor_yaw,
        "finger_length": tool.finger_length,
        "finger_visual_z": 0.5 * tool.finger_length,
        "tcp_depth": tool.tcp_depth,
    }
    template = string.Template(URDF_TEMPLATE.read_text(encoding="utf-8"))
    return template.substitute({k: repr(v) for k, v in values.items()})


def panda_kinematics(robot_yaml: str | Path | None = None, tip_link: str = "tcp"):
    """`core.PandaKinematics` from base ``panda_link0`` to `tip_link`, configured by robot.yaml."""
    from harness_learning import core

    cfg = KinematicsConfig.from_yaml(robot_yaml)
    return core.PandaKinematics(
        urdf_xml(robot_yaml),
        base_link="panda_link0",
        tip_link=tip_link,
        rest_posture=list(cfg.rest_posture),
        restarts=cfg.ik_restarts,
        position_tolerance=cfg.ik_position_tolerance,
        orientation_tolerance=cfg.ik_orientation_tolerance,
        time_limit=cfg.ik_time_limit,
        rest_posture_weight=cfg.rest_posture_weight,
        cartesian_step=cfg.cartesian_step,
        angular_step=cfg.angular_step,
        max_joint_step=cfg.max_joint_step,
    )


def main(argv: list[str] | None = None) -> int:
    """Print (or write with -o) the URDF; used by launch files as the robot_description."""
    parser = argparse.ArgumentParser(description="Print the Panda URDF of harness_learning.")
    parser.add_argument(
        "--robot-yaml", default=None, help="robot config (default config/robot.yaml)"
    )
    parser.add_argument("-o", "--output", default=None, help="write to this file instead of stdout")
    # roslaunch may append __name:=... style arguments; ignore them.
    args, _ = parser.parse_known_args(argv)
    text = urdf_xml(args.robot_yaml)
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
