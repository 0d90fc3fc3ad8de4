"""config/robot.yaml read once into harness_learning.robot.config.RobotConfig."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from harness_learning.robot.config import (
    DEFAULT_ROBOT_YAML,
    RobotConfig,
    default_robot_config,
    load_robot_config,
)

RAW = yaml.safe_load(DEFAULT_ROBOT_YAML.read_text())


def changed(section: str, key: str, value) -> dict:
    data = yaml.safe_load(yaml.safe_dump(RAW))
    if value is None:
        del data[section][key]
    else:
        data[section][key] = value
    return data


def test_every_section_is_typed_with_the_values_of_the_file() -> None:
    config = load_robot_config()
    assert config.source == str(DEFAULT_ROBOT_YAML)
    assert config.arm.base_frame == "panda_link0" and config.arm.tcp_frame == "tcp"
    assert config.arm.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert config.tool.d_sc == RAW["tool"]["d_sc"]
    assert config.tool.flange_to_sensor_yaw == RAW["tool"]["flange_to_sensor_yaw"]
    assert config.kinematics.cartesian_step == RAW["kinematics"]["cartesian_step"]
    assert config.kinematics.rest_posture == tuple(RAW["robot"]["ready_pose"])
    assert config.server.force_limit == RAW["server"]["force_limit"]
    assert config.server.d_sc == config.tool.d_sc
    np.testing.assert_array_equal(config.server.workspace_min, RAW["server"]["workspace"]["min"])
    assert config.planner.margin == RAW["planner"]["margin"]
    assert set(config.poses) == set(RAW["poses"])


def test_the_default_config_is_read_once() -> None:
    assert default_robot_config() is default_robot_config()


def test_ros_parameter_namespaces_with_other_keys_are_accepted() -> None:
    params = {**RAW, "board": "/tmp/board.yaml", "sensor_frame": "ft_sensor"}
    assert RobotConfig.from_dict(params, "~").tool == load_robot_config().tool


@pytest.mark.parametrize(("section", "key", "value", "message"), [
    ("tool", "ft_sensor_thickness", -0.01, r"tool\.ft_sensor_thickness must be > 0, got -0\.01"),
    ("tool", "d_sc", 0.2, r"tool\.d_sc = 0\.2 m is beyond the fingertips"),
    ("tool", "tcp_depth", "deep", r"tool\.tcp_depth must be a finite number, got 'deep'"),
    ("tool", "finger_length", None, r"tool\.finger_length is missing"),
    ("tool", "finger_lenght", 0.1, r"tool: unknown key 'finger_lenght'"),
    ("kinematics", "ik_restarts", 2.5, r"kinematics\.ik_restarts must be an integer >= 0, "
                                       r"got 2\.5"),
    ("robot", "ready_pose", [0.0] * 6, r"robot\.ready_pose must be a list of 7 angles"),
    ("robot", "joint_names", ["a"], r"robot\.joint_names must be a list of 7 names"),
    ("server", "force_limit", 0, r"server\.force_limit must be a finite number > 0, got 0"),
    ("planner", "velocity_scale", 2.0, r"planner\.velocity_scale = 2\.0 must be <= 1"),
])
def test_a_bad_value_is_refused_naming_file_key_and_value(tmp_path: Path, section, key, value,
                                                          message) -> None:
    bad = tmp_path / "robot.yaml"
    bad.write_text(yaml.safe_dump(changed(section, key, value)))
    with pytest.raises(ValueError, match=message) as error:
        load_robot_config(bad)
    assert str(bad) in str(error.value)


def test_a_missing_section_is_named() -> None:
    data = {k: v for k, v in RAW.items() if k != "kinematics"}
    with pytest.raises(ValueError, match="x.yaml: section 'kinematics' is missing"):
        RobotConfig.from_dict(data, "x.yaml")
    with pytest.raises(ValueError, match="x.yaml: expected a mapping at the top level"):
        RobotConfig.from_dict(["robot"], "x.yaml")
