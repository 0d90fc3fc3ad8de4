"""A kinematic robot without physics: exact trajectory following and a spring force profile.

Used by ``harness_learning.ros.ideal_robot`` (the ideal_robot_node) to exercise the learning
server. Frames: positions in the robot base (panda_link0), wrenches in the F/T sensor frame
(origin at the sensor, z along the finger). Units: m, rad, s, N, N·m.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from harness_learning.execution import interpolate_joints

FAULTS = ("drop_wrench", "freeze_joint_states", "ignore_commands", "force_spike")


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

    @classmethod
    def from_dicts(cls, robot_yaml: dict[str, Any], ideal: dict[str, Any]) -> IdealRobotConfig:
        """Validates the parsed robot.yaml and ideal_robot.yaml mappings."""
        robot = robot_yaml["robot"]
        names = tuple(str(n) for n in robot["joint_names"])
        q0 = np.asarray(ideal.get("initial_joints", robot["ready_pose"]), dtype=float)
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
        return cls(
            joint_names=names,
            initial_joints=q0,
            joint_state_rate=rates["joint_state_rate"],
            wrench_rate=rates["wrench_rate"],
            command_topic=str(ideal.get("command_topic",
                                        robot_yaml["server"]["command_topic"])),
            sensor_frame=str(ideal.get("sensor_frame", "ft_sensor")),
            tcp_frame=str(robot["tcp_frame"]),
            profile=SpringProfile(anchor=anchor, stiffness=float(profile["stiffness"]),
                                  d_sc=float(robot_yaml["tool"]["d_sc"]),
                                  noise_std=float(profile["noise_std"])),
            spike_force=float(ideal["spike_force"]),
            faults=faults,
            seed=int(ideal.get("seed", 0)),
        )


class TrajectoryFollower:
    """Joint positions that follow the latest trajectory exactly in time.

    A new command replaces the old one. If its first point is later than its start, the
    robot moves linearly from where it was when the command arrived (as ros_control's
    joint_trajectory_controller does).
    """

    def __init__(self, initial: np.ndarray) -> None:
        self._hold = np.asarray(initial, dtype=float).copy()
        self._start = 0.0
        self._times: np.ndarray | None = None
        self._joints: np.ndarray | None = None

    def command(self, start: float, times: np.ndarray, joints: np.ndarray, now: float) -> None:
        """Starts a trajectory: start [s] absolute, times (K,) [s] from start, joints (K, 7)."""
        times = np.asarray(times, dtype=float)
        joints = np.asarray(joints, dtype=float)
        if times.size == 0:
            raise ValueError("trajectory has no points")
        if np.any(np.diff(times) < 0.0):
            raise ValueError(f"trajectory times must not decrease, got {times.tolist()}")
        current = self.position(now)
        if times[0] > 0.0:
            times = np.concatenate([[0.0], times])
            joints = np.vstack([current, joints])
        self._hold = current
        self._start = start
        self._times = times
        self._joints = joints

    def position(self, now: float) -> np.ndarray:
        """(7,) joints [rad] at absolute time now [s]."""
        if self._times is None or self._joints is None:
            return self._hold.copy()
        if now < self._start:
            return self._hold.copy()
        return interpolate_joints(self._times, self._joints, now - self._start)
