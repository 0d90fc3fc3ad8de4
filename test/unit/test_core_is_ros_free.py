"""The algorithm never imports rospy: only harness_learning.ros and nodes/ may."""

import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "harness_learning"
ROS_IMPORT = re.compile(r"^\s*(import|from)\s+(rospy|actionlib|tf2_ros|cv_bridge)\b", re.M)


def test_no_module_outside_ros_imports_rospy() -> None:
    offenders = [
        str(p.relative_to(PACKAGE))
        for p in PACKAGE.rglob("*.py")
        if "ros" not in p.relative_to(PACKAGE).parts[:1] and ROS_IMPORT.search(p.read_text())
    ]
    assert offenders == []
