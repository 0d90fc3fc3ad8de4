"""The robot-side gripper adapter: config validation, and no franka_ros needed to import it."""

import sys

import pytest

from harness_learning.ros import gripper_adapter
from harness_learning.ros.gripper_adapter import GripperConfig


def test_module_imports_without_franka_gripper():
    assert hasattr(gripper_adapter, "GripperAdapter")
    assert "franka_gripper.msg" not in sys.modules


def test_defaults_are_valid_and_bad_values_name_the_key():
    GripperConfig()
    with pytest.raises(ValueError, match=r"grasp_force = 200.0 must be in \[1.0, 70.0\]"):
        GripperConfig(grasp_force=200.0)
    with pytest.raises(ValueError, match="open_width = 0.002 m must exceed grasp_width"):
        GripperConfig(open_width=0.002)


def test_missing_franka_ros_gives_a_clear_error(monkeypatch):
    def no_module(name):
        raise ImportError(f"No module named {name!r}")

    monkeypatch.setattr(gripper_adapter.importlib, "import_module", no_module)
    with pytest.raises(RuntimeError, match="needs franka_ros' franka_gripper messages"):
        gripper_adapter._franka_gripper_msg()
