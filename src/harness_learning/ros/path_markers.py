"""The paths of a learning run as an rviz MarkerArray (/harness/paths).

One LINE_STRIP per path, in the base frame (panda_link0): the initial path red, every explored
path grey, the best path so far green and a little thicker, drawn last so it stays on top.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

RED = ColorRGBA(0.85, 0.1, 0.1, 1.0)
GREY = ColorRGBA(0.6, 0.6, 0.6, 0.5)
GREEN = ColorRGBA(0.1, 0.8, 0.2, 1.0)
LINE_WIDTH = 0.002  # [m]
BEST_LINE_WIDTH = 0.004  # [m]


def line_strip(
    positions: np.ndarray, ns: str, marker_id: int, color: ColorRGBA, width: float, frame: str
) -> Marker:
    """A LINE_STRIP through `positions` (M, 3) [m] in `frame`."""
    points = np.asarray(positions, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"marker {ns}/{marker_id}: positions must be (M, 3), got {points.shape}")
    marker = Marker()
    marker.header.frame_id = frame
    marker.ns = ns
    marker.id = marker_id
    marker.type = Marker.LINE_STRIP
    marker.action = Marker.ADD
    marker.pose.orientation.w = 1.0
    marker.scale.x = width
    marker.color = color
    marker.points = [Point(float(x), float(y), float(z)) for x, y, z in points]
    return marker


def paths_marker_array(
    initial: np.ndarray,
    explored: Sequence[np.ndarray],
    best: np.ndarray | None,
    frame: str = "panda_link0",
) -> MarkerArray:
    """Markers for the initial (red), explored (grey) and best (green) paths, positions [m]."""
    markers = [line_strip(initial, "initial", 0, RED, LINE_WIDTH, frame)]
    markers += [
        line_strip(p, "explored", i, GREY, LINE_WIDTH, frame) for i, p in enumerate(explored)
    ]
    if best is not None:
        markers.append(line_strip(best, "best", 0, GREEN, BEST_LINE_WIDTH, frame))
    return MarkerArray(markers=markers)
