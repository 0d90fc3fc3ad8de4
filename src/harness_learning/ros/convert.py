"""Message <-> core conversions: the one place ROS messages meet numpy and the pure code.

Each function converts one message type in one direction (the pure modules never see a
message): harness_learning/Path <-> :class:`harness_learning.execution.validation.PathRequest` (the
server's goal: ``path_*``) and <-> :class:`harness_learning.tasks.path.Path` (the learner's tool
path: ``tool_path_*``), joint trajectories and states, wrenches, transforms, poses, and
sensor_msgs/Image <-> numpy through cv_bridge. Units and frames are those of the messages:
metres, radians, seconds, newtons; quaternions (x, y, z, w). Bad input raises ValueError
naming the field and the value.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import rospy
from cv_bridge import CvBridge, CvBridgeError
from geometry_msgs.msg import (
    Point,
    PoseStamped,
    Quaternion,
    TransformStamped,
    Wrench,
    WrenchStamped,
)
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from harness_learning.common.rotations import matrix_to_quaternion, quaternion_to_matrix
from harness_learning.execution.validation import PathRequest
from harness_learning.msg import Path, Waypoint
from harness_learning.tasks import path as hl_path

_BRIDGE = CvBridge()
MONO_ENCODINGS = ("mono8", "8UC1")  # encodings accepted for masks (0/255 uint8)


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


def tool_path_to_msg(path: hl_path.Path, stamp: rospy.Time | None = None) -> Path:
    """harness_learning.tasks.path.Path -> Path.msg (frame, name, orientation, speed, each point's
    position and mutable flag; the mutation bounds are not part of the message)."""
    request = PathRequest(frame=path.frame, positions=path.positions,
                          orientation=np.asarray(path.orientation, dtype=float),
                          speed=float(path.speed), name=path.name)
    return path_to_msg(request, [wp.mutable for wp in path.waypoints], stamp)


def tool_path_from_msg(msg: Path, template: hl_path.Path | None = None,
                  default_bound: float = 0.0) -> hl_path.Path:
    """Path.msg -> tasks.path.Path. The message carries no bounds: with ``template``
    (same number of points) the bounds and box centres are taken from it; otherwise mutable
    points get ``default_bound`` [m] around their message position."""
    request = path_from_msg(msg)
    n = len(request.positions)
    if template is not None and len(template) != n:
        raise ValueError(f"message has {n} waypoints, template path {len(template)}")
    points = []
    for i, (position, m) in enumerate(zip(request.positions, msg.waypoints, strict=True)):
        pos = tuple(float(v) for v in position)
        if template is not None:
            points.append(replace(template.waypoints[i], position=pos, mutable=bool(m.mutable)))
        else:
            points.append(hl_path.Waypoint(pos, mutable=bool(m.mutable),
                                           bound=default_bound if m.mutable else 0.0))
    return hl_path.Path(tuple(points), name=request.name, frame=request.frame,
                        orientation=tuple(request.orientation), speed=request.speed)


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
    matrix = np.eye(4)
    matrix[:3, :3] = quaternion_to_matrix([q.x, q.y, q.z, q.w])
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


def pose_stamped(position: Sequence[float], orientation: Sequence[float], frame_id: str,
                 stamp: rospy.Time | None = None) -> PoseStamped:
    """Position (3,) [m] and orientation (x, y, z, w) in frame_id -> PoseStamped."""
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp if stamp is not None else rospy.Time(0)
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (float(v) for v in np.asarray(position, dtype=float).reshape(3))
    o.x, o.y, o.z, o.w = (float(v) for v in np.asarray(orientation, dtype=float).reshape(4))
    return msg


def pose_from_msg(msg: PoseStamped) -> tuple[np.ndarray, np.ndarray]:
    """PoseStamped -> (position (3,) [m], orientation (4,) x, y, z, w) in msg.header.frame_id."""
    p, o = msg.pose.position, msg.pose.orientation
    return np.array([p.x, p.y, p.z], dtype=float), np.array([o.x, o.y, o.z, o.w], dtype=float)


def _header(frame_id: str, stamp: rospy.Time | None) -> Header:
    return Header(frame_id=frame_id, stamp=stamp if stamp is not None else rospy.Time(0))


def _unpadded(msg: Image) -> Image:
    """The image with rows of exactly width × pixel bytes: Debian's cv_bridge (Python) reads
    the data as if ``step`` had no row padding, so padded rows are cut here first."""
    try:
        dtype, channels = _BRIDGE.encoding_to_dtype_with_channels(msg.encoding)
    except (CvBridgeError, TypeError, ValueError) as error:
        raise ValueError(f"image encoding {msg.encoding[:200]!r} is unknown: "
                         f"{str(error)[:200]}") from None
    row = msg.width * channels * np.dtype(dtype).itemsize
    if msg.step < row or len(msg.data) < msg.height * msg.step:
        raise ValueError(f"image {msg.width}x{msg.height} {msg.encoding[:200]!r}: step "
                         f"{msg.step} and {len(msg.data)} data bytes are too few "
                         f"(rows of {row} bytes)")
    if msg.step == row and len(msg.data) == msg.height * row:
        return msg
    rows = np.frombuffer(msg.data, dtype=np.uint8, count=msg.height * msg.step)
    data = rows.reshape(msg.height, msg.step)[:, :row].tobytes()
    return Image(header=msg.header, height=msg.height, width=msg.width, encoding=msg.encoding,
                 is_bigendian=msg.is_bigendian, step=row, data=data)


def image_to_bgr(msg: Image) -> np.ndarray:
    """sensor_msgs/Image of any colour or grey 8-bit encoding cv_bridge knows (bgr8, rgb8,
    mono8, bgra8, ...) -> H×W×3 BGR uint8 array; ValueError naming the encoding otherwise."""
    try:
        return np.asarray(_BRIDGE.imgmsg_to_cv2(_unpadded(msg), desired_encoding="bgr8"))
    except (CvBridgeError, TypeError, ValueError) as error:
        raise ValueError(f"image ({msg.width}x{msg.height}, encoding {msg.encoding[:200]!r}) "
                         f"cannot be read as bgr8: {str(error)[:200]}") from None


def mask_to_array(msg: Image) -> np.ndarray:
    """sensor_msgs/Image mono8 (0/255) -> H×W uint8 array (row padding of ``step`` dropped);
    ValueError naming the encoding when it is not mono8 / 8UC1 (a mask is never converted)."""
    if msg.encoding not in MONO_ENCODINGS:
        raise ValueError(f"mask encoding must be mono8, got {msg.encoding[:200]!r}")
    try:
        return np.array(_BRIDGE.imgmsg_to_cv2(_unpadded(msg), desired_encoding="mono8"),
                        dtype=np.uint8)
    except (CvBridgeError, TypeError, ValueError) as error:
        raise ValueError(f"mask ({msg.width}x{msg.height}) is unreadable: "
                         f"{str(error)[:200]}") from None


def bgr_to_image(bgr: np.ndarray, frame_id: str, stamp: rospy.Time | None = None) -> Image:
    """H×W×3 BGR uint8 array -> sensor_msgs/Image bgr8 in frame_id."""
    array = np.asarray(bgr)
    if array.ndim != 3 or array.shape[2] != 3 or array.dtype != np.uint8:
        raise ValueError(f"bgr image must be H×W×3 uint8, got shape {array.shape} "
                         f"dtype {array.dtype}")
    msg = _BRIDGE.cv2_to_imgmsg(np.ascontiguousarray(array), encoding="bgr8")
    msg.header = _header(frame_id, stamp)
    return msg


def mask_to_image(mask: np.ndarray, header: Header | None = None) -> Image:
    """H×W uint8 mask (0/255) -> sensor_msgs/Image mono8 with the given header."""
    array = np.asarray(mask)
    if array.ndim != 2 or array.dtype != np.uint8:
        raise ValueError(f"mask must be H×W uint8, got shape {array.shape} dtype {array.dtype}")
    msg = _BRIDGE.cv2_to_imgmsg(np.ascontiguousarray(array), encoding="mono8")
    if header is not None:
        msg.header = header
    return msg


def camera_info_msg(width: int, height: int, camera_matrix: np.ndarray, frame_id: str,
                    stamp: rospy.Time | None = None) -> CameraInfo:
    """Ideal pinhole CameraInfo: image size [px], intrinsics K (3, 3) [px], no distortion
    (plumb_bob, D = 0), R = I, P = [K | 0]."""
    k = np.asarray(camera_matrix, dtype=float).reshape(3, 3)
    msg = CameraInfo()
    msg.header = _header(frame_id, stamp)
    msg.width, msg.height = int(width), int(height)
    msg.distortion_model = "plumb_bob"
    msg.D = [0.0] * 5
    msg.K = k.reshape(-1).tolist()
    msg.R = np.eye(3).reshape(-1).tolist()
    msg.P = np.hstack((k, np.zeros((3, 1)))).reshape(-1).tolist()
    return msg


def camera_info_to_arrays(msg: CameraInfo) -> tuple[np.ndarray, np.ndarray | None]:
    """CameraInfo -> (K (3, 3) [px], distortion coefficients D (n,) or None when D is empty)."""
    k = np.asarray(msg.K, dtype=float).reshape(3, 3)
    return k, (np.asarray(msg.D, dtype=float) if len(msg.D) else None)
