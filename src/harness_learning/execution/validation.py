"""A path goal checked before anything moves: every field named with its value on refusal.

Frames: every position handed on is in the robot base (``panda_link0``); quaternions are
(x, y, z, w). Units: m, m/s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from harness_learning.common.quoting import quote
from harness_learning.common.rotations import matrix_to_quaternion, quaternion_multiply
from harness_learning.execution.server_config import ServerConfig

QUATERNION_TOLERANCE = 1e-3  # largest accepted | |q| - 1 | of a path orientation
WRENCH_COMPONENTS = ("force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z")


class GoalError(ValueError):
    """A goal that cannot be executed; the text names the field, index and value."""


def tf2_frame(name: str) -> str:
    """The tf2 name of a frame: a tf1-style leading slash ('/panda_link0') dropped."""
    return name.lstrip("/")


def nonfinite_component(values: np.ndarray, labels: tuple[str, ...] | list[str]) -> str | None:
    """'label = value' of the first non-finite entry of values, or None when all are finite."""
    numbers = np.asarray(values, dtype=float).reshape(-1).tolist()
    if math.isfinite(sum(numbers)):  # the common case, fast (an overflowing sum looks below)
        return None
    for label, value in zip(labels, numbers, strict=True):
        if not math.isfinite(value):
            return f"{label} = {value}"
    return None


@dataclass(frozen=True)
class PathRequest:
    """A tool path as the action goal gives it, before validation."""

    frame: str  # frame of the positions (header.frame_id)
    positions: np.ndarray  # (M, 3) [m] TCP positions in frame
    orientation: np.ndarray  # (4,) TCP orientation x, y, z, w in frame
    speed: float  # [m/s] TCP speed along the path
    name: str = ""


def validate_path(request: PathRequest, config: ServerConfig,
                  lookup: Callable[[str], np.ndarray] | None = None) -> PathRequest:
    """Checks a goal and returns it in the base frame; raises GoalError naming the input.

    lookup(frame) returns the (4, 4) transform T_base_frame or raises LookupError with the
    reason; it is called only for a frame other than the base (None: only the base is known).
    Checks, in order: 2 ... max_waypoints waypoints, finite numbers, 0 < speed <= max_speed,
    unit orientation quaternion (within 1e-3), frame known (a tf1-style leading slash is
    dropped), every waypoint in the workspace, and path length / speed <= max_duration.
    """
    positions = _checked_positions(request.positions, config.max_waypoints)
    quat = np.asarray(request.orientation, dtype=float).reshape(-1)
    if quat.shape != (4,):
        raise GoalError(f"path.orientation has {quat.size} components; 4 (x, y, z, w) needed")
    for axis, value in zip("xyzw", quat, strict=True):
        if not math.isfinite(value):
            raise GoalError(f"path.orientation.{axis} is {value}; it must be finite")
    speed = float(request.speed)
    if not math.isfinite(speed) or speed <= 0.0 or speed > config.max_speed:
        raise GoalError(f"path.speed is {speed} m/s; it must be > 0 and <= max_speed "
                        f"{config.max_speed} m/s")
    norm = float(np.linalg.norm(quat))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise GoalError(f"path.orientation (x, y, z, w) = ({', '.join(f'{v:g}' for v in quat)}) "
                        f"has norm {norm:.6f}; a unit quaternion (within "
                        f"{QUATERNION_TOLERANCE:g}) is needed")
    quat = quat / norm
    frame = tf2_frame(request.frame)
    if frame != tf2_frame(config.base_frame):
        transform = _frame_transform(request.frame, config.base_frame, lookup)
        positions = positions @ transform[:3, :3].T + transform[:3, 3]
        quat = quaternion_multiply(matrix_to_quaternion(transform[:3, :3]), quat)
    _check_workspace(positions, config)
    length = float(np.sum(np.linalg.norm(np.diff(positions, axis=0), axis=1)))
    shortest = length / speed  # [s] at least; inf when the quotient overflows
    if not shortest <= config.max_duration:
        raise GoalError(f"path.speed is {speed:g} m/s: the path's {length:.4f} m take at least "
                        f"{shortest:.4g} s > max_duration {config.max_duration:g} s")
    return PathRequest(frame=config.base_frame, positions=positions, orientation=quat,
                       speed=speed, name=request.name)


def _checked_positions(raw: np.ndarray, max_waypoints: int) -> np.ndarray:
    """(M, 3) [m] waypoint positions, 2 <= M <= max_waypoints, all finite, else GoalError."""
    positions = np.asarray(raw, dtype=float).reshape(-1, 3)
    count = positions.shape[0]
    if count < 2:
        raise GoalError(f"path.waypoints has {count} point(s); at least 2 are needed")
    if count > max_waypoints:
        raise GoalError(f"path.waypoints has {count} points; at most max_waypoints "
                        f"{max_waypoints} are accepted")
    for index, point in enumerate(positions):
        for axis, value in zip("xyz", point, strict=True):
            if not math.isfinite(value):
                raise GoalError(f"path.waypoints[{index}].position.{axis} is {value}; "
                                "every coordinate must be finite")
    return positions


def _frame_transform(frame: str, base_frame: str,
                     lookup: Callable[[str], np.ndarray] | None) -> np.ndarray:
    """(4, 4) T_base_frame of a path frame other than the base, else GoalError."""
    if not tf2_frame(frame):
        raise GoalError(f"path.header.frame_id is empty ('{quote(frame)}'); name the frame of "
                        f"the positions (e.g. {base_frame})")
    try:
        if lookup is None:
            raise LookupError("no transform source")
        transform = np.asarray(lookup(tf2_frame(frame)), dtype=float).reshape(4, 4)
    except LookupError as error:
        raise GoalError(f"path.header.frame_id '{quote(frame)}' is unknown: no transform "
                        f"to {base_frame} ({quote(error)})") from error
    if not np.all(np.isfinite(transform)):
        raise GoalError(f"path.header.frame_id '{quote(frame)}': its transform to "
                        f"{base_frame} is not finite")
    return transform


def _metres(value: float) -> str:
    """value [m] with 4 decimals, or 4 significant digits when huge (no 300-digit text)."""
    return f"{value:.4f}" if abs(value) < 1e6 else f"{value:.4g}"


def _check_workspace(positions: np.ndarray, config: ServerConfig) -> None:
    """GoalError naming the first waypoint coordinate outside the workspace box."""
    for index, point in enumerate(positions):
        for axis, value, lo, hi in zip("xyz", point, config.workspace_min,
                                       config.workspace_max, strict=True):
            if not lo <= value <= hi:
                raise GoalError(
                    f"path.waypoints[{index}].position.{axis} = {_metres(value)} m (in "
                    f"{config.base_frame}) is outside the workspace [{lo:g}, {hi:g}] m")


