"""MoveTo action server: collision-free transit moves, served by the learning server node.

Action ~move_to (harness_learning/MoveTo; /learning_server/move_to). A goal names a pose of
config/robot.yaml `poses:`, or gives joints or a TCP pose. The transit is planned with the core
planner (harness_learning.robot.transit) from the current /joint_states against the board scene
(harness_learning.board.scene), timed under the joint velocity limits, published on the same
controller command topic as ExecutePath and followed through the node's ArmChannel
(ros/arm_channel.py): the same cancel, force-limit, non-finite-sample, sensor and joint-state
timeouts, settle timeout and hold-on-every-stop. The planned TCP path is drawn on
/harness/transit (MarkerArray, ns "transit"). One motion at a time: a MoveTo goal is refused
while a motion is executing.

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

from harness_learning import core
from harness_learning.board import scene
from harness_learning.common.quoting import quote
from harness_learning.common.rotations import pose_matrix
from harness_learning.execution.force_recording import ForceRecorder
from harness_learning.execution.planning import joint_error
from harness_learning.execution.validation import QUATERNION_TOLERANCE, GoalError, tf2_frame
from harness_learning.msg import MoveToAction, MoveToFeedback, MoveToGoal, MoveToResult
from harness_learning.robot.transit import (
    TransitConfig,
    TransitGoal,
    make_planner,
    plan_transit,
)
from harness_learning.ros import convert
from harness_learning.ros.arm_channel import ArmChannel, Execution
from harness_learning.ros.path_markers import line_strip

MARKER_TOPIC = "/harness/transit"
MARKER_NS = "transit"
MARKER_COLOR = ColorRGBA(0.1, 0.45, 0.95, 1.0)
MARKER_WIDTH = 0.004  # [m]
MAX_JOINT_ANGLE = 100.0  # [rad] a larger goal joint is garbage, refused before planning


class MoveToServer:
    """The MoveTo action server; see the module docstring."""

    def __init__(self, channel: ArmChannel, config: TransitConfig, planner: Any) -> None:
        self._channel = channel
        self._config = config
        self._planner = planner
        self._marker_pub = rospy.Publisher(MARKER_TOPIC, MarkerArray, queue_size=1, latch=True)
        self._action = actionlib.SimpleActionServer("~move_to", MoveToAction,
                                                    execute_cb=self._execute, auto_start=False)
        self._action.register_preempt_callback(lambda: channel.preempt(self))

    @classmethod
    def from_params(cls, channel: ArmChannel, config: TransitConfig) -> MoveToServer:
        """Builds the scene (the node's ~board parameter) and the planner with `config` (the
        robot config's planner: and poses:) and starts serving."""
        try:
            board_yaml = rospy.get_param("~board", "") or scene.default_board_yaml()
            boxes = scene.load_scene(board_yaml)
            model = scene.collision_model(rospy.get_param("/robot_description"), boxes)
        except (KeyError, OSError, ValueError) as error:
            rospy.logfatal(f"learning_server: bad transit configuration: {error}")
            raise SystemExit(1) from error
        server = cls(channel, config, make_planner(model, config))
        server._action.start()
        rospy.loginfo(f"learning_server: serving {rospy.resolve_name('~move_to')} "
                      f"({len(boxes)} scene boxes, margin {config.margin} m)")
        return server

    def _goal(self, msg: MoveToGoal) -> TransitGoal:
        joints = np.asarray(msg.joints, dtype=float) if len(msg.joints) else None
        if joints is not None:
            for index, value in enumerate(joints[:7]):
                if not abs(value) <= MAX_JOINT_ANGLE:
                    raise GoalError(f"move_to.joints[{index}] = {value:g} rad is not a joint "
                                    f"angle (|q| <= {MAX_JOINT_ANGLE:g} rad)")
        pose = None
        if msg.pose.header.frame_id:
            position, quat = convert.pose_from_msg(msg.pose)
            norm = float(np.linalg.norm(quat))
            if not np.isfinite(norm) or abs(norm - 1.0) > QUATERNION_TOLERANCE:
                raise GoalError(f"move_to.pose.orientation {quat.tolist()} has norm {norm:.6f}; "
                                "a unit quaternion is needed")
            pose = pose_matrix(position, quat)
            if not np.all(np.isfinite(pose)):
                raise GoalError("move_to.pose.position must be finite")
            frame = msg.pose.header.frame_id
            if tf2_frame(frame) != tf2_frame(self._channel.config.base_frame):
                try:
                    pose = self._channel.lookup(frame) @ pose
                except LookupError as error:
                    raise GoalError(f"move_to.pose.header.frame_id '{quote(frame)}' is unknown: "
                                    f"{error}") from error
        limit = float(msg.time_limit)
        longest = self._channel.config.max_planning_time
        if not 0.0 <= limit <= longest:
            raise GoalError(f"move_to.time_limit = {limit} s must lie in [0, {longest:g}] s")
        return TransitGoal(named=msg.named, joints=joints, pose=pose, lift=float(msg.lift),
                           time_limit=limit)

    def _publish_markers(self, positions: np.ndarray) -> None:
        marker = line_strip(positions, MARKER_NS, 0, MARKER_COLOR, MARKER_WIDTH,
                            self._channel.config.base_frame)
        marker.header.stamp = rospy.Time.now()
        self._marker_pub.publish(MarkerArray(markers=[marker]))

    def _execute(self, msg: MoveToGoal) -> None:
        result = MoveToResult()
        channel = self._channel
        cfg = channel.config
        try:
            q_start = channel.start_joints()
            transit = plan_transit(channel.kinematics, self._planner, q_start, self._goal(msg),
                                   self._config)
            channel.require_controller()
        except GoalError as error:
            result.message = str(error)
            rospy.logwarn(f"learning_server: move_to rejected: {error}")
            self._action.set_aborted(result, result.message)
            return
        result.planning_time = transit.planning_time
        result.goal_joints = transit.goal_joints.tolist()
        self._publish_markers(transit.plan.positions)
        if joint_error(q_start, transit.goal_joints) <= cfg.joint_tolerance:
            self._action.set_succeeded(MoveToResult(success=True, message="already there",
                                                    planning_time=result.planning_time,
                                                    goal_joints=result.goal_joints))
            return
        if self._action.is_preempt_requested():
            result.message = "preempted before the trajectory was sent"
            self._action.set_preempted(result, result.message)
            return
        execution = Execution(plan=transit.plan, owner=self, recorder=ForceRecorder(
            cfg.d_sc, cfg.force_limit, core))
        try:
            channel.send(execution, cause="the transit")
        except GoalError as error:
            result.message = str(error)
            self._action.set_aborted(result, result.message)
            return
        rospy.loginfo(f"learning_server: transit of {len(transit.plan.times)} points, "
                      f"{transit.plan.duration:.2f} s, planned in "
                      f"{transit.planning_time * 1e3:.1f} ms")
        if channel.run_goal(execution, self._action, self._feedback, result) is not None:
            result.success = True
            rospy.loginfo(f"learning_server: transit done in {result.duration:.3f} s")
            self._action.set_succeeded(result)

    def _feedback(self, progress: float, _force: float) -> None:
        self._action.publish_feedback(MoveToFeedback(progress=progress))
