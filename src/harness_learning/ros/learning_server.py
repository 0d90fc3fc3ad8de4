"""learning_server: executes a Path on the arm and returns the contact force along it.

Action ~execute_path (harness_learning/ExecutePath, thesis Algorithm 2). Validates the goal,
plans with core.PandaKinematics from the first /joint_states stamped after the goal came
(waited for up to joint_state_timeout: an older one may show the world before what the
client did just before sending the goal, e.g. a simulation reset; a goal that comes before the
node's first /clock under use_sim_time waits for the clock), tares the F/T sensor (mean
wrench over server.tare.window with the arm at rest at the start), publishes one
trajectory_msgs/JointTrajectory on server.command_topic and follows it through the node's
ArmChannel (ros/arm_channel.py), then answers with the resampled contact force of the tared
wrenches (DESIGN §6–7), the measured time the arm passed each waypoint and the bias. Every
stop (cancel, force limit, non-finite sample, sensor or joint-state gap, timeout) holds first.
The same node serves MoveTo (ros/move_to_server.py) on the same channel.

Parameters (private): the keys of config/robot.yaml; /robot_description (URDF).
All times are rospy times, so the node runs under use_sim_time.
"""

from __future__ import annotations

import actionlib
import numpy as np
import rospy

from harness_learning import core
from harness_learning.execution.force_recording import ForceRecorder
from harness_learning.execution.planning import Plan, plan_path
from harness_learning.execution.validation import GoalError, validate_path
from harness_learning.execution.waypoint_timing import measured_waypoint_times
from harness_learning.msg import (
    ExecutePathAction,
    ExecutePathFeedback,
    ExecutePathGoal,
    ExecutePathResult,
)
from harness_learning.robot.config import RobotConfig
from harness_learning.ros import convert
from harness_learning.ros.arm_channel import ArmChannel, Execution, Outcome
from harness_learning.ros.move_to_server import MoveToServer


class LearningServer:
    """The ExecutePath action server; see the module docstring."""

    def __init__(self, channel: ArmChannel) -> None:
        self._channel = channel
        self._config = channel.config
        self._server = actionlib.SimpleActionServer("~execute_path", ExecutePathAction,
                                                    execute_cb=self._execute, auto_start=False)
        self._server.register_preempt_callback(lambda: channel.preempt(self))

    def start(self) -> None:
        """Starts serving goals."""
        self._server.start()

    def _plan(self, goal: ExecutePathGoal, came: float) -> Plan:
        """Validates and plans from a joint state stamped after came [s] (rospy time the goal
        came); raises GoalError before anything is published."""
        cfg, channel = self._config, self._channel
        request = validate_path(convert.path_from_msg(goal.path), cfg, channel.lookup)
        plan = plan_path(channel.kinematics, channel.start_joints(came), request,
                         cfg.cartesian_step, cfg.max_duration)
        channel.require_controller()
        return plan

    def _start(self, goal: ExecutePathGoal, came: float) -> Execution:
        """Plans, tares and sends; GoalError (nothing moved) when any step refuses."""
        plan = self._plan(goal, came)
        bias = (self._channel.tare(self._server.is_preempt_requested) if self._config.tare
                else np.zeros(6))
        if self._server.is_preempt_requested():
            raise GoalError("preempted before the trajectory was sent")
        recorder = ForceRecorder(self._config.d_sc, self._config.force_limit, core, bias=bias)
        execution = Execution(plan=plan, recorder=recorder, owner=self)
        self._channel.send(execution, cause=f"path.speed {goal.path.speed:g} m/s")
        return execution

    def _execute(self, goal: ExecutePathGoal) -> None:
        result = ExecutePathResult()
        try:
            # [s] no joint state measured earlier is planned from; under use_sim_time the
            # clock's first reading when the goal came before the node's first /clock.
            came = self._channel.clock_time()
            execution = self._start(goal, came)
        except GoalError as error:
            result.message = str(error)
            if self._server.is_preempt_requested():
                self._server.set_preempted(result, result.message)
                return
            rospy.logwarn(f"learning_server: goal rejected: {error}")
            self._server.set_aborted(result, result.message)
            return
        result.bias = convert.array_to_wrench(execution.recorder.bias, "").wrench
        outcome = self._channel.run_goal(execution, self._server, self._feedback, result)
        if outcome is not None:
            self._finish_success(execution, outcome, result)

    def _feedback(self, progress: float, force: float) -> None:
        self._server.publish_feedback(ExecutePathFeedback(progress=progress,
                                                          contact_force=force))

    def _finish_success(self, execution: Execution, outcome: Outcome,
                        result: ExecutePathResult) -> None:
        count = len(execution.recorder)
        try:
            times, joints = self._channel.joint_record(execution)
            if times.size == 0:
                raise GoalError("no joint state was received while moving")
            plan = execution.plan
            targets = np.vstack([plan.joints[:1], plan.joints[plan.waypoint_indices]])
            measured = measured_waypoint_times(times, joints, targets)
            departure = measured[0]  # [s] the arm left the trajectory's start
            passes = np.maximum(measured[1:], departure)  # refined passes never before it
            # The forces of the motion: from leaving the start to arriving at the last waypoint.
            forces = execution.recorder.resampled(self._config.n_r, execution.start + departure,
                                                  execution.start + passes[-1])
        except GoalError as error:
            result.message = str(error)
            self._server.set_aborted(result, result.message)
            return
        result.success = True
        result.forces = forces.tolist()
        result.waypoint_times = passes.tolist()
        rospy.loginfo(f"learning_server: path done in {outcome.elapsed:.3f} s, "
                      f"{count} wrench samples -> {len(result.forces)} forces, "
                      f"{len(times)} joint states")
        self._server.set_succeeded(result)


def main() -> None:
    """Entry point of nodes/learning_server."""
    rospy.init_node("learning_server")
    try:
        robot = RobotConfig.from_dict(rospy.get_param("~"), rospy.resolve_name("~"))
        config = robot.server
        kinematics = core.PandaKinematics(rospy.get_param("/robot_description"),
                                          config.base_frame, config.tip_frame)
    except (KeyError, ValueError) as error:
        rospy.logfatal(f"learning_server: bad configuration: {error}")
        raise SystemExit(1) from error
    channel = ArmChannel(config, kinematics)
    server = LearningServer(channel)
    server.start()
    _move_to = MoveToServer.from_params(channel, robot.planner)  # MoveTo at ~move_to
    rospy.loginfo(f"learning_server: serving {rospy.resolve_name('~execute_path')}, "
                  f"commands on {config.command_topic}")
    rospy.spin()
