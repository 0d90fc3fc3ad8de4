"""alignment_node: finds the board's ArUco marker with the wrist camera and realigns the tasks.

Services (std_srvs/Trigger; ``message`` is a JSON object with the numbers):
* ``~calibrate``: move the arm to the marker-view pose (ExecutePath through the learning
  server; its lift starts at the first joint state stamped after the fingers opened),
  capture ``capture.detections`` wrist images, T_world_marker = FK(q at the image's stamp)
  · hand-eye · T_camera_marker averaged over them; store it with the tasks (and their points
  in the marker frame) in STORE_DIR/alignment.yaml. Reply: T_world_marker, marker
  position [m], reprojection errors [px], cycle_time [s] (ROS time: move, capture, detect).
* ``~realign``: the same capture; the board shift since calibration (x, y, z [m], yaw, tilt
  [deg]) and every task carried along, written as STORE_DIR/tasks/<task>.yaml (task-file
  format, panda_link0). Reply: shift, T_world_marker, task files, cycle_time [s].
The ``board`` frame (the marker frame, child of panda_link0) is broadcast with a latched static
tf2 broadcaster and updated on every calibrate/realign.

Parameters (private): config (config/alignment.yaml), robot (config/robot.yaml), store_dir
(directory of alignment.yaml and tasks/), tasks (list of task files), execute_action
(/learning_server/execute_path), image_topic, camera_info_topic, board_frame (board),
base_frame (panda_link0), release_service (/sim_node/release; "" = none).

Before each move to the marker view the fingers are opened through release_service when that
service exists (the simulation's fingers start closed on a bundle, which the move would drag
up against the force limit); on the robot, where it does not, the user opens the gripper. A
failed move says what most likely stopped it.

Under use_sim_time rospy reads 0 until the node's first /clock message (sim_node's clock starts
at ~4.8 s): a cycle starts only once the clock runs (waited for up to CLOCK_START_TIMEOUT wall
seconds, else refused naming /clock; harness_learning.execution.arm_state.wait_for_clock), and every
instant it counts from (the cycle's start, the view move's fresh joint state, the capture's
fresh images and its deadline) is a reading of the running clock, never 0.
"""

from __future__ import annotations

import bisect
import json
import threading
from pathlib import Path

import actionlib
import numpy as np
import rospy
import tf2_ros
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_srvs.srv import Trigger, TriggerResponse

from harness_learning.alignment.config import AlignmentConfig, load_alignment_config
from harness_learning.alignment.marker import MarkerNotFoundError, average_poses, detect_marker
from harness_learning.alignment.realignment import AlignmentRecord, shift_parameters
from harness_learning.execution.arm_state import CLOCK_START_TIMEOUT, goal_since, wait_for_clock
from harness_learning.execution.planning import fresh_start_state
from harness_learning.execution.validation import GoalError
from harness_learning.msg import ExecutePathAction, ExecutePathGoal
from harness_learning.robot.config import load_robot_config
from harness_learning.robot.description import panda_kinematics
from harness_learning.ros import convert
from harness_learning.tasks import path as hl_path

PACKAGE_ROOT = Path(__file__).resolve().parents[3]
JOINT_STATE_WAIT = 1.0  # [s] ROS time: longest wait for a joint state newer than the release


class AlignmentError(RuntimeError):
    """A calibrate/realign cycle could not finish; the message says which step failed."""


class AlignmentNode:
    """See the module docstring."""

    def __init__(self, config: AlignmentConfig, robot_yaml: str, store_dir: Path,
                 task_files: list[str]) -> None:
        self.config = config
        self.store_dir = store_dir
        self.record_file = store_dir / "alignment.yaml"
        self.tasks = {t.name: t for t in (hl_path.load_task(f) for f in task_files)}
        self.robot = load_robot_config(robot_yaml)  # config/robot.yaml, read once
        self.kinematics = panda_kinematics(self.robot)
        self.hand_eye = config.hand_eye.matrix
        self.image_topic = rospy.get_param("~image_topic", "/wrist_camera/image_raw")
        self.info_topic = rospy.get_param("~camera_info_topic", "/wrist_camera/camera_info")
        self.base_frame = rospy.get_param("~base_frame", self.robot.arm.base_frame)
        self.board_frame = rospy.get_param("~board_frame", "board")
        self.release_service = rospy.get_param("~release_service", "/sim_node/release")
        self._released_by = ""  # the release service called before the last move, if any
        self._busy = threading.Lock()
        self._lock = threading.Lock()
        self._joint_stamps: list[float] = []
        self._joints: list[np.ndarray] = []
        self._images: list[Image] = []
        self._info: CameraInfo | None = None
        self._broadcaster = tf2_ros.StaticTransformBroadcaster()
        self._execute = actionlib.SimpleActionClient(
            rospy.get_param("~execute_action", "/learning_server/execute_path"),
            ExecutePathAction)
        self.record: AlignmentRecord | None = None
        if self.record_file.exists():
            self.record = AlignmentRecord.load(self.record_file)
            self._broadcast(self.record.current)
            rospy.loginfo("alignment_node: loaded the calibration in %s", self.record_file)
        rospy.Subscriber("/joint_states", JointState, self._on_joints, queue_size=50)
        self._services = [rospy.Service("~calibrate", Trigger, self._wrap(self.calibrate)),
                          rospy.Service("~realign", Trigger, self._wrap(self.realign))]

    # --- callbacks ---------------------------------------------------------------------------
    def _on_joints(self, msg: JointState) -> None:
        try:
            q = convert.joint_positions(msg, self.robot.arm.joint_names)
        except ValueError:
            return
        with self._lock:
            self._joint_stamps.append(msg.header.stamp.to_sec())
            self._joints.append(q)
            if len(self._joints) > 2000:
                del self._joint_stamps[:1000], self._joints[:1000]

    def _on_image(self, msg: Image) -> None:
        with self._lock:
            self._images.append(msg)

    def _on_info(self, msg: CameraInfo) -> None:
        with self._lock:
            self._info = msg

    def _joints_at(self, t: float) -> np.ndarray:
        with self._lock:
            i = bisect.bisect_left(self._joint_stamps, t)
            near = [j for j in (i - 1, i) if 0 <= j < len(self._joints)]
            if not near:
                raise AlignmentError("no /joint_states received")
            j = min(near, key=lambda k: abs(self._joint_stamps[k] - t))
            skew = abs(self._joint_stamps[j] - t)
            q = self._joints[j].copy()
        if skew > self.config.capture.max_joint_skew:
            raise AlignmentError(f"no joint state within {self.config.capture.max_joint_skew} s "
                                 f"of the image at t = {t:.3f} s (nearest {skew:.3f} s away)")
        return q

    # --- the cycle ---------------------------------------------------------------------------
    def _clock_time(self) -> float:
        """[s] ROS time now, once the clock runs (arm_state.wait_for_clock, up to
        CLOCK_START_TIMEOUT wall seconds): AlignmentError naming /clock when it does not."""
        try:
            now, waited = wait_for_clock(rospy.get_time, rospy.is_shutdown, CLOCK_START_TIMEOUT)
        except GoalError as error:
            raise AlignmentError(f"{error} (alignment_node)") from error
        if waited is not None:
            rospy.loginfo("alignment_node: a request came before the first /clock; waited "
                          "%.3f s (wall) for it, t = %.3f s", waited, now)
        return now

    def _current_joints(self, since: float) -> np.ndarray:
        """(7,) [rad] the first joint state stamped after since [s] (ROS time), waited for up
        to JOINT_STATE_WAIT: an older one may show the arm before the fingers opened or
        the simulation was reset (the rule of the learning server's start state,
        execution.fresh_start_state). A since of 0 (taken before the first /clock) counts
        from the clock's first reading (arm_state.goal_since)."""
        start = goal_since(since, self._clock_time())
        if start is None:  # not reached: _clock_time returns only a reading > 0
            raise AlignmentError("the ROS clock reads 0 (use_sim_time, no /clock yet)")
        since = start
        while True:
            with self._lock:
                stamp = self._joint_stamps[-1] if self._joint_stamps else None
                q = self._joints[-1].copy() if self._joints else None
            try:
                if fresh_start_state(stamp, since, rospy.get_time(), JOINT_STATE_WAIT):
                    return q
            except GoalError as error:
                latest = "none" if stamp is None else f"the latest at t = {stamp:.3f} s"
                raise AlignmentError(f"no /joint_states stamped after t = {since:.3f} s "
                                     f"(the view move's start) within {JOINT_STATE_WAIT} s "
                                     f"({latest}): cannot plan the view move from where the "
                                     "arm is") from error
            if rospy.is_shutdown():
                raise AlignmentError("shut down while waiting for /joint_states")
            rospy.sleep(0.002)

    def _move_to_view(self) -> None:
        view = self.config.view
        q = self._current_joints(self._clock_time())
        tcp = np.asarray(self.kinematics.forward(q), dtype=float)[:3, 3]
        lift = tcp + np.array([0.0, 0.0, view.lift if view.lift > 0.0 else 0.01])
        waypoints = tuple(hl_path.Waypoint(tuple(float(v) for v in p))
                          for p in (lift, np.asarray(view.position)))
        request = hl_path.Path(waypoints, name="marker_view", frame=self.base_frame,
                               orientation=view.orientation, speed=view.speed)
        if not self._execute.wait_for_server(rospy.Duration(10.0)):
            raise AlignmentError(f"ExecutePath server {self._execute.action_client.ns} is not "
                                 "available")
        self._execute.send_goal(ExecutePathGoal(path=convert.tool_path_to_msg(request)))
        if not self._execute.wait_for_result(rospy.Duration(60.0)):
            self._execute.cancel_goal()
            raise AlignmentError("the move to the marker-view pose timed out (60 s)")
        result = self._execute.get_result()
        if result is None or not result.success:
            why = "no result" if result is None else result.message
            raise AlignmentError(f"the move to the marker-view pose failed: {why}"
                                 + self._move_failure_cause(why))
        rospy.sleep(view.settle)

    def _capture(self) -> tuple[np.ndarray, list[float]]:
        """Averaged T_world_marker (4×4) and the per-image reprojection errors [px]."""
        n = self.config.capture.detections
        with self._lock:
            self._images = []
        after = self._clock_time()
        subs = [rospy.Subscriber(self.image_topic, Image, self._on_image, queue_size=n),
                rospy.Subscriber(self.info_topic, CameraInfo, self._on_info, queue_size=1)]
        deadline = after + self.config.capture.timeout
        fresh: list[Image] = []
        try:
            while not rospy.is_shutdown():
                with self._lock:
                    fresh = [m for m in self._images if m.header.stamp.to_sec() >= after]
                if len(fresh) >= n and self._info is not None:
                    break
                if rospy.get_time() > deadline:
                    raise AlignmentError(f"only {len(fresh)} of {n} wrist images (and camera_info "
                                         f"{'seen' if self._info else 'missing'}) within "
                                         f"{self.config.capture.timeout} s on {self.image_topic}")
                rospy.sleep(0.01)
        finally:
            for sub in subs:
                sub.unregister()
        if self._info is None or len(fresh) < n:
            raise AlignmentError("shut down while capturing")
        k, dist = convert.camera_info_to_arrays(self._info)
        poses, errors = [], []
        for i, image in enumerate(fresh[:n]):
            q = self._joints_at(image.header.stamp.to_sec())
            T_world_camera = (np.asarray(self.kinematics.forward_link(
                q, self.config.hand_eye.parent_link), dtype=float) @ self.hand_eye)
            try:
                detection = detect_marker(convert.image_to_bgr(image), k, dist, self.config.marker)
            except MarkerNotFoundError as error:
                raise AlignmentError(f"wrist image {i + 1} of {n}: {error}") from error
            poses.append(T_world_camera @ detection.T_camera_marker)
            errors.append(round(detection.reprojection_error, 4))
        return average_poses(poses), errors

    def _open_fingers(self) -> None:
        """Calls release_service (std_srvs/Trigger) when it exists; AlignmentError if it fails."""
        self._released_by = ""
        if not self.release_service:
            return
        try:
            rospy.wait_for_service(self.release_service, timeout=1.0)
        except rospy.ROSException:
            return  # the robot: no such service; the user opens the gripper
        try:
            reply = rospy.ServiceProxy(self.release_service, Trigger)()
        except rospy.ServiceException as error:
            raise AlignmentError(f"could not open the fingers through {self.release_service}: "
                                 f"{error}; release the bundle before calibrating") from error
        if not reply.success:
            raise AlignmentError(f"could not open the fingers through {self.release_service}: "
                                 f"{reply.message}; release the bundle before calibrating")
        self._released_by = self.release_service

    def _move_failure_cause(self, why: str) -> str:
        """What most likely stopped the view move, for the error message."""
        if "force" not in why.lower():
            return ""
        fingers = (f"the fingers were opened through {self._released_by}, so a bundle may be "
                   "caught or the arm pressing on the board" if self._released_by else
                   "the fingers may still hold a cable bundle (no release service "
                   f"{self.release_service or '(none set)'} to open them)")
        return (f" — the arm met resistance on its way to the view pose: {fingers}. Open the "
                "gripper (release the bundle), move the arm clear of the board, then call "
                "~calibrate (or ~realign) again")

    def _cycle(self) -> tuple[np.ndarray, list[float], float]:
        start = self._clock_time()
        self._open_fingers()
        self._move_to_view()
        pose, errors = self._capture()
        return pose, errors, rospy.get_time() - start

    def _broadcast(self, T_world_marker: np.ndarray) -> None:
        self._broadcaster.sendTransform(convert.matrix_to_transform(
            T_world_marker, self.base_frame, self.board_frame, rospy.Time.now()))

    def calibrate(self) -> dict:
        pose, errors, cycle = self._cycle()
        self.record = AlignmentRecord(pose, pose, dict(self.tasks), self.config.planar)
        self.record.save(self.record_file)
        self._broadcast(pose)
        rospy.loginfo("alignment_node: calibrated, marker at %s m (%.1f s)",
                      np.round(pose[:3, 3], 4).tolist(), cycle)
        return {"T_world_marker": pose.tolist(), "marker_position": pose[:3, 3].tolist(),
                "reprojection_error_px": errors, "cycle_time": cycle,
                "record": str(self.record_file)}

    def realign(self) -> dict:
        if self.record is None:
            raise AlignmentError(f"not calibrated: call ~calibrate first (no {self.record_file})")
        pose, errors, cycle = self._cycle()
        moved = float(np.linalg.norm(pose[:3, 3] - self.record.calibrated[:3, 3]))
        if moved > self.config.max_shift:
            raise AlignmentError(f"the marker moved {moved:.3f} m since calibration, more than "
                                 f"realign.max_shift = {self.config.max_shift} m")
        self.record.current = pose
        files = {}
        for name, task in self.record.realigned_tasks().items():
            files[name] = str(self.store_dir / "tasks" / f"{name}.yaml")
            Path(files[name]).parent.mkdir(parents=True, exist_ok=True)
            hl_path.save_task(task, files[name])
        self.record.save(self.record_file)
        self._broadcast(pose)
        shift = shift_parameters(self.record.shift)
        rospy.loginfo("alignment_node: board shifted by x %+.4f m, y %+.4f m, yaw %+.3f deg "
                      "since calibration (%.1f s)", shift["x"], shift["y"], shift["yaw_deg"],
                      cycle)
        return {"shift": shift, "T_world_marker": pose.tolist(), "reprojection_error_px": errors,
                "cycle_time": cycle, "tasks": files, "record": str(self.record_file)}

    def _wrap(self, fn):
        def handle(_request) -> TriggerResponse:
            if not self._busy.acquire(blocking=False):
                return TriggerResponse(False, json.dumps({"error": "a cycle is running"}))
            try:
                return TriggerResponse(True, json.dumps(fn()))
            except (AlignmentError, ValueError, OSError) as error:
                rospy.logerr("alignment_node: %s", error)
                return TriggerResponse(False, json.dumps({"error": str(error)}))
            finally:
                self._busy.release()
        return handle


def main() -> None:
    """Entry point of nodes/alignment_node."""
    rospy.init_node("alignment_node")
    config_file = rospy.get_param("~config", str(PACKAGE_ROOT / "config" / "alignment.yaml"))
    robot = rospy.get_param("~robot", str(PACKAGE_ROOT / "config" / "robot.yaml"))
    store = Path(rospy.get_param("~store_dir", str(PACKAGE_ROOT / "runs" / "alignment")))
    tasks = rospy.get_param("~tasks", sorted(str(p) for p in
                                             (PACKAGE_ROOT / "config" / "tasks").glob("*.yaml")))
    try:
        node = AlignmentNode(load_alignment_config(config_file), robot, store, list(tasks))
    except (ValueError, OSError, KeyError) as error:
        rospy.logfatal("alignment_node: cannot start: %s", error)
        raise SystemExit(1) from error
    rospy.loginfo("alignment_node: %d tasks, store %s", len(node.tasks), store)
    rospy.spin()
