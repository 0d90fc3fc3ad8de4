"""Path execution without ROS: server config, goal validation, planning, force recording.

The learning server (``harness_learning.ros.learning_server``) is a thin adapter around
these functions. Frames: every position handed to the planner is in the robot base
(``panda_link0``); quaternions are (x, y, z, w). Units: m, rad, s, N.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from harness_learning.quoting import QUOTE_LIMIT, quote  # noqa: F401 (re-exported)
from harness_learning.rotations import matrix_to_quaternion, quaternion_multiply

# Re-exported: the server's parameters, and the waypoint timing the server and the
# simulation runner use.
from harness_learning.server_config import ServerConfig
from harness_learning.waypoint_timing import measured_waypoint_times  # noqa: F401

QUATERNION_TOLERANCE = 1e-3  # largest accepted | |q| - 1 | of a path orientation
# [rad] least joint motion (Euclidean, over the 7 joints) of an executable plan: 10x the rest
# tolerance of measured_waypoint_times, about 0.25 mm of TCP travel near the board's tasks.
MIN_JOINT_MOTION = 1e-3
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
              step: float, max_duration: float | None = None) -> Plan:
    """Plans the straight-segment path from q_start (7,) [rad] with the core kinematics.

    request must be validated (base frame). The core's ValueError (unreachable waypoint,
    joint jump) becomes a GoalError carrying its message; so does a plan that would not move
    the arm (check_motion), one with non-finite times or joints, one of duration 0 or (given
    max_duration [s]) one that lasts longer.
    """
    try:
        path = kinematics.cartesian_path(np.asarray(q_start, dtype=float), request.positions,
                                         request.orientation, step=step)
        joints = np.asarray(path.joints, dtype=float)
        positions = np.asarray(path.positions, dtype=float)
        times = np.asarray(kinematics.time_parametrize(joints, positions, request.speed),
                           dtype=float)
    except ValueError as error:
        raise GoalError(f"planning failed: {quote(error)}") from error
    plan = Plan(times=times, joints=joints, positions=positions,
                waypoint_indices=np.asarray(path.waypoint_indices, dtype=int))
    check_motion(plan, request.positions, request.frame)
    check_plan(plan, max_duration, f"path.speed {request.speed:g} m/s")
    return plan


def check_motion(plan: Plan, waypoints: np.ndarray, frame: str = "panda_link0") -> None:
    """GoalError when the plan would not move the arm: its joints stay within
    MIN_JOINT_MOTION [rad] (Euclidean) of its first point, e.g. every waypoint (M, 3) [m] in
    frame within a fraction of a millimetre of the start TCP, or a plan of one point.

    Such a motion cannot be measured (no departure from the start in the joint states, no
    wrench sample between departure and arrival), so the server refuses it before anything
    moves. A turn of the TCP in place moves the joints and passes. A plan with non-finite
    joints is left to check_plan.
    """
    joints = np.asarray(plan.joints, dtype=float).reshape(-1, 7)
    if joints.size == 0 or not np.all(np.isfinite(joints)):
        return
    motion = float(np.max(np.linalg.norm(joints - joints[0], axis=1)))
    if motion >= MIN_JOINT_MOTION:
        return
    start = np.asarray(plan.positions, dtype=float).reshape(-1, 3)[0]
    extent = float(np.max(np.linalg.norm(np.asarray(waypoints, dtype=float).reshape(-1, 3)
                                         - start, axis=1)))
    raise GoalError(f"path.waypoints lie within {extent * 1e3:.3f} mm of the start (the TCP at "
                    f"({', '.join(f'{v:.4f}' for v in start)}) m in {frame}): the plan moves "
                    f"the joints {motion:.2g} rad < {MIN_JOINT_MOTION:g} rad, nothing to "
                    "execute")


def check_plan(plan: Plan, max_duration: float | None, cause: str = "the goal") -> None:
    """GoalError unless the plan's times rise from 0 and are finite, its joints are finite,
    its duration is > 0 (a plan of duration 0 has nothing to execute: the monitor would call
    it done before anything moved) and <= max_duration [s] (None: no bound); cause names
    what set it."""
    times = np.asarray(plan.times, dtype=float)
    if times.size == 0 or not np.all(np.isfinite(times)) or not np.all(np.isfinite(plan.joints)):
        raise GoalError(f"{cause} gives a planned duration of "
                        f"{times[-1] if times.size else 'nothing'} s; a finite plan is needed")
    if times[0] != 0.0 or np.any(np.diff(times) < 0.0):
        raise GoalError(f"{cause} gives plan times that do not rise from 0 s")
    if not plan.duration > 0.0:
        raise GoalError(f"{cause} gives a planned duration of 0 s ({times.size} point(s)): "
                        "nothing to execute")
    if max_duration is not None and plan.duration > max_duration:
        raise GoalError(f"{cause} gives a planned duration of {plan.duration:.4g} s > "
                        f"max_duration {max_duration:g} s")


def check_start(first: np.ndarray, current: np.ndarray, joint_names: tuple[str, ...],
                max_distance: float) -> None:
    """GoalError naming both when the first trajectory point (7,) [rad] is more than
    max_distance [rad] (largest joint difference) from the current joints (7,) [rad]."""
    distance = joint_error(first, current)
    if not distance <= max_distance:
        worst = int(np.nanargmax(np.abs(np.asarray(first) - np.asarray(current))))
        raise GoalError(f"the trajectory's first point {_joints_text(first)} is {distance:.4f} "
                        f"rad ({joint_names[worst]}) from the current joints "
                        f"{_joints_text(current)} > max_start_distance {max_distance:g} rad")


def fresh_start_state(stamp: float | None, since: float, now: float, timeout: float,
                      topic: str = "/joint_states") -> bool:
    """Whether a motion may be planned from the latest joint state (the server's start rule).

    stamp [s]: header stamp of the latest finite joint state (None: none received yet); since
    [s]: when the goal came; now [s]: the time of this check; timeout [s]: the longest wait
    for a fresh state (joint_state_timeout). All on one clock (rospy time: sim time in the
    simulation). Only a state measured after `since` counts. One measured earlier may precede
    what the goal's sender did just before sending it (a simulation reset, a gripper opening),
    however recently it arrived: a subscriber behind its stream on a loaded machine delivers
    old states late. One stamped at `since` itself may too: sim_node serves its services
    between physics steps, so a reset happens at the simulated instant of the last state
    published before it, and a clock that stands still while the simulation renders or waits
    can still read that instant when the goal comes.

    True: plan from it. False: wait for the next one (now - since <= timeout). GoalError,
    once the wait is over, naming the latest stamp (a 'joint states stale' failure) or saying
    none came.
    """
    if stamp is not None and stamp > since:
        return True
    if now - since <= timeout:
        return False
    if stamp is None:
        raise GoalError(f"no {topic} received yet; cannot plan from the current state")
    raise GoalError(f"joint states stale: last {topic} stamped t = {stamp:.3f} s, "
                    f"{since - stamp:.3f} s before the goal came (t = {since:.3f} s), and none "
                    f"newer within joint_state_timeout {timeout:g} s; cannot plan from the "
                    "current state")


def _joints_text(q: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.4f}" for v in np.asarray(q, dtype=float)) + ") rad"


def usable_joints(q: np.ndarray | None, lower: np.ndarray, upper: np.ndarray,
                  tolerance: float = 1e-6) -> bool:
    """True when q (7,) [rad] is finite and within [lower - tolerance, upper + tolerance]."""
    if q is None:
        return False
    q = np.asarray(q, dtype=float)
    return bool(np.all(np.isfinite(q)) and np.all(q >= np.asarray(lower) - tolerance)
                and np.all(q <= np.asarray(upper) + tolerance))


def tare_bias(wrenches: np.ndarray) -> np.ndarray:
    """(6,) [N, N·m] mean of the wrenches (N, 6) taken at rest: the sensor bias.

    GoalError when none came or one has a non-finite component.
    """
    samples = np.asarray(wrenches, dtype=float).reshape(-1, 6)
    if samples.shape[0] == 0:
        raise GoalError("tare: no wrench sample came during the tare window")
    for sample in samples:
        bad = nonfinite_component(sample, WRENCH_COMPONENTS)
        if bad is not None:
            raise GoalError(f"tare: non-finite wrench {bad}")
    return samples.mean(axis=0)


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


EDGE_STALL = 1.5  # sample intervals: a longer wait for the first (last) sample is a stall


def _time_grid(stamps: np.ndarray, start: float | None, end: float | None) -> np.ndarray:
    """Uniform grid [s] for stamps (rising, ≥ 2) inside [start, end]: as many points as
    samples, from the first to the last, extended to start (end) at the median sample
    interval where the first (last) sample came more than EDGE_STALL intervals after (before)
    it. Within that the offset is the sampling's own resolution, not a stall."""
    step = float(np.median(np.diff(stamps)))  # [s] the stream's sample interval
    first, last, extra = float(stamps[0]), float(stamps[-1]), 0
    if start is not None and first - start > EDGE_STALL * step:
        extra += round((first - start) / step)
        first = float(start)
    if end is not None and end - last > EDGE_STALL * step:
        extra += round((end - last) / step)
        last = float(end)
    return np.linspace(first, last, stamps.size + extra)


class ForceRecorder:
    """Contact-force samples of one execution (DESIGN §6), checked against the force limit.

    bias (6,) [N, N·m]: the tare, subtracted from every wrench before the contact force
    (None: zero). Not thread-safe by itself: the server calls it under its own lock.
    """

    def __init__(self, d_sc: float, force_limit: float, core: Any,
                 bias: np.ndarray | None = None) -> None:
        self._d_sc = d_sc
        self._limit = force_limit
        self._core = core
        self._forces: list[float] = []
        self._stamps: list[float] = []
        self.bias = np.zeros(6) if bias is None else np.asarray(bias, dtype=float).reshape(6)
        self.latest = 0.0  # [N] last contact force

    def add(self, wrench: np.ndarray, stamp: float | None = None) -> str | None:
        """Records one wrench (6,) [N, N·m] in the sensor frame, minus the bias, measured at
        stamp [s] (None: unknown).

        Returns the failure text when a component is not finite (the sample is not recorded)
        or the contact force exceeds the limit, else None.
        """
        wrench = np.asarray(wrench, dtype=float)
        bad = nonfinite_component(wrench, WRENCH_COMPONENTS)
        if bad is not None:
            return f"non-finite wrench: {bad}"
        force = float(self._core.contact_force(wrench - self.bias, self._d_sc))
        self._forces.append(force)
        self._stamps.append(math.nan if stamp is None else float(stamp))
        self.latest = force
        if force > self._limit:
            return f"force limit exceeded: {force:.1f} N > {self._limit:.1f} N"
        return None

    def __len__(self) -> int:
        return len(self._forces)

    @property
    def forces(self) -> np.ndarray:
        """(N_s,) [N] the contact forces recorded so far, one per wrench sample (the sim
        runner's raw forces)."""
        return np.asarray(self._forces, dtype=float)

    def resampled(self, n_r: int, start: float | None = None,
                  end: float | None = None) -> np.ndarray:
        """(n_r,) [N] the recorded forces resampled (DESIGN §7); GoalError when none came.

        start, end [s]: only the samples stamped within [start, end] (the motion itself, not
        the wait before it or the rest after it). When every sample has a stamp, the forces
        are first put on a uniform time grid (linear interpolation), so a stream with gaps or
        jitter is binned by time, as DESIGN §7 assumes of the sensor. The grid runs from the
        first sample to the last, unless the stream stalled at an edge of [start, end] (no
        sample within EDGE_STALL sample intervals of it): then it runs to that edge, bridged
        to the sample just outside (held where none came), so the motion keeps its time axis
        (the waypoint bins'), not one stretched over the samples that came.
        """
        forces = np.asarray(self._forces, dtype=float)
        stamps = np.asarray(self._stamps, dtype=float)
        lo = -math.inf if start is None else start
        hi = math.inf if end is None else end
        window = (np.arange(stamps.size) if start is None and end is None
                  else np.flatnonzero((stamps >= lo) & (stamps <= hi)))
        if window.size == 0:
            raise GoalError("no wrench sample was received while moving")
        around = slice(max(int(window[0]) - 1, 0), int(window[-1]) + 2)  # and one either side
        timed = np.all(np.isfinite(stamps[around])) and np.all(np.diff(stamps[around]) > 0.0)
        if window.size > 1 and timed:
            grid = _time_grid(stamps[window], start, end)
            forces = np.interp(grid, stamps[around], forces[around])
        else:
            forces = forces[window]
        return np.asarray(self._core.resample_forces(forces, n_r), dtype=float)
