"""Path execution without ROS: server config, goal validation, planning, force recording.

The learning server (``harness_learning.ros.learning_server``) is a thin adapter around
these functions. Frames: every position handed to the planner is in the robot base
(``panda_link0``); quaternions are (x, y, z, w). Units: m, rad, s, N.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

QUATERNION_TOLERANCE = 1e-3  # largest accepted | |q| - 1 | of a path orientation


class GoalError(ValueError):
    """A goal that cannot be executed; the text names the field, index and value."""


def _require(mapping: dict[str, Any], key: str, where: str) -> Any:
    if key not in mapping:
        raise ValueError(f"{where}.{key} is missing")
    return mapping[key]


def _positive(value: Any, name: str) -> float:
    number = float(value)
    if not math.isfinite(number) or number <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return number


@dataclass(frozen=True)
class ServerConfig:
    """The learning server's parameters (``server:``, ``tool:``, ``robot:`` of robot.yaml)."""

    base_frame: str  # robot base, frame of the workspace box
    tip_frame: str  # TCP link planned for
    joint_names: tuple[str, ...]  # panda_joint1..7, command and joint-state order
    d_sc: float  # [m] sensor origin to finger-cable contact (DESIGN §6)
    cartesian_step: float  # [m] spacing of interpolated TCP points
    n_r: int  # forces are resampled to this many values (DESIGN §7)
    command_topic: str  # JointTrajectory command topic
    max_speed: float  # [m/s] largest accepted path speed
    workspace_min: np.ndarray  # (3,) [m] in base_frame
    workspace_max: np.ndarray  # (3,) [m] in base_frame
    force_limit: float  # [N] contact force that stops the arm
    sensor_timeout: float  # [s] longest wrench gap while moving
    joint_state_timeout: float  # [s] longest joint-state gap while moving
    joint_tolerance: float  # [rad] final joint error counted as reached
    settle_time: float  # [s] added to the trajectory duration before a timeout
    feedback_rate: float  # [Hz] action feedback rate
    monitor_rate: float  # [Hz] rate of the execution monitor loop
    hold_time: float  # [s] time_from_start of the single hold point
    tf_timeout: float  # [s] wait for a path frame's transform to the base

    @classmethod
    def from_dict(cls, cfg: dict[str, Any]) -> ServerConfig:
        """Builds and validates the config from the parsed robot.yaml mapping."""
        robot = _require(cfg, "robot", "robot.yaml")
        tool = _require(cfg, "tool", "robot.yaml")
        server = _require(cfg, "server", "robot.yaml")
        kin = cfg.get("kinematics", {})
        workspace = _require(server, "workspace", "server")
        lo = np.asarray(_require(workspace, "min", "server.workspace"), dtype=float)
        hi = np.asarray(_require(workspace, "max", "server.workspace"), dtype=float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(lo < hi):
            raise ValueError(f"server.workspace needs min < max, 3 values each; got {lo}, {hi}")
        names = tuple(str(n) for n in _require(robot, "joint_names", "robot"))
        if len(names) != 7:
            raise ValueError(f"robot.joint_names needs 7 names, got {list(names)}")
        n_r = int(_require(server, "n_r", "server"))
        if n_r < 2:
            raise ValueError(f"server.n_r must be >= 2, got {n_r}")

        def pos(section: dict[str, Any], key: str, where: str, default: Any = None) -> float:
            if default is None:
                value = _require(section, key, where)
            else:
                value = section.get(key, default)
            return _positive(value, f"{where}.{key}")

        return cls(
            base_frame=str(_require(robot, "base_frame", "robot")),
            tip_frame=str(_require(robot, "tcp_frame", "robot")),
            joint_names=names,
            d_sc=pos(tool, "d_sc", "tool"),
            cartesian_step=pos(kin, "cartesian_step", "kinematics", 0.005),
            n_r=n_r,
            command_topic=str(_require(server, "command_topic", "server")),
            max_speed=pos(server, "max_speed", "server"),
            workspace_min=lo,
            workspace_max=hi,
            force_limit=pos(server, "force_limit", "server"),
            sensor_timeout=pos(server, "sensor_timeout", "server"),
            joint_state_timeout=pos(server, "joint_state_timeout", "server"),
            joint_tolerance=pos(server, "joint_tolerance", "server"),
            settle_time=pos(server, "settle_time", "server"),
            feedback_rate=pos(server, "feedback_rate", "server"),
            monitor_rate=pos(server, "monitor_rate", "server", 200.0),
            hold_time=pos(server, "hold_time", "server", 0.05),
            tf_timeout=pos(server, "tf_timeout", "server", 0.2),
        )

    @classmethod
    def from_yaml(cls, path: str | Path) -> ServerConfig:
        """Loads config/robot.yaml (or a file with the same layout)."""
        with open(path, encoding="utf-8") as stream:
            return cls.from_dict(yaml.safe_load(stream))


@dataclass(frozen=True)
class PathRequest:
    """A tool path as the action goal gives it, before validation."""

    frame: str  # frame of the positions (header.frame_id)
    positions: np.ndarray  # (M, 3) [m] TCP positions in frame
    orientation: np.ndarray  # (4,) TCP orientation x, y, z, w in frame
    speed: float  # [m/s] TCP speed along the path
    name: str = ""


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def matrix_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a 3x3 rotation matrix (Shepperd's method)."""
    m = np.asarray(rotation, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = s / 4
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    quat = np.asarray(q)
    return quat / np.linalg.norm(quat)


def validate_path(request: PathRequest, config: ServerConfig,
                  lookup: Callable[[str], np.ndarray] | None = None) -> PathRequest:
    """Checks a goal and returns it in the base frame; raises GoalError naming the input.

    lookup(frame) returns the (4, 4) transform T_base_frame or raises LookupError with the
    reason; it is called only for a frame other than the base (None: only the base is known).
    Checks, in order: >= 2 waypoints, finite numbers, 0 < speed <= max_speed, unit
    orientation quaternion (within 1e-3), frame known, every waypoint in the workspace.
    """
    positions = np.asarray(request.positions, dtype=float).reshape(-1, 3)
    count = positions.shape[0]
    if count < 2:
        raise GoalError(f"path.waypoints has {count} point(s); at least 2 are needed")
    for index, point in enumerate(positions):
        for axis, value in zip("xyz", point, strict=True):
            if not math.isfinite(value):
                raise GoalError(f"path.waypoints[{index}].position.{axis} is {value}; "
                                "every coordinate must be finite")
    quat = np.asarray(request.orientation, dtype=float)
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
    if request.frame != config.base_frame:
        if not request.frame:
            raise GoalError(f"path.header.frame_id is empty; name the frame of the positions "
                            f"(e.g. {config.base_frame})")
        try:
            if lookup is None:
                raise LookupError("no transform source")
            transform = np.asarray(lookup(request.frame), dtype=float)
        except LookupError as error:
            raise GoalError(f"path.header.frame_id '{request.frame}' is unknown: no transform "
                            f"to {config.base_frame} ({error})") from error
        positions = positions @ transform[:3, :3].T + transform[:3, 3]
        quat = quaternion_multiply(matrix_to_quaternion(transform[:3, :3]), quat)
    for index, point in enumerate(positions):
        for axis, value, lo, hi in zip("xyz", point, config.workspace_min,
                                       config.workspace_max, strict=True):
            if not lo <= value <= hi:
                raise GoalError(
                    f"path.waypoints[{index}].position.{axis} = {value:.4f} m (in "
                    f"{config.base_frame}) is outside the workspace [{lo:g}, {hi:g}] m")
    return PathRequest(frame=config.base_frame, positions=positions, orientation=quat,
                       speed=speed, name=request.name)


@dataclass(frozen=True)
class Plan:
    """A joint trajectory through the path, in the base frame."""

    times: np.ndarray  # (K,) [s] from the start, times[0] = 0
    joints: np.ndarray  # (K, 7) [rad]
    positions: np.ndarray  # (K, 3) [m] TCP positions in the base frame
    waypoint_indices: np.ndarray  # (M,) index of the point where waypoint m is reached

    @property
    def duration(self) -> float:
        """[s] time of the last point."""
        return float(self.times[-1])

    @property
    def waypoint_times(self) -> np.ndarray:
        """(M,) [s] time at which each waypoint is reached."""
        return self.times[self.waypoint_indices]


def plan_path(kinematics: Any, q_start: np.ndarray, request: PathRequest,
              step: float) -> Plan:
    """Plans the straight-segment path from q_start (7,) [rad] with the core kinematics.

    request must be validated (base frame). The core's ValueError (unreachable waypoint,
    joint jump) becomes a GoalError carrying its message.
    """
    try:
        path = kinematics.cartesian_path(np.asarray(q_start, dtype=float), request.positions,
                                         request.orientation, step=step)
        joints = np.asarray(path.joints, dtype=float)
        positions = np.asarray(path.positions, dtype=float)
        times = np.asarray(kinematics.time_parametrize(joints, positions, request.speed),
                           dtype=float)
    except ValueError as error:
        raise GoalError(f"planning failed: {error}") from error
    return Plan(times=times, joints=joints, positions=positions,
                waypoint_indices=np.asarray(path.waypoint_indices, dtype=int))


def joint_error(q: np.ndarray, target: np.ndarray) -> float:
    """[rad] largest absolute joint difference between q and target."""
    return float(np.max(np.abs(np.asarray(q, dtype=float) - np.asarray(target, dtype=float))))


def interpolate_joints(times: np.ndarray, joints: np.ndarray, t: float) -> np.ndarray:
    """(7,) joints [rad] at time t [s] on the piecewise-linear trajectory (times (K,) rising).

    Before times[0] the first point, after times[-1] the last point.
    """
    times = np.asarray(times, dtype=float)
    joints = np.asarray(joints, dtype=float)
    if t <= times[0]:
        return joints[0].copy()
    if t >= times[-1]:
        return joints[-1].copy()
    i = int(np.searchsorted(times, t, side="right")) - 1
    span = times[i + 1] - times[i]
    alpha = (t - times[i]) / span if span > 0.0 else 1.0
    return joints[i] + alpha * (joints[i + 1] - joints[i])


class ForceRecorder:
    """Contact-force samples of one execution (DESIGN §6), checked against the force limit.

    Not thread-safe by itself: the server calls it under its own lock.
    """

    def __init__(self, d_sc: float, force_limit: float, core: Any) -> None:
        self._d_sc = d_sc
        self._limit = force_limit
        self._core = core
        self._forces: list[float] = []
        self.latest = 0.0  # [N] last contact force

    def add(self, wrench: np.ndarray) -> str | None:
        """Records one wrench (6,) [N, N·m] in the sensor frame.

        Returns the failure text when the contact force exceeds the limit, else None.
        """
        force = float(self._core.contact_force(np.asarray(wrench, dtype=float), self._d_sc))
        self._forces.append(force)
        self.latest = force
        if force > self._limit:
            return f"force limit exceeded: {force:.1f} N > {self._limit:.1f} N"
        return None

    def __len__(self) -> int:
        return len(self._forces)

    def resampled(self, n_r: int) -> np.ndarray:
        """(n_r,) [N] the recorded forces resampled (DESIGN §7); GoalError when none came."""
        if not self._forces:
            raise GoalError("no wrench sample was received while moving")
        return np.asarray(self._core.resample_forces(np.asarray(self._forces), n_r), dtype=float)
