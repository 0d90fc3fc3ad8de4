"""The joint plan of a validated path and the checks on it and on the arm's start state.

Frames: positions in the robot base (``panda_link0``). Units: m, rad, s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from harness_learning.common.quoting import quote
from harness_learning.execution.validation import GoalError, PathRequest

# [rad] least joint motion (Euclidean, over the 7 joints) of an executable plan: 10x the rest
# tolerance of measured_waypoint_times, about 0.25 mm of TCP travel near the board's tasks.
MIN_JOINT_MOTION = 1e-3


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

