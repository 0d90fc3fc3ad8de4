"""A kinematic robot without physics: exact trajectory following and a spring force profile.

Used by ``harness_learning.ros.ideal_robot`` (the ideal_robot_node) to exercise the learning
server. Frames: positions in the robot base (panda_link0), wrenches in the F/T sensor frame
(origin at the sensor, z along the finger). Units: m, rad, s, N, N·m.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

# The robot's controller: one follower for the ideal robot and the simulation.
from harness_learning.execution.trajectory_follower import TrajectoryFollower  # noqa: F401
from harness_learning.robot.config import RobotConfig

FAULTS = ("drop_wrench", "freeze_joint_states", "ignore_commands", "force_spike",
          "nan_joint_state", "nan_wrench", "creep", "bias_drift")


@dataclass(frozen=True)
class BiasDrift:
    """A sensor bias growing with time: direction·(offset + rate·t), t since switch-on.

    Added to the sensor-frame force while the bias_drift fault is on (as a real F/T
    sensor's bias drifts with time and temperature).
    """

    direction: np.ndarray  # (3,) unit vector in the sensor frame
    offset: float  # [N] bias at switch-on
    rate: float  # [N/min]

    def force(self, since: float) -> np.ndarray:
        """(3,) [N] the bias since [s] after switch-on."""
        return self.direction * (self.offset + self.rate * since / 60.0)


@dataclass(frozen=True)
class SpringProfile:
    """F = k·(p − anchor) on the fingers at d_sc along sensor z (DESIGN §6), plus noise.

    p is the TCP position in the base frame; F is the force the sensor measures.
    """

    anchor: np.ndarray  # (3,) [m] in the base frame
    stiffness: float  # [N/m]
    d_sc: float  # [m] sensor origin to the contact point along sensor z
    noise_std: float  # [N] standard deviation of each sensor-frame force component

    def force_base(self, p_tcp: np.ndarray) -> np.ndarray:
        """(3,) [N] noise-free contact force in the base frame at TCP position p_tcp (3,) [m]."""
        return self.stiffness * (np.asarray(p_tcp, dtype=float) - self.anchor)

    def wrench(self, base_from_sensor: np.ndarray, p_tcp: np.ndarray,
               extra_force: np.ndarray | None = None,
               noise: np.ndarray | None = None) -> np.ndarray:
        """(6,) [Fx, Fy, Fz, Tx, Ty, Tz] at the sensor origin, in the sensor frame.

        base_from_sensor: (4, 4) sensor pose in the base. extra_force, noise: (3,) [N] added
        to the sensor-frame contact force. The torque is τ = r × F with r = (0, 0, d_sc).
        """
        rotation = np.asarray(base_from_sensor, dtype=float)[:3, :3]
        force = rotation.T @ self.force_base(p_tcp)
        if extra_force is not None:
            force = force + extra_force
        if noise is not None:
            force = force + noise
        torque = np.cross([0.0, 0.0, self.d_sc], force)
        return np.concatenate([force, torque])


@dataclass(frozen=True)
class IdealRobotConfig:
    """ideal_robot.yaml plus the robot.yaml keys the ideal robot needs."""

    joint_names: tuple[str, ...]
    initial_joints: np.ndarray  # (7,) [rad]
    joint_state_rate: float  # [Hz]
    wrench_rate: float  # [Hz]
    command_topic: str
    sensor_frame: str  # frame_id of the wrench and link whose pose is the sensor's
    tcp_frame: str  # link whose position drives the spring
    profile: SpringProfile
    spike_force: float  # [N] added along sensor z while the force_spike fault is on
    faults: dict[str, bool]  # initial fault switches, keys FAULTS
    seed: int  # noise generator seed
    drift: BiasDrift  # sensor bias while the bias_drift fault is on
    nan_joint: int = 3  # index of the joint made NaN by the nan_joint_state fault
    nan_wrench_component: int = 0  # Fx, Fy, Fz, Tx, Ty, Tz index made NaN by nan_wrench
    creep_rate: float = 0.2  # [rad/s] uncommanded motion of joint 1 while creep is on
    max_start_distance: float = 0.05  # [rad] command refused when its first point is farther

    @classmethod
    def from_config(cls, robot: RobotConfig, ideal: dict[str, Any]) -> IdealRobotConfig:
        """Validates the parsed ideal_robot.yaml mapping; the rest comes from the robot config."""
        names = robot.arm.joint_names
        q0 = np.asarray(ideal.get("initial_joints", robot.arm.ready_pose), dtype=float)
        if q0.shape != (len(names),) or not np.all(np.isfinite(q0)):
            raise ValueError(f"ideal_robot.initial_joints needs {len(names)} finite values, "
                             f"got {q0.tolist()}")
        profile = ideal["profile"]
        anchor = np.asarray(profile["anchor"], dtype=float)
        if anchor.shape != (3,):
            raise ValueError(f"ideal_robot.profile.anchor needs 3 values, got {anchor.tolist()}")
        faults = {name: bool(ideal.get("faults", {}).get(name, False)) for name in FAULTS}
        unknown = set(ideal.get("faults", {})) - set(FAULTS)
        if unknown:
            raise ValueError(f"ideal_robot.faults has unknown keys {sorted(unknown)}; "
                             f"known: {list(FAULTS)}")
        rates = {key: float(ideal[key]) for key in ("joint_state_rate", "wrench_rate")}
        for key, rate in rates.items():
            if not rate > 0.0:
                raise ValueError(f"ideal_robot.{key} must be > 0 Hz, got {rate}")
        drift = ideal.get("bias_drift", {})
        direction = np.asarray(drift.get("direction", [0.0, 0.0, 1.0]), dtype=float)
        if direction.shape != (3,) or not np.linalg.norm(direction) > 0.0:
            raise ValueError("ideal_robot.bias_drift.direction needs 3 values, not all 0, got "
                             f"{direction.tolist()}")
        indices = {"nan_joint": (int(ideal.get("nan_joint", 3)), len(names)),
                   "nan_wrench_component": (int(ideal.get("nan_wrench_component", 0)), 6)}
        for key, (index, size) in indices.items():
            if not 0 <= index < size:
                raise ValueError(f"ideal_robot.{key} must be in 0..{size - 1}, got {index}")
        max_start = float(ideal.get("max_start_distance", 0.05))
        if not max_start > 0.0:
            raise ValueError(f"ideal_robot.max_start_distance must be > 0 rad, got {max_start}")
        return cls(
            joint_names=names,
            initial_joints=q0,
            joint_state_rate=rates["joint_state_rate"],
            wrench_rate=rates["wrench_rate"],
            command_topic=str(ideal.get("command_topic", robot.server.command_topic)),
            sensor_frame=str(ideal.get("sensor_frame", "ft_sensor")),
            tcp_frame=robot.arm.tcp_frame,
            profile=SpringProfile(anchor=anchor, stiffness=float(profile["stiffness"]),
                                  d_sc=robot.tool.d_sc,
                                  noise_std=float(profile["noise_std"])),
            spike_force=float(ideal["spike_force"]),
            faults=faults,
            seed=int(ideal.get("seed", 0)),
            drift=BiasDrift(direction=direction / np.linalg.norm(direction),
                            offset=float(drift.get("offset", 0.0)),
                            rate=float(drift.get("rate", 2.0))),
            nan_joint=indices["nan_joint"][0],
            nan_wrench_component=indices["nan_wrench_component"][0],
            creep_rate=float(ideal.get("creep_rate", 0.2)),
            max_start_distance=max_start,
        )
