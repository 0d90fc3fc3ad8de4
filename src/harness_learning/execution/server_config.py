"""The learning server's parameters: ``server:`` of robot.yaml with the ``robot:``, ``tool:``
and ``kinematics:`` keys it needs, read once into a typed, validated object.

ROS-free; re-exported by harness_learning.execution. Units: m, rad, s, N, Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np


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
    max_duration: float = 600.0  # [s] longest accepted planned trajectory
    max_waypoints: int = 1000  # most waypoints accepted in one path
    max_start_distance: float = 0.02  # [rad] first trajectory point to the current joints
    tare: bool = True  # take the wrench bias before each path and subtract it
    tare_window: float = 0.2  # [s] wrench samples averaged into the bias
    max_planning_time: float = 30.0  # [s] largest MoveTo goal time_limit accepted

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
        max_waypoints = int(server.get("max_waypoints", 1000))
        if max_waypoints < 2:
            raise ValueError(f"server.max_waypoints must be >= 2, got {max_waypoints}")
        tare = server.get("tare", {})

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
            max_duration=pos(server, "max_duration", "server", 600.0),
            max_waypoints=max_waypoints,
            max_start_distance=pos(server, "max_start_distance", "server", 0.02),
            tare=bool(tare.get("enabled", True)),
            tare_window=pos(tare, "window", "server.tare", 0.2),
            max_planning_time=pos(server, "max_planning_time", "server", 30.0),
        )
