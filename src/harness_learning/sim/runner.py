"""Executing tool paths in the simulated world without ROS.

The learning server's job done directly on a `World`: plan the straight-segment TCP path with
the core kinematics (``cartesian_path`` + ``time_parametrize``), step the world along the joint
trajectory, record the F/T sensor's wrench at its sample rate, turn it into the contact force
(DESIGN §6, d_SC from robot.yaml) and resample it (DESIGN §7).

`Runner` also prepares the named world states the sub-paths start from: the six tasks form a
chain (spc1, spc2, tpc1, tpc2, epc1, epc2) in which each task's ``initial_state`` is the
``<previous>_done`` state saved right after the previous task's initial path, with the bundle
still grasped. Frames: positions in ``panda_link0``; quaternions (x, y, z, w). Units: m, rad, s, N.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from harness_learning import core
from harness_learning.execution import interpolate_joints
from harness_learning.robot_description import panda_kinematics

PACKAGE_ROOT = Path(__file__).resolve().parents[3]
TASKS_DIR = PACKAGE_ROOT / "config" / "tasks"
DEFAULT_ROBOT_YAML = PACKAGE_ROOT / "config" / "robot.yaml"
TASK_ORDER = ("spc1", "spc2", "tpc1", "tpc2", "epc1", "epc2")
SENSOR_PERIOD = 0.001  # [s] the F/T sensor's sample period (1 kHz)
APPROACH_HEIGHT = 0.06  # [m] height above a grasp point from which the fingers descend
FREE_SPEED = 0.15  # [m/s] TCP speed of the motions between sub-paths
START_TOLERANCE = 0.003  # [m] TCP within this of a task's start counts as being there
GRASP_ALIGN_ANGLE = math.radians(15.0)  # [rad] bundles further off the channel are grasped turned
TRACKING_BANDWIDTH = 60.0  # [rad/s] of the arm's joint tracking (ArmTracking)
TRACKING_SETTLE = 0.1  # [s] the arm needs after the command's end to reach it (< 1 mrad)


@dataclass(frozen=True)
class RobotParams:
    """What the runner needs from robot.yaml: d_sc [m], force_limit [N], n_r, step [m]."""

    d_sc: float
    force_limit: float
    n_r: int
    cartesian_step: float

    @staticmethod
    def from_yaml(robot_yaml: str | Path | None = None) -> RobotParams:
        path = Path(robot_yaml) if robot_yaml is not None else DEFAULT_ROBOT_YAML
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
        try:
            return RobotParams(d_sc=float(data["tool"]["d_sc"]),
                               force_limit=float(data["server"]["force_limit"]),
                               n_r=int(data["server"]["n_r"]),
                               cartesian_step=float(data["kinematics"]["cartesian_step"]))
        except (KeyError, TypeError) as error:
            raise ValueError(f"{path}: missing key {error}") from error


@dataclass(frozen=True)
class RunResult:
    """One execution: success, why not, contact forces and timing.

    forces (n_r,) [N] resampled contact force (empty when nothing was recorded);
    raw_forces (N_s,) [N] one per sensor sample; duration [s] simulated time of the motion;
    waypoint_times (M,) [s] at which the TCP passed each commanded position.
    """

    success: bool
    message: str
    forces: np.ndarray
    raw_forces: np.ndarray
    duration: float
    waypoint_times: np.ndarray


class TrajectoryFollower:
    """A joint-trajectory controller in simulation time, as ros_control's would behave.

    `command(start, times, joints)` queues a trajectory: times (K,) [s] from its start, joints
    (K, 7) [rad]. When the world time reaches `start` [s] it replaces whatever was running; the
    arm then moves linearly from where it was commanded at that instant to the first point (at
    once if that point's time is 0, so a single-point "hold" stops the arm), and on through the
    others. `sample(t)` is the joint command (7,) at time t. Thread-safe.
    """

    def __init__(self, q: np.ndarray) -> None:
        self._lock = threading.Lock()
        self._times = np.zeros(1)
        self._joints = np.asarray(q, dtype=float).reshape(1, 7).copy()
        self._pending: list[tuple[float, np.ndarray, np.ndarray]] = []

    def command(self, start: float, times: np.ndarray, joints: np.ndarray) -> None:
        times = np.asarray(times, dtype=float).reshape(-1)
        joints = np.asarray(joints, dtype=float)
        if joints.ndim != 2 or joints.shape != (times.size, 7) or times.size == 0:
            raise ValueError(f"trajectory needs (K,) times and (K, 7) joints, got "
                             f"{times.shape} and {joints.shape}")
        if np.any(np.diff(times) < 0.0) or times[0] < 0.0:
            raise ValueError(f"trajectory times must be >= 0 and rising, got {times.tolist()}")
        with self._lock:
            self._pending = [p for p in self._pending if p[0] < start]
            self._pending.append((float(start), times, joints))

    def hold(self, q: np.ndarray) -> None:
        """Drops every trajectory and holds q (7,) [rad] (after a reset of the world)."""
        with self._lock:
            self._pending = []
            self._times = np.zeros(1)
            self._joints = np.asarray(q, dtype=float).reshape(1, 7).copy()

    def sample(self, t: float) -> np.ndarray:
        with self._lock:
            while self._pending and self._pending[0][0] <= t:
                start, times, joints = self._pending.pop(0)
                q_now = self._interpolate(start)
                self._times = np.concatenate(([start], start + times))
                self._joints = np.vstack((q_now, joints))
            return self._interpolate(t)

    @property
    def end_time(self) -> float:
        """[s] world time at which the running trajectory (and any queued one) ends."""
        with self._lock:
            ends = [self._times[-1]] + [s + tt[-1] for s, tt, _ in self._pending]
            return float(max(ends))

    def _interpolate(self, t: float) -> np.ndarray:
        return interpolate_joints(self._times, self._joints, t)


class ArmTracking:
    """The arm's tracking of its joint command: a critically damped second-order lag per joint.

    The real Panda under its joint trajectory controller does not jump in velocity at the
    corners of a piecewise-linear command; following it exactly would shake the fingers'
    mass (0.35 kg) with accelerations of ~50 m/s² that the wrist sensor would read as force
    spikes. bandwidth [rad/s] (natural frequency ω): a ramp is followed with a lag of 2/ω s.
    `update(q_command, dt)` advances the filter by dt [s] and returns the joints (7,) [rad].
    """

    def __init__(self, q: np.ndarray, bandwidth: float = TRACKING_BANDWIDTH) -> None:
        if not bandwidth > 0.0:
            raise ValueError(f"tracking bandwidth must be > 0 rad/s, got {bandwidth!r}")
        self.bandwidth = float(bandwidth)
        self.reset(q)

    def reset(self, q: np.ndarray) -> None:
        self.q = np.asarray(q, dtype=float).reshape(7).copy()
        self.qd = np.zeros(7)

    def update(self, q_command: np.ndarray, dt: float) -> np.ndarray:
        w = self.bandwidth
        qdd = w * w * (np.asarray(q_command, dtype=float) - self.q) - 2.0 * w * self.qd
        self.qd = self.qd + dt * qdd  # semi-implicit Euler: stable for w·dt < 1
        self.q = self.q + dt * self.qd
        return self.q.copy()


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def load_task(name_or_path: str | Path, tasks_dir: str | Path | None = None) -> Any:
    """The task of config/tasks/<name>.yaml (or of a file path), via `harness_learning.path`."""
    from harness_learning import path as path_module

    candidate = Path(name_or_path)
    if candidate.suffix not in (".yaml", ".yml"):
        candidate = Path(tasks_dir or TASKS_DIR) / f"{name_or_path}.yaml"
    return path_module.load_task(candidate)


def task_positions(task: Any) -> np.ndarray:
    """(n_points, 3) [m] every point of the task's initial path, start to end."""
    return np.asarray(task.initial_path.positions, dtype=float)


class Runner:
    """Executes paths and tasks in `world` (a `harness_learning.sim.World`)."""

    def __init__(self, world: Any, robot_yaml: str | Path | None = None,
                 tasks_dir: str | Path | None = None) -> None:
        self.world = world
        self.params = RobotParams.from_yaml(robot_yaml)
        self.kinematics = panda_kinematics(robot_yaml)
        self.tasks_dir = Path(tasks_dir or TASKS_DIR)
        self._states: set[str] = set()
        self._tasks: dict[str, Any] = {}

    # --- single motions -------------------------------------------------------------------
    def plan(self, positions: np.ndarray, orientation: Sequence[float], speed: float,
             q_start: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(times (K,) [s], joints (K, 7) [rad], waypoint_indices (M,)) of a TCP path from q_start
        (default: the world's current joints) through positions (M, 3) [m] at speed [m/s]."""
        q0 = self.world.joint_positions if q_start is None else np.asarray(q_start, float)
        path = self.kinematics.cartesian_path(
            np.asarray(q0, dtype=float), np.asarray(positions, dtype=float).reshape(-1, 3),
            np.asarray(orientation, dtype=float), step=self.params.cartesian_step)
        joints = np.asarray(path.joints, dtype=float)
        times = np.asarray(self.kinematics.time_parametrize(
            joints, np.asarray(path.positions, dtype=float), float(speed)), dtype=float)
        return times, joints, np.asarray(path.waypoint_indices, dtype=int)

    def execute(self, positions: np.ndarray, orientation: Sequence[float], speed: float,
                record: bool = True, settle: float = 0.0,
                force_limit: float | None = -1.0) -> RunResult:
        """Moves the TCP through positions (M, 3) [m] at speed [m/s], recording the force.

        Fails (success False) when planning fails or the contact force exceeds the server's
        force_limit, which stops the arm where it is (force_limit [N]: -1 = the server's,
        None = no safety stop). settle [s]: extra time holding the last point, not recorded.
        """
        limit = self.params.force_limit if force_limit == -1.0 else force_limit
        try:
            times, joints, indices = self.plan(positions, orientation, speed)
        except ValueError as error:
            return RunResult(False, f"planning failed: {error}", np.zeros(0), np.zeros(0),
                             0.0, np.zeros(0))
        world = self.world
        follower = TrajectoryFollower(joints[0])
        arm = ArmTracking(world.joint_positions)
        t0 = world.time
        follower.command(t0, times, joints)
        duration = float(times[-1]) + TRACKING_SETTLE
        steps_per_sample = max(1, round(SENSOR_PERIOD / world.dt))
        n_steps = math.ceil(duration / world.dt - 1e-9)
        raw: list[float] = []
        message = ""
        for k in range(1, n_steps + 1):
            world.step(arm.update(follower.sample(t0 + k * world.dt), world.dt))
            if record and k % steps_per_sample == 0:
                force = float(core.contact_force(world.wrench(), self.params.d_sc))
                raw.append(force)
                if limit is not None and force > limit:
                    message = (f"force limit exceeded: {force:.1f} N > "
                               f"{limit:.1f} N at t = {k * world.dt:.3f} s")
                    break
        if settle > 0.0 and not message:
            world.step(joints[-1], n=max(1, round(settle / world.dt)))
        raw_forces = np.asarray(raw, dtype=float)
        forces = (np.asarray(core.resample_forces(raw_forces, self.params.n_r), dtype=float)
                  if raw_forces.size else np.zeros(0))
        return RunResult(not message, message, forces if not message else np.zeros(0),
                         raw_forces, duration, times[indices])

    def move_free(self, positions: np.ndarray, orientation: Sequence[float],
                  speed: float = FREE_SPEED) -> None:
        """Moves the TCP through positions (M, 3) [m] without recording; raises on failure."""
        result = self.execute(positions, orientation, speed, record=False)
        if not result.success:
            raise RuntimeError(f"free motion failed: {result.message}")

    def tcp_position(self) -> np.ndarray:
        """(3,) [m] the TCP in panda_link0 at the world's current joints."""
        return np.asarray(self.kinematics.forward(self.world.joint_positions))[:3, 3].copy()

    # --- tasks and their named states -----------------------------------------------------
    def task(self, name: str) -> Any:
        if name not in self._tasks:
            self._tasks[name] = load_task(name, self.tasks_dir)
        return self._tasks[name]

    def prepare(self, name: str) -> None:
        """Puts the world into task `name`'s start state: its initial_state (the earlier
        sub-paths' bundles routed), the fingers at its start holding its cable.

        The states are built once per world (running the earlier tasks' initial paths) and
        saved as ``<task>_start`` / ``<task>_done``; later calls restore them.
        """
        start_state = f"{name}_start"
        if start_state in self._states:
            self.restore(start_state)
            return
        task = self.task(name)
        if task.initial_state is None:
            self.restore("initial")
        else:
            self._ensure_state(task.initial_state)
            self.restore(task.initial_state)
        start = np.asarray(task.start, dtype=float)
        if not (self.world.grasped == task.cable
                and np.linalg.norm(self.tcp_position() - start) < START_TOLERANCE):
            self._approach_and_grasp(task)
        self.world.save_state(start_state)
        self._states.add(start_state)

    def restore(self, state: str) -> None:
        """Restores the named world state but keeps the clock running forward (sim_node's
        /clock must never go back; the saved state carries the time it was saved at)."""
        now = self.world.time
        self.world.restore_state(state)
        self.world.data.time = now

    def run_task(self, name: str, positions: np.ndarray | None = None,
                 settle: float = 0.2, force_limit: float | None = -1.0) -> RunResult:
        """Prepares task `name` and executes its initial path (or positions (M, 3) [m]).

        After a successful initial path the world is saved as ``<name>_done`` (still grasped).
        """
        task = self.task(name)
        self.prepare(name)
        own = positions is None
        points = task_positions(task) if own else np.asarray(positions, dtype=float)
        result = self.execute(points[1:], task.orientation, task.speed, settle=settle,
                              force_limit=force_limit)
        if own and result.success:
            self.world.save_state(f"{name}_done")
            self._states.add(f"{name}_done")
        return result

    def _ensure_state(self, state: str) -> None:
        if state in self._states:
            return
        for name in TASK_ORDER:
            if f"{name}_done" == state:
                result = self.run_task(name)
                if not result.success:
                    raise RuntimeError(f"preparing state {state!r}: task {name}'s initial path "
                                       f"failed: {result.message}")
                return
        raise ValueError(f"initial_state {state!r} is not '<task>_done' of a task in "
                         f"{TASK_ORDER}")

    def _grasp_orientation(self, task: Any) -> np.ndarray:
        """(4,) x, y, z, w: the task's orientation turned about the vertical so that the
        fingers take the bundle along its local direction at the start, when that lies more
        than GRASP_ALIGN_ANGLE off the clip's channel. The path then turns
        them back to the task's orientation, which aligns the held stretch with the channel
        of the task's clip (the grasp is rigid: the stretch turns with the fingers)."""
        points = np.asarray(self.world.cable_points(task.cable), dtype=float)
        start = np.asarray(task.start, dtype=float)
        i = int(np.argmin(np.linalg.norm(points - start, axis=1)))
        a, b = points[max(i - 1, 0)], points[min(i + 1, len(points) - 1)]
        delta = math.atan2(b[1] - a[1], b[0] - a[0]) - self.world.board.clips[task.clip].yaw
        delta = (delta + math.pi / 2) % math.pi - math.pi / 2  # an axis: modulo half a turn
        if abs(delta) < GRASP_ALIGN_ANGLE:
            return np.asarray(task.orientation, dtype=float)
        turn = np.array([0.0, 0.0, math.sin(delta / 2), math.cos(delta / 2)])
        return quaternion_multiply(turn, np.asarray(task.orientation, dtype=float))

    def _approach_and_grasp(self, task: Any) -> None:
        """Releases what is held, lifts, moves above the task's start, descends and grasps."""
        world = self.world
        start = np.asarray(task.start, dtype=float)
        above = start + np.array([0.0, 0.0, APPROACH_HEIGHT])
        if world.grasped is not None:
            world.release()
        lift = self.tcp_position() + np.array([0.0, 0.0, APPROACH_HEIGHT])
        lift[2] = max(lift[2], above[2])
        turned = self._grasp_orientation(task)
        if np.allclose(turned, task.orientation):
            self.move_free(np.array([lift, above, start]), task.orientation)
        else:
            self.move_free(np.array([lift, above]), task.orientation)
            self.move_free(np.array([start]), turned)
        world.grasp()
        if world.grasped != task.cable:
            raise RuntimeError(f"task {task.name}: the fingers at start {start.tolist()} m "
                               f"grasped {world.grasped!r}, not cable {task.cable!r}")
        world.step(world.joint_positions, n=max(1, round(0.1 / world.dt)))
