"""/harness/paths markers: initial red, explored grey, best green, LINE_STRIPs in the base."""

import numpy as np
import pytest
from visualization_msgs.msg import Marker

from harness_learning.ros.path_markers import paths_marker_array


def _path(offset):
    return np.array([[0.4, 0.2, 0.03], [0.5, 0.1, 0.08], [0.55, -0.05, 0.02]]) + offset


def test_marker_array_colours_initial_explored_and_best():
    array = paths_marker_array(_path(0.0), [_path(0.01), _path(0.02)], _path(0.03))
    ns = [(m.ns, m.id) for m in array.markers]
    assert ns == [("initial", 0), ("explored", 0), ("explored", 1), ("best", 0)]
    initial, best = array.markers[0], array.markers[-1]
    assert (initial.color.r, initial.color.g) == pytest.approx((0.85, 0.1))
    assert best.color.g > best.color.r
    grey = array.markers[1].color
    assert grey.r == grey.g == grey.b
    for m in array.markers:
        assert m.type == Marker.LINE_STRIP
        assert m.header.frame_id == "panda_link0"
        assert len(m.points) == 3
    assert best.points[1].y == pytest.approx(0.13)


def test_no_best_marker_before_a_successful_trial():
    array = paths_marker_array(_path(0.0), [], None)
    assert [m.ns for m in array.markers] == ["initial"]


def test_bad_positions_name_the_marker_and_shape():
    with pytest.raises(ValueError, match=r"explored/0: positions must be \(M, 3\), got \(3, 2\)"):
        paths_marker_array(_path(0.0), [np.zeros((3, 2))], None)
