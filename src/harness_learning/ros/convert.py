"""Message <-> core conversions: the one place ROS messages meet numpy and the pure code.

Each function converts one message type in one direction; helpers may add their own.
Units and frames are those of the messages: metres, radians, seconds, newtons; quaternions
(x, y, z, w).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rospy
from geometry_msgs.msg import Point, Quaternion, TransformStamped, Wrench, WrenchStamped
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from harness_learning.execution import PathRequest, matrix_to_quaternion
from harness_learning.msg import Path, Waypoint


def path_from_msg(msg: Path) -> PathRequest:
    """Path.msg -> PathRequest: positions (M, 3) [m] in msg.header.frame_id, orientation (4,)."""
    positions = np.array([[w.position.x, w.position.y, w.position.z] for w in msg.waypoints],
                         dtype=float).reshape(-1, 3)
    o = msg.orientation
    return PathRequest(frame=msg.header.frame_id, positions=positions,
                       orientation=np.array([o.x, o.y, o.z, o.w], dtype=float),
                       speed=float(msg.speed), name=msg.name)


def path_to_msg(request: PathRequest, mutable: Sequence[bool] | None = None,
                stamp: rospy.Time | None = None) -> Path:
    """PathRequest -> Path.msg; mutable gives each waypoint's flag (default all False)."""
    positions = np.asarray(request.positions, dtype=float).reshape(-1, 3)
    flags = [False] * len(positions) if mutable is None else list(mutable)
    if len(flags) != len(positions):
        raise ValueError(f"mutable has {len(flags)} flags for {len(positions)} waypoints")
    msg = Path()
    msg.header.frame_id = request.frame
    msg.header.stamp = stamp if stamp is not None else rospy.Time(0)
    msg.name = request.name
    msg.waypoints = [Waypoint(position=Point(*map(float, p)), mutable=bool(f))
                     for p, f in zip(positions, flags, strict=True)]
    msg.orientation = Quaternion(*map(float, request.orientation))
    msg.speed = float(request.speed)
    return msg


def joint_trajectory(joint_names: Sequence[str], times: np.ndarray, joints: np.ndarray,
                     stamp: rospy.Time | None = None) -> JointTrajectory:
    """JointTrajectory of positions only: times (K,) [s] from stamp, joints (K, n) [rad].

    stamp None (or zero) means "start now" to the controller.
    """
    times = np.asarray(times, dtype=float).reshape(-1)
    joints = np.asarray(joints, dtype=float).reshape(len(times), -1)
    if joints.shape[1] != len(joint_names):
        raise ValueError(f"joints has {joints.shape[1]} columns for {len(joint_names)} names")
    msg = JointTrajectory()
    msg.header.stamp = stamp if stamp is not None else rospy.Time(0)
    msg.joint_names = list(joint_names)
    msg.points = [JointTrajectoryPoint(positions=[float(v) for v in q],
                                       time_from_start=rospy.Duration.from_sec(float(t)))
                  for t, q in zip(times, joints, strict=True)]
    return msg


def joint_trajectory_to_arrays(msg: JointTrajectory, joint_names: Sequence[str]
                               ) -> tuple[np.ndarray, np.ndarray]:
    """JointTrajectory -> times (K,) [s] from the stamp, joints (K, n) [rad] in joint_names order.

    Raises ValueError naming a missing joint or a point without one position per joint.
    """
    missing = [n for n in joint_names if n not in msg.joint_names]
    if missing:
        raise ValueError(f"joint_names {list(msg.joint_names)} lack {missing}")
    order = [list(msg.joint_names).index(n) for n in joint_names]
    times = np.array([p.time_from_start.to_sec() for p in msg.points], dtype=float)
    rows = []
    for index, point in enumerate(msg.points):
        if len(point.positions) != len(msg.joint_names):
            raise ValueError(f"points[{index}].positions has {len(point.positions)} values "
                             f"for {len(msg.joint_names)} joints")
        rows.append([point.positions[i] for i in order])
    return times, np.array(rows, dtype=float).reshape(len(times), len(joint_names))


def joint_state_msg(joint_names: Sequence[str], positions: np.ndarray,
                    stamp: rospy.Time | None = None) -> JointState:
    """JointState with positions (n,) [rad]."""
    msg = JointState()
    msg.header.stamp = stamp if stamp is not None else rospy.Time(0)
    msg.name = list(joint_names)
    msg.position = [float(v) for v in positions]
    return msg


def joint_positions(msg: JointState, joint_names: Sequence[str]) -> np.ndarray:
    """JointState -> (n,) positions [rad] in joint_names order (other joints ignored)."""
    names = list(msg.name)
    missing = [n for n in joint_names if n not in names]
    if missing:
        raise ValueError(f"JointState names {names} lack {missing}")
    return np.array([msg.position[names.index(n)] for n in joint_names], dtype=float)


def wrench_to_array(msg: WrenchStamped | Wrench) -> np.ndarray:
    """WrenchStamped (or Wrench) -> (6,) [Fx, Fy, Fz, Tx, Ty, Tz] [N, N·m]."""
    w = msg.wrench if isinstance(msg, WrenchStamped) else msg
    return np.array([w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z],
                    dtype=float)


def array_to_wrench(values: np.ndarray, frame_id: str,
                    stamp: rospy.Time | None = None) -> WrenchStamped:
    """(6,) [Fx, Fy, Fz, Tx, Ty, Tz] [N, N·m] in frame_id -> WrenchStamped."""
    v = [float(x) for x in np.asarray(values, dtype=float).reshape(6)]
    msg = WrenchStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp if stamp is not None else rospy.Time(0)
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = v[:3]
    msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = v[3:]
    return msg


def transform_to_matrix(msg: TransformStamped) -> np.ndarray:
    """TransformStamped (parent <- child) -> (4, 4) homogeneous matrix T_parent_child."""
    t = msg.transform.translation
    q = msg.transform.rotation
    x, y, z, w = q.x, q.y, q.z, q.w
    matrix = np.eye(4)
    matrix[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    matrix[:3, 3] = [t.x, t.y, t.z]
    return matrix


def matrix_to_transform(matrix: np.ndarray, parent: str, child: str,
                        stamp: rospy.Time | None = None) -> TransformStamped:
    """(4, 4) T_parent_child -> TransformStamped (header.frame_id parent, child_frame_id child)."""
    m = np.asarray(matrix, dtype=float)
    msg = TransformStamped()
    msg.header.frame_id = parent
    msg.header.stamp = stamp if stamp is not None else rospy.Time(0)
    msg.child_frame_id = child
    msg.transform.translation.x, msg.transform.translation.y, msg.transform.translation.z = (
        float(v) for v in m[:3, 3])
    q = matrix_to_quaternion(m[:3, :3])
    r = msg.transform.rotation
    r.x, r.y, r.z, r.w = (float(v) for v in q)
    return msg
