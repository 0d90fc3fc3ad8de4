"""Measured waypoint passes: when the arm went through each waypoint of a path.

ROS-free; used by the learning server (ExecutePath result.waypoint_times) and the simulation
runner, and re-exported by harness_learning.execution. Units: s, rad.
"""

from __future__ import annotations

import numpy as np


def measured_waypoint_times(times: np.ndarray, joints: np.ndarray,
                            waypoint_joints: np.ndarray, tolerance: float = 1e-4) -> np.ndarray:
    """(M,) [s] when the measured arm passed each waypoint, in the clock of times.

    times (N,) [s] rising, joints (N, 7) [rad] the measured joint states, waypoint_joints
    (M, 7) [rad] the planned configuration of each waypoint, in path order. The passes are
    the monotone sequence of samples closest (Euclidean, summed over the waypoints) to the
    waypoints, so a path that comes back near a waypoint is not matched out of order. Where
    the arm rests at a waypoint (samples within tolerance [rad] of the closest, encoder
    noise), the first waypoint is passed when the arm leaves it (its departure: the path
    starts there; so is any next one matched to the same rest, e.g. the path's first waypoint
    after the trajectory's start) and every other one when the arm arrives (the path ends
    on arrival). Each
    pass is refined to the closest point on the segments to the neighbouring samples, linear
    in time.
    """
    times = np.asarray(times, dtype=float).reshape(-1)
    if times.size == 0:
        raise ValueError("measured_waypoint_times needs at least one joint sample")
    joints = np.asarray(joints, dtype=float).reshape(times.size, -1)
    targets = np.asarray(waypoint_joints, dtype=float).reshape(-1, joints.shape[1])
    distance = np.linalg.norm(joints[None, :, :] - targets[:, None, :], axis=2)  # (M, N)
    cost = distance[0].copy()
    best_before = []  # per waypoint: (N,) index of the cheapest earlier sample
    for m in range(1, targets.shape[0]):
        index = _running_argmin(cost, tolerance)
        best_before.append(index)
        cost = distance[m] + cost[index]
    passes = [int(np.flatnonzero(cost <= cost.min() + tolerance)[0])]
    for index in reversed(best_before):
        passes.append(int(index[passes[-1]]))
    passes.reverse()
    # The rest at the start ends at the first pass after it: a waypoint at the start itself
    # (the server's targets: the start, then the path's first waypoint) is passed on departure.
    later = [i for i in passes[1:] if i > passes[0]]
    last = later[0] if later else times.size - 1
    while passes[0] < last and distance[0, passes[0] + 1] <= distance[0, passes[0]] + tolerance:
        passes[0] += 1  # still resting at the start: it departs later
    at_start = [m for m, i in enumerate(passes) if i <= passes[0]]
    passes = [max(i, passes[0]) for i in passes]
    result = np.array([_refined_time(times, joints, targets[m], i) for m, i in enumerate(passes)])
    if len(passes) > 1:  # a rest at the start or the end: between two samples, at their speed
        result[at_start] = _edge_time(times, joints, targets[0], passes[0], +1, tolerance,
                                      result[0])
        result[-1] = _edge_time(times, joints, targets[-1], passes[-1], -1, tolerance, result[-1])
    return result


def _edge_time(times: np.ndarray, joints: np.ndarray, target: np.ndarray, i: int, side: int,
               tolerance: float, default: float) -> float:
    """[s] when the arm left (side +1) or reached (side -1) target, resting at sample i:
    the moving sample next to it, i + side, moved back to target at the speed it had between
    i + side and i + 2·side. default when sample i is not at rest or no such samples exist."""
    near, far = i + side, i + 2 * side
    if not (0 <= near < times.size and 0 <= far < times.size):
        return default
    if np.linalg.norm(joints[i] - target) > tolerance:
        return default
    span = abs(float(times[far] - times[near]))
    speed = float(np.linalg.norm(joints[far] - joints[near])) / span if span > 0 else 0.0
    if speed <= 0.0:
        return default
    gap = float(np.linalg.norm(joints[near] - target)) / speed  # [s] target to sample near
    edge = float(times[near]) - side * gap
    return min(max(edge, min(times[i], times[near])), max(times[i], times[near]))


def _running_argmin(values: np.ndarray, tolerance: float) -> np.ndarray:
    """(N,) for every i the first index j <= i whose value is within tolerance of the
    minimum of values[:i + 1]."""
    prefix = np.minimum.accumulate(values)  # non-increasing
    return np.searchsorted(-prefix, -(prefix + tolerance), side="left").astype(int)


def _refined_time(times: np.ndarray, joints: np.ndarray, target: np.ndarray, i: int) -> float:
    """[s] time of the point closest to target on the segments from sample i to i ± 1."""
    best_time = float(times[i])
    best = float(np.linalg.norm(joints[i] - target))
    for j in (i - 1, i + 1):
        if not 0 <= j < times.size:
            continue
        step = joints[j] - joints[i]
        span = float(step @ step)
        if span <= 0.0:
            continue
        alpha = min(1.0, max(0.0, float((target - joints[i]) @ step) / span))
        gap = float(np.linalg.norm(joints[i] + alpha * step - target))
        if gap < best - 1e-12:
            best, best_time = gap, float(times[i] + alpha * (times[j] - times[i]))
    return best_time
