"""The joint trajectory controller's behaviour, as ros_control's joint_trajectory_controller
shows it on the command topic: the one follower of the simulation (sim_node, the runner) and
the ideal robot. Pure Python (no ROS, no simulator). Units: s, rad.
"""

from __future__ import annotations

import threading

import numpy as np

from harness_learning.execution.planning import interpolate_joints


class TrajectoryFollower:
    """Joint commands that follow the trajectories received, in the clock given to it.

    `command(start, times, joints, now)` queues a trajectory: times (K,) [s] from start [s],
    joints (K, 7) [rad]; a start before `now` (the arrival time) means now. When the clock
    reaches its start it replaces whatever was running: the command moves linearly from where
    it was at that instant to the first point (at once if that point's time is 0, so a
    single-point hold stops the arm) and on through the others. `position(t)` is the command
    (7,) [rad] at time t.
    Thread-safe. (A controller's refusal of a far first point is execution.check_start.)
    """

    def __init__(self, q: np.ndarray) -> None:
        self._lock = threading.Lock()
        self._times = np.zeros(1)
        self._joints = np.asarray(q, dtype=float).reshape(1, 7).copy()
        self._pending: list[tuple[float, np.ndarray, np.ndarray]] = []

    def command(self, start: float, times: np.ndarray, joints: np.ndarray,
                now: float | None = None) -> None:
        times = np.asarray(times, dtype=float).reshape(-1)
        joints = np.asarray(joints, dtype=float)
        if times.size == 0:
            raise ValueError("trajectory has no points")
        if joints.ndim != 2 or joints.shape != (times.size, 7):
            raise ValueError(f"trajectory needs (K,) times and (K, 7) joints, got "
                             f"{times.shape} and {joints.shape}")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(joints))):
            raise ValueError("trajectory has non-finite times or joints")
        if np.any(np.diff(times) < 0.0) or times[0] < 0.0:
            raise ValueError(f"trajectory times must be >= 0 and must not decrease, got "
                             f"{times[:20].tolist()}")
        start = float(start) if now is None else max(float(start), float(now))
        with self._lock:
            self._pending = [p for p in self._pending if p[0] < start]
            self._pending.append((start, times, joints))

    def hold(self, q: np.ndarray) -> None:
        """Drops every trajectory and holds q (7,) [rad] (after a reset of the world)."""
        with self._lock:
            self._pending = []
            self._times = np.zeros(1)
            self._joints = np.asarray(q, dtype=float).reshape(1, 7).copy()

    def position(self, t: float) -> np.ndarray:
        """(7,) [rad] the command at time t [s]; starts the queued trajectories due by t."""
        with self._lock:
            while self._pending and self._pending[0][0] <= t:
                start, times, joints = self._pending.pop(0)
                q_now = interpolate_joints(self._times, self._joints, start)
                self._times = np.concatenate(([start], start + times))
                self._joints = np.vstack((q_now, joints))
            return interpolate_joints(self._times, self._joints, t)

    @property
    def end_time(self) -> float:
        """[s] time at which the running trajectory (and any queued one) ends."""
        with self._lock:
            ends = [self._times[-1]] + [s + tt[-1] for s, tt, _ in self._pending]
            return float(max(ends))
