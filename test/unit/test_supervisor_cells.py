"""What the cells read from an ExecutePath result (real messages, no ROS master)."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Wrench
from harness_learning.msg import ExecutePathResult

from harness_learning.ros.cells import measured_times, result_extras


def _result(times, duration=4.0):
    result = ExecutePathResult(success=True, forces=[1.0] * 10, duration=duration)
    result.waypoint_times = list(times)
    return result


def test_measured_times_one_per_point_are_kept():
    np.testing.assert_allclose(measured_times(_result([0.0, 1.5, 4.0]), 3), [0.0, 1.5, 4.0])


def test_times_just_outside_the_trajectory_are_put_at_its_ends():
    np.testing.assert_allclose(measured_times(_result([-0.036, 2.0, 4.01]), 3), [0.0, 2.0, 4.0])


def test_unusable_times_are_ignored_and_the_length_estimate_is_used():
    assert measured_times(_result([]), 3) is None
    assert measured_times(_result([0.0, 4.0]), 3) is None
    assert measured_times(_result([0.0, float("nan"), 4.0]), 3) is None
    assert measured_times(_result([0.0, 1.0, 2.0], duration=0.0), 3) is None


def test_the_tare_bias_is_recorded_as_force_and_torque():
    result = _result([0.0, 2.0, 4.0])
    result.bias = Wrench()
    result.bias.force.z, result.bias.torque.x = -0.25, 0.01
    times, extra = result_extras(result, 3)
    assert extra == {"bias": {"force": [0.0, 0.0, -0.25], "torque": [0.01, 0.0, 0.0]}}
    np.testing.assert_allclose(times, [0.0, 2.0, 4.0])
