"""Collision-free transit moves without ROS: config, goal resolution, planning, timing.

A transit (MoveTo action) goes to a named pose of config/robot.yaml `poses:`, a joint vector or
a TCP pose. The core planner (core.MotionPlanner: OMPL RRTConnect in joint space, the arm's
capsules against the scene's boxes, harness_learning.board.scene) finds a path that keeps
`planner.margin` from every box at every instant; time_parametrize() turns its vertices into
a dense joint trajectory under the joint velocity limits. Frames: panda_link0. Units: m, rad, s.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from harness_learning.common.quoting import quote
from harness_learning.common.rotations import matrix_to_quaternion, pose_matrix
from harness_learning.execution.planning import Plan
from harness_learning.execution.validation import QUATERNION_TOLERANCE, GoalError


def _number(section: dict[str, Any], key: str, where: str, lo: float = 0.0,
            strict: bool = True) -> float:
    if key not in section:
        raise ValueError(f"{where}.{key} is missing")
    value = section[key]
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}.{key} = {value!r} is not a number") from None
    if not math.isfinite(x) or (x <= lo if strict else x < lo):
        raise ValueError(f"{where}.{key} = {value!r} must be {'>' if strict else '>='} {lo}")
    return x


def _vector(value: Any, n: int, where: str) -> np.ndarray:
    v = np.asarray(value, dtype=float) if isinstance(value, list | tuple) else None
    if v is None or v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{where} = {value!r}: expected a list of {n} finite numbers")
    return v


@dataclass(frozen=True)
class NamedPose:
    """A transit target of `poses:`: joints (7,) [rad], or a TCP pose in panda_link0."""

    name: str
    joints: np.ndarray | None = None
    position: np.ndarray | None = None  # [m]
    orientation: np.ndarray | None = None  # x, y, z, w


def _named_pose(name: str, raw: Any) -> NamedPose:
    where = f"poses.{name}"
    if not isinstance(raw, dict) or ("joints" in raw) == ("position" in raw):
        raise ValueError(f"{where} = {raw!r}: give either joints: [7 values] or position: + "
                         "orientation:")
    if "joints" in raw:
        return NamedPose(name, joints=_vector(raw["joints"], 7, f"{where}.joints"))
    quat = _vector(raw.get("orientation"), 4, f"{where}.orientation")
    if abs(np.linalg.norm(quat) - 1.0) > QUATERNION_TOLERANCE:
        raise ValueError(f"{where}.orientation = {quat.tolist()} is not a unit quaternion")
    return NamedPose(name, position=_vector(raw["position"], 3, f"{where}.position"),
                     orientation=quat / np.linalg.norm(quat))


@dataclass(frozen=True)
class TransitConfig:
    """`planner:` and `poses:` of config/robot.yaml."""

    margin: float  # [m] clearance kept from every scene box at all times
    tolerance: float  # [m] extra clearance of each checked state
    time_limit: float  # [s] planning time limit
    seed: int  # OMPL seed of every plan (reproducible transits)
    velocity_scale: float  # (0, 1] fraction of each joint's velocity limit
    ramp_time: float  # [s] time to reach full speed (and to stop)
    max_tcp_speed: float  # [m/s] TCP speed limit during transits
    joint_step: float  # [rad] largest joint change between trajectory points
    ik_attempts: int  # IK seeds tried for a collision-free solution of a TCP pose
    max_lift: float  # [m] largest accepted lift before planning
    poses: dict[str, NamedPose]

    @classmethod
    def from_dict(cls, cfg: dict[str, Any]) -> TransitConfig:
        p = cfg.get("planner")
        if not isinstance(p, dict):
            raise ValueError("robot.yaml: planner: section is missing")
        scale = _number(p, "velocity_scale", "planner")
        if scale > 1.0:
            raise ValueError(f"planner.velocity_scale = {scale} must be <= 1")
        poses_raw = cfg.get("poses", {})
        if not isinstance(poses_raw, dict):
            raise ValueError(f"poses = {poses_raw!r}: expected a mapping of named poses")
        return cls(
            margin=_number(p, "margin", "planner", strict=False),
            tolerance=_number(p, "tolerance", "planner"),
            time_limit=_number(p, "time_limit", "planner"),
            seed=int(_number(p, "seed", "planner", strict=False)),
            velocity_scale=scale,
            ramp_time=_number(p, "ramp_time", "planner"),
            max_tcp_speed=_number(p, "max_tcp_speed", "planner"),
            joint_step=_number(p, "joint_step", "planner"),
            ik_attempts=int(_number(p, "ik_attempts", "planner", lo=1.0, strict=False)),
            max_lift=_number(p, "max_lift", "planner", strict=False),
            poses={str(n): _named_pose(str(n), v) for n, v in poses_raw.items()},
        )


def make_planner(model: Any, config: TransitConfig) -> Any:
    """core.MotionPlanner on `model` (core.ArmCollisionModel) with the config's settings."""
    from harness_learning import core

    return core.MotionPlanner(model, margin=config.margin, tolerance=config.tolerance,
                              time_limit=config.time_limit, seed=config.seed)


@dataclass(frozen=True)
class TransitGoal:
    """A MoveTo goal before resolution: exactly one of named, joints, pose."""

    named: str = ""
    joints: np.ndarray | None = None  # (7,) [rad]
    pose: np.ndarray | None = None  # (4, 4) TCP pose in panda_link0
    lift: float = 0.0  # [m] straight TCP rise along +z before planning
    time_limit: float = 0.0  # [s] 0: the config's


#: [s] wall-clock budget of one goal-pose IK solve. The kinematics' own limit (robot.yaml
#: ik_time_limit, 5 ms) suits the per-point solves of a path; a MoveTo goal is solved once, and
#: under load 5 ms could run out before the first restart and call a reachable pose out of
#: reach. Its restarts (ik_restarts) bound the work; this only keeps a stall from hanging.
GOAL_IK_TIME_LIMIT = 1.0


def collision_free_ik(kinematics: Any, planner: Any, pose: np.ndarray, seeds: list[np.ndarray],
                      attempts: int, seed: int = 0) -> np.ndarray:
    """Joints for the TCP pose (4, 4) that are valid for the planner: the given seeds first,
    then random ones; GoalError naming the pose when it is out of reach (the IK, with its own
    restarts, finds no solution) or every solution found is invalid (in collision)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(kinematics.lower), np.asarray(kinematics.upper)
    reason = ""
    where = ", ".join(f"{v:.3f}" for v in pose[:3, 3])
    for i in range(attempts):
        q0 = seeds[i] if i < len(seeds) else lo + rng.random(lo.size) * (hi - lo)
        try:
            q = np.asarray(kinematics.inverse(pose, q0, time_limit=GOAL_IK_TIME_LIMIT),
                           dtype=float)
        except ValueError as error:  # the IK's own random restarts found nothing: unreachable
            raise GoalError(f"goal pose at ({where}) m is out of reach: {error}") from error
        why = planner.why_invalid(q, "goal")
        if not why:
            return q
        reason = why
    raise GoalError(f"goal pose at ({where}) m has no collision-free IK solution in {attempts} "
                    f"attempts; last: {reason}")


def resolve_goal(goal: TransitGoal, config: TransitConfig, kinematics: Any, planner: Any,
                 q_current: np.ndarray) -> np.ndarray:
    """The goal's joints (7,) [rad]; GoalError naming the field for a bad goal."""
    given = [bool(goal.named), goal.joints is not None, goal.pose is not None]
    if sum(given) != 1:
        raise GoalError("move_to goal needs exactly one of named, joints, pose; got "
                        f"{sum(given)}")
    if not math.isfinite(goal.lift) or not 0.0 <= goal.lift <= config.max_lift:
        raise GoalError(f"move_to.lift = {goal.lift} m must lie in [0, {config.max_lift}] m")
    if goal.named:
        if goal.named not in config.poses:
            raise GoalError(f"move_to.named = '{quote(goal.named)}' is not a pose of config "
                            "poses: "
                            f"{sorted(config.poses)}")
        named = config.poses[goal.named]
        if named.joints is not None:
            return named.joints.copy()
        pose = pose_matrix(named.position, named.orientation)
    elif goal.joints is not None:
        q = np.asarray(goal.joints, dtype=float)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise GoalError(f"move_to.joints = {quote(q.tolist())}: expected 7 finite values "
                            "[rad]")
        return q
    else:
        pose = np.asarray(goal.pose, dtype=float)
    seeds = [np.asarray(q_current, dtype=float), np.asarray(kinematics.rest_posture)]
    return collision_free_ik(kinematics, planner, pose, seeds, config.ik_attempts, config.seed)


def densify(vertices: np.ndarray, joint_step: float) -> np.ndarray:
    """(K, 7) points along the vertex path, no joint changing by more than joint_step [rad]."""
    vertices = np.asarray(vertices, dtype=float)
    points = [vertices[0]]
    for a, b in itertools.pairwise(vertices):
        n = max(1, math.ceil(float(np.max(np.abs(b - a))) / joint_step))
        points += [a + (b - a) * (i / n) for i in range(1, n + 1)]
    return np.asarray(points)


def time_parametrize(kinematics: Any, joints: np.ndarray, config: TransitConfig
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Times (K,) [s] and TCP positions (K, 3) [m] for the dense joint points (K, 7).

    Each segment's shortest duration keeps every joint at <= velocity_scale * its limit and the
    TCP at <= max_tcp_speed; the path is then traversed with a trapezoidal profile of that
    "full-speed time" u (du/dt <= 1), ramping up and down over ramp_time.
    """
    joints = np.asarray(joints, dtype=float)
    positions = np.array([np.asarray(kinematics.forward(q))[:3, 3] for q in joints])
    vmax = config.velocity_scale * np.asarray(kinematics.velocity_limits, dtype=float)
    dq = np.abs(np.diff(joints, axis=0))
    dp = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    du = np.maximum(np.max(dq / vmax, axis=1), dp / config.max_tcp_speed)
    u = np.concatenate([[0.0], np.cumsum(du)])
    total, ramp = float(u[-1]), config.ramp_time
    accel = 1.0 / ramp  # [1/s] of the path parameter u (u in seconds at full speed)
    if total >= ramp:  # trapezoid: ramp up over ramp_time, cruise, ramp down
        u_ramp = 0.5 * ramp
        duration = total + ramp
        t = np.where(u < u_ramp, np.sqrt(2.0 * u / accel),
                     np.where(u <= total - u_ramp, ramp + (u - u_ramp),
                              duration - np.sqrt(2.0 * np.maximum(total - u, 0.0) / accel)))
    else:  # triangle: never reaches full speed
        duration = 2.0 * math.sqrt(total / accel)
        t = np.where(u <= 0.5 * total, np.sqrt(2.0 * u / accel),
                     duration - np.sqrt(2.0 * np.maximum(total - u, 0.0) / accel))
    return t, positions


@dataclass(frozen=True)
class TransitPlan:
    """A planned and timed transit."""

    plan: Plan  # the trajectory (times, joints, TCP positions), one "waypoint": the goal
    vertices: np.ndarray  # (V, 7) [rad] planner path vertices (after the lift)
    goal_joints: np.ndarray  # (7,) [rad]
    planning_time: float  # [s] of the core planner
    lift_points: int  # trajectory points of the initial lift (0: none)


def plan_transit(kinematics: Any, planner: Any, q_start: np.ndarray, goal: TransitGoal,
                 config: TransitConfig) -> TransitPlan:
    """Resolves, plans and times a transit from q_start (7,) [rad]; GoalError on failure."""
    q_start = np.asarray(q_start, dtype=float)
    q_goal = resolve_goal(goal, config, kinematics, planner, q_start)
    lift = np.empty((0, 7))
    if goal.lift > 0.0:
        tcp = np.asarray(kinematics.forward(q_start))
        target = tcp[:3, 3] + np.array([0.0, 0.0, goal.lift])
        try:
            path = kinematics.cartesian_path(q_start, target.reshape(1, 3),
                                             matrix_to_quaternion(tcp[:3, :3]))
        except ValueError as error:
            raise GoalError(f"move_to.lift = {goal.lift} m is not reachable: {error}") from error
        lift = np.asarray(path.joints, dtype=float)
        q_start = lift[-1]
    try:
        result = planner.plan(q_start, q_goal,
                              time_limit=goal.time_limit if goal.time_limit > 0 else None)
    except (ValueError, RuntimeError) as error:
        where = " after the lift" if lift.size else ""
        raise GoalError(f"transit planning failed{where}: {error}") from error
    vertices = np.asarray(result.path, dtype=float)
    dense = densify(vertices, config.joint_step)
    if lift.size:
        dense = np.vstack([lift, dense[1:]])
    times, positions = time_parametrize(kinematics, dense, config)
    plan = Plan(times=times, joints=dense, positions=positions,
                waypoint_indices=np.array([len(dense) - 1]))
    return TransitPlan(plan=plan, vertices=vertices, goal_joints=q_goal,
                       planning_time=float(result.planning_time), lift_points=len(lift))
