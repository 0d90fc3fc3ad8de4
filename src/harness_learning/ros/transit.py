"""MoveTo action server: collision-free transit moves, served by the learning server node.

Action ~move_to (harness_learning/MoveTo; /learning_server/move_to). A goal names a pose of
config/robot.yaml `poses:`, or gives joints or a TCP pose. The transit is planned with the core
planner (harness_learning.transit) from the current /joint_states against the board scene
(harness_learning.scene), timed under the joint velocity limits, published on the same
controller command topic as ExecutePath and followed by the LearningServer's own monitor loop:
the same cancel, force-limit, sensor and joint-state timeouts, settle timeout and
hold-on-every-stop. The planned TCP path is drawn on /harness/transit (MarkerArray, ns
"transit"). One motion at a time: a MoveTo goal is refused while a motion is executing.

Parameters (private, the learning server's): the keys of config/robot.yaml (`planner:`,
`poses:`), ~board (config/board.yaml path; default the package's); /robot_description.
"""

from __future__ import annotations

from typing import Any

import actionlib
import numpy as np
import rospy
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import MarkerArray

from harness_learning import core, scene
from harness_learning.execution import (
    QUATERNION_TOLERANCE,
    ForceRecorder,
    GoalError,
    joint_error,
)
from harness_learning.msg import MoveToAction, MoveToFeedback, MoveToGoal, MoveToResult
from harness_learning.ros.learning_server import Execution, LearningServer
from harness_learning.ros.path_markers import line_strip
from harness_learning.transit import (
    TransitConfig,
    TransitGoal,
    make_planner,
    plan_transit,
    pose_matrix,
)

MARKER_TOPIC = "/harness/transit"
MARKER_NS = "transit"
MARKER_COLOR = ColorRGBA(0.1, 0.45, 0.95, 1.0)
MARKER_WIDTH = 0.004  # [m]


class _MoveToActionAdapter:
    """The MoveTo action as LearningServer's monitor loop expects its action server."""

    def __init__(self, action: actionlib.SimpleActionServer) -> None:
        self._action = action

    def is_preempt_requested(self) -> bool:
        return self._action.is_preempt_requested()

    def set_preempted(self, result: MoveToResult, text: str = "") -> None:
        self._action.set_preempted(result, text)

    def set_aborted(self, result: MoveToResult, text: str = "") -> None:
        self._action.set_aborted(result, text)

    def set_succeeded(self, result: MoveToResult, text: str = "") -> None:
        self._action.set_succeeded(result, text)

    def publish_feedback(self, feedback: Any) -> None:
        self._action.publish_feedback(MoveToFeedback(progress=feedback.progress))


class _MonitorView:
    """LearningServer's monitor and stop code run for a MoveTo goal.

    Attribute reads fall through to the learning server (its lock, joint state, config, hold
    command); only the action server and the success step are the transit's own.
    """

    _monitor = LearningServer._monitor
    _stop = LearningServer._stop

    def __init__(self, server: LearningServer, action: actionlib.SimpleActionServer) -> None:
        self._learning_server = server
        self._server = _MoveToActionAdapter(action)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._learning_server, name)

    def _finish_success(self, execution: Execution, result: MoveToResult) -> None:
        with self._lock:
            execution.recording = False
        result.success = True
        rospy.loginfo(f"learning_server: transit done in {result.duration:.3f} s")
        self._server.set_succeeded(result)


class TransitServer:
    """The MoveTo action server; see the module docstring."""

    def __init__(self, server: LearningServer, config: TransitConfig, planner: Any) -> None:
        self._ls = server
        self._config = config
        self._planner = planner
        self._marker_pub = rospy.Publisher(MARKER_TOPIC, MarkerArray, queue_size=1, latch=True)
        self._action = actionlib.SimpleActionServer("~move_to", MoveToAction,
                                                    execute_cb=self._execute, auto_start=False)
        self._action.register_preempt_callback(server._on_preempt)
        self._view = _MonitorView(server, self._action)

    @classmethod
    def from_params(cls, server: LearningServer) -> TransitServer:
        """Builds the scene and the planner from the node's parameters and starts serving."""
        try:
            config = TransitConfig.from_dict(rospy.get_param("~"))
            board_yaml = rospy.get_param("~board", "") or scene.default_board_yaml()
            boxes = scene.load_scene(board_yaml)
            model = scene.collision_model(rospy.get_param("/robot_description"), boxes)
        except (KeyError, OSError, ValueError) as error:
            rospy.logfatal(f"learning_server: bad transit configuration: {error}")
            raise SystemExit(1) from error
        transit = cls(server, config, make_planner(model, config))
        transit._action.start()
        rospy.loginfo(f"learning_server: serving {rospy.resolve_name('~move_to')} "
                      f"({len(boxes)} scene boxes, margin {config.margin} m)")
        return transit

    def _goal(self, msg: MoveToGoal) -> TransitGoal:
        joints = np.asarray(msg.joints, dtype=float) if len(msg.joints) else None
        pose = None
        if msg.pose.header.frame_id:
            p, o = msg.pose.pose.position, msg.pose.pose.orientation
            quat = np.array([o.x, o.y, o.z, o.w])
            norm = float(np.linalg.norm(quat))
            if not np.isfinite(norm) or abs(norm - 1.0) > QUATERNION_TOLERANCE:
                raise GoalError(f"move_to.pose.orientation {quat.tolist()} has norm {norm:.6f}; "
                                "a unit quaternion is needed")
            pose = pose_matrix(np.array([p.x, p.y, p.z]), quat)
            if not np.all(np.isfinite(pose)):
                raise GoalError("move_to.pose.position must be finite")
            frame = msg.pose.header.frame_id
            if frame != self._ls._config.base_frame:
                try:
                    pose = self._ls._lookup(frame) @ pose
                except LookupError as error:
                    raise GoalError(f"move_to.pose.header.frame_id '{frame}' is unknown: "
                                    f"{error}") from error
        return TransitGoal(named=msg.named, joints=joints, pose=pose, lift=float(msg.lift),
                           time_limit=float(msg.time_limit))

    def _publish_markers(self, positions: np.ndarray) -> None:
        marker = line_strip(positions, MARKER_NS, 0, MARKER_COLOR, MARKER_WIDTH,
                            self._ls._config.base_frame)
        marker.header.stamp = rospy.Time.now()
        self._marker_pub.publish(MarkerArray(markers=[marker]))

    def _execute(self, msg: MoveToGoal) -> None:
        result = MoveToResult()
        ls = self._ls
        try:
            q_start = ls._start_joints()
            transit = plan_transit(ls._kinematics, self._planner, q_start, self._goal(msg),
                                   self._config)
            if ls._command_pub.get_num_connections() == 0:
                raise GoalError(f"no controller subscribes {ls._config.command_topic}")
        except GoalError as error:
            result.message = str(error)
            rospy.logwarn(f"learning_server: move_to rejected: {error}")
            self._action.set_aborted(result, result.message)
            return
        result.planning_time = transit.planning_time
        result.goal_joints = transit.goal_joints.tolist()
        self._publish_markers(transit.plan.positions)
        if joint_error(q_start, transit.goal_joints) <= ls._config.joint_tolerance:
            self._action.set_succeeded(MoveToResult(success=True, message="already there",
                                                    planning_time=result.planning_time,
                                                    goal_joints=result.goal_joints))
            return
        if self._action.is_preempt_requested():
            result.message = "preempted before the trajectory was sent"
            self._action.set_preempted(result, result.message)
            return
        execution = Execution(plan=transit.plan, recorder=ForceRecorder(
            ls._config.d_sc, ls._config.force_limit, core))
        if not ls.send_trajectory(execution, refuse_if_busy=True):
            result.message = "busy: another motion is executing"
            self._action.set_aborted(result, result.message)
            return
        rospy.loginfo(f"learning_server: transit of {len(transit.plan.times)} points, "
                      f"{transit.plan.duration:.2f} s, planned in "
                      f"{transit.planning_time * 1e3:.1f} ms")
        try:
            self._view._monitor(execution, result)
        finally:
            with ls._lock:
                ls._execution = None
