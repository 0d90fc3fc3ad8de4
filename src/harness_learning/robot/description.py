"""The Panda robot description (URDF) and the kinematics built from it.

`urdf_xml()` fills the template ``urdf/panda.urdf.in`` with the tool offsets of the robot
config (:class:`harness_learning.robot.config.RobotConfig`, ``tool:`` of config/robot.yaml,
metres and radians); `panda_kinematics()` builds the C++ ``harness_learning.core.PandaKinematics``
on that URDF with its ``kinematics:`` section. Frames: ``panda_link0`` is the robot base,
``ft_sensor`` the F/T sensor origin (z along the fingers), ``tcp`` the grip point at
``tcp_depth`` along the sensor z axis.
"""

from __future__ import annotations

import argparse
import string
import sys
from pathlib import Path

from harness_learning.robot.config import RobotConfig, default_robot_config, load_robot_config

PACKAGE_ROOT = Path(__file__).resolve().parents[3]
URDF_TEMPLATE = PACKAGE_ROOT / "urdf" / "panda.urdf.in"


def urdf_xml(robot: RobotConfig | None = None) -> str:
    """The Panda URDF text with the tool offsets of `robot` (default: config/robot.yaml)."""
    tool = (robot or default_robot_config()).tool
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


def panda_kinematics(robot: RobotConfig | None = None, tip_link: str = "tcp"):
    """`core.PandaKinematics` from the robot's base frame to `tip_link`, configured by the
    ``kinematics:`` section of `robot` (default: config/robot.yaml)."""
    from harness_learning import core

    robot = robot or default_robot_config()
    cfg = robot.kinematics
    return core.PandaKinematics(
        urdf_xml(robot),
        base_link=robot.arm.base_frame,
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
    text = urdf_xml(load_robot_config(args.robot_yaml))
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
