"""learning_server: executes a Path on the arm and returns the contact force along it.

Action ~execute_path (harness_learning/ExecutePath, thesis Algorithm 2). Validates the goal,
plans with core.PandaKinematics from the current /joint_states, publishes one
trajectory_msgs/JointTrajectory on server.command_topic, monitors /joint_states and
/ft_sensor/wrench, and answers with the resampled contact force (DESIGN §6–7). Every stop
(cancel, force limit, sensor or joint-state gap, timeout) first commands a hold.

Parameters (private): the keys of config/robot.yaml; /robot_description (URDF).
All times are rospy times, so the node runs under use_sim_time.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import actionlib
import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from harness_learning import core
from harness_learning.execution import (
    ForceRecorder,
    GoalError,
    Plan,
    ServerConfig,
    interpolate_joints,
    joint_error,
    plan_path,
    validate_path,
)
from harness_learning.msg import (
    ExecutePathAction,
    ExecutePathFeedback,
    ExecutePathGoal,
    ExecutePathResult,
)
from harness_learning.ros import convert


@dataclass
class Execution:
    """State of the goal being executed; guarded by LearningServer._lock."""

    plan: Plan
    recorder: ForceRecorder
    start: float = 0.0  # [s] rospy time the trajectory was published
    last_wrench: float = 0.0  # [s] rospy time of the latest wrench (or start)
    commanded: bool = False  # the trajectory went out
    recording: bool = False  # wrench samples are being collected
    held: bool = False  # a hold command went out
    preempted: bool = False
    stop_message: str | None = None  # set by the wrench callback on a force-limit stop
    hold_times: list[float] = field(default_factory=list)  # [s] when holds went out


class LearningServer:
    """The ExecutePath action server; see the module docstring."""

    def __init__(self, config: ServerConfig, kinematics: core.PandaKinematics) -> None:
        self._config = config
        self._kinematics = kinematics
        self._lock = threading.Lock()
        self._q: np.ndarray | None = None  # latest joint positions [rad]
        self._q_time = 0.0  # [s] rospy time the latest joint state arrived
        self._execution: Execution | None = None
        self._tf_buffer = tf2_ros.Buffer()
        self._tf_listener = tf2_ros.TransformListener(self._tf_buffer)
        self._command_pub = rospy.Publisher(config.command_topic, JointTrajectory,
                                            queue_size=10)
        rospy.Subscriber("/joint_states", JointState, self._on_joint_state, queue_size=10)
        rospy.Subscriber("/ft_sensor/wrench", WrenchStamped, self._on_wrench, queue_size=100,
                         tcp_nodelay=True)
        self._server = actionlib.SimpleActionServer("~execute_path", ExecutePathAction,
                                                    execute_cb=self._execute, auto_start=False)
        self._server.register_preempt_callback(self._on_preempt)

    def start(self) -> None:
        """Starts serving goals."""
        self._server.start()

    # -- callbacks (subscriber and actionlib threads) --------------------------------------

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            q = convert.joint_positions(msg, self._config.joint_names)
        except ValueError as error:
            rospy.logwarn_throttle(5.0, f"learning_server: joint state ignored: {error}")
            return
        now = rospy.get_rostime().to_sec()
        with self._lock:
            self._q = q
            self._q_time = now

    def _on_wrench(self, msg: WrenchStamped) -> None:
        """Records the sample and stops the arm at once when the force limit is crossed."""
        now = rospy.get_rostime().to_sec()
        wrench = convert.wrench_to_array(msg)
        with self._lock:
            execution = self._execution
            if execution is None or not execution.recording:
                return
            execution.last_wrench = now
            failure = execution.recorder.add(wrench)
            if failure is not None:
                execution.recording = False
                execution.stop_message = failure
                self._hold_locked(execution, now)

    def _on_preempt(self) -> None:
        now = rospy.get_rostime().to_sec()
        with self._lock:
            execution = self._execution
            if execution is not None:
                execution.preempted = True
                execution.recording = False
                if execution.commanded:
                    self._hold_locked(execution, now)

    def _hold_locked(self, execution: Execution, now: float) -> None:
        """Commands a single point at the current position (caller holds self._lock).

        The latest joint state when it is fresh, else the planned position at this time.
        """
        if execution.held:
            return
        fresh = self._q is not None and now - self._q_time <= self._config.joint_state_timeout
        if fresh:
            q = self._q
        else:
            q = interpolate_joints(execution.plan.times, execution.plan.joints,
                                   now - execution.start)
        msg = convert.joint_trajectory(self._config.joint_names, [self._config.hold_time], [q],
                                       stamp=rospy.Time.from_sec(now))
        self._command_pub.publish(msg)
        execution.held = True
        execution.hold_times.append(now)

    # -- the goal (execute thread) ---------------------------------------------------------

    def _lookup(self, frame: str) -> np.ndarray:
        try:
            transform = self._tf_buffer.lookup_transform(
                self._config.base_frame, frame, rospy.Time(0),
                rospy.Duration.from_sec(self._config.tf_timeout))
        except (tf2_ros.LookupException, tf2_ros.ConnectivityException,
                tf2_ros.ExtrapolationException, tf2_ros.InvalidArgumentException) as error:
            raise LookupError(str(error)) from error
        return convert.transform_to_matrix(transform)

    def _start_joints(self) -> np.ndarray:
        now = rospy.get_rostime().to_sec()
        with self._lock:
            q, q_time = self._q, self._q_time
        if q is None:
            raise GoalError("no /joint_states received yet; cannot plan from the current state")
        if now - q_time > self._config.joint_state_timeout:
            raise GoalError(f"joint states stale: last /joint_states {now - q_time:.3f} s ago > "
                            f"joint_state_timeout {self._config.joint_state_timeout} s")
        return q

    def _prepare(self, goal: ExecutePathGoal) -> Execution:
        """Validates and plans; raises GoalError before anything is published."""
        request = validate_path(convert.path_from_msg(goal.path), self._config, self._lookup)
        plan = plan_path(self._kinematics, self._start_joints(), request,
                         self._config.cartesian_step)
        if self._command_pub.get_num_connections() == 0:
            raise GoalError(f"no controller subscribes {self._config.command_topic}")
        recorder = ForceRecorder(self._config.d_sc, self._config.force_limit, core)
        return Execution(plan=plan, recorder=recorder)

    def _execute(self, goal: ExecutePathGoal) -> None:
        result = ExecutePathResult()
        try:
            execution = self._prepare(goal)
        except GoalError as error:
            result.message = str(error)
            rospy.logwarn(f"learning_server: goal rejected: {error}")
            self._server.set_aborted(result, result.message)
            return
        if self._server.is_preempt_requested():
            result.message = "preempted before the trajectory was sent"
            self._server.set_preempted(result, result.message)
            return
        self.send_trajectory(execution)
        try:
            self._monitor(execution, result)
        finally:
            with self._lock:
                self._execution = None

    def _stop(self, execution: Execution) -> None:
        with self._lock:
            execution.recording = False
            self._hold_locked(execution, rospy.get_rostime().to_sec())

    def send_trajectory(self, execution: Execution, refuse_if_busy: bool = False) -> bool:
        """Publishes execution.plan as one JointTrajectory stamped now and makes it the running
        execution (its wrench samples are recorded from here on).

        refuse_if_busy: return False, sending nothing, while another execution runs.
        """
        trajectory = convert.joint_trajectory(self._config.joint_names, execution.plan.times,
                                              execution.plan.joints)
        with self._lock:
            if refuse_if_busy and self._execution is not None:
                return False
            stamp = rospy.get_rostime()
            trajectory.header.stamp = stamp
            execution.start = execution.last_wrench = stamp.to_sec()
            self._execution = execution
            self._command_pub.publish(trajectory)
            execution.commanded = execution.recording = True
        return True

    def _monitor(self, execution: Execution, result: ExecutePathResult) -> None:
        """Follows the motion until success, a failure or a cancel, then sends the result."""
        cfg = self._config
        duration = execution.plan.duration
        final = execution.plan.joints[-1]
        rate = rospy.Rate(cfg.monitor_rate)
        next_feedback = execution.start
        while True:
            now = rospy.get_rostime().to_sec()
            preempt_requested = self._server.is_preempt_requested()
            with self._lock:
                stop_message = execution.stop_message
                preempted = execution.preempted or preempt_requested
                q, q_time = self._q, max(self._q_time, execution.start)
                wrench_gap = now - execution.last_wrench
                force = execution.recorder.latest
            elapsed = now - execution.start
            result.duration = elapsed
            if preempted:
                self._stop(execution)
                result.message = "preempted: the arm was stopped"
                self._server.set_preempted(result, result.message)
                return
            failure = stop_message
            if failure is None and wrench_gap > cfg.sensor_timeout:
                failure = (f"sensor timeout: no wrench on /ft_sensor/wrench for {wrench_gap:.3f}"
                           f" s > sensor_timeout {cfg.sensor_timeout} s")
            if failure is None and now - q_time > cfg.joint_state_timeout:
                failure = (f"joint states stale: no /joint_states for {now - q_time:.3f} s > "
                           f"joint_state_timeout {cfg.joint_state_timeout} s")
            error = joint_error(q, final) if q is not None else float("inf")
            if failure is None and elapsed >= duration and error <= cfg.joint_tolerance:
                self._finish_success(execution, result)
                return
            if failure is None and elapsed > duration + cfg.settle_time:
                failure = (f"timeout: final point not reached within {elapsed:.2f} s "
                           f"(trajectory {duration:.2f} s + settle_time {cfg.settle_time} s); "
                           f"largest joint error {error:.4f} rad > joint_tolerance "
                           f"{cfg.joint_tolerance} rad")
            if failure is not None:
                self._stop(execution)
                result.message = failure
                rospy.logwarn(f"learning_server: {failure}")
                self._server.set_aborted(result, failure)
                return
            if now >= next_feedback:
                feedback = ExecutePathFeedback()
                feedback.progress = float(min(1.0, elapsed / duration)) if duration > 0 else 1.0
                feedback.contact_force = force
                self._server.publish_feedback(feedback)
                next_feedback = now + 1.0 / cfg.feedback_rate
            try:
                rate.sleep()
            except rospy.ROSTimeMovedBackwardsException:
                continue
            except rospy.ROSInterruptException:
                self._stop(execution)
                result.message = "learning_server shut down during the motion"
                self._server.set_aborted(result, result.message)
                return

    def _finish_success(self, execution: Execution, result: ExecutePathResult) -> None:
        with self._lock:
            execution.recording = False
            count = len(execution.recorder)
        try:
            forces = execution.recorder.resampled(self._config.n_r)
        except GoalError as error:
            result.message = str(error)
            self._server.set_aborted(result, result.message)
            return
        result.success = True
        result.forces = forces.tolist()
        rospy.loginfo(f"learning_server: path done in {result.duration:.3f} s, "
                      f"{count} wrench samples -> {len(result.forces)} forces")
        self._server.set_succeeded(result)


def main() -> None:
    """Entry point of nodes/learning_server."""
    rospy.init_node("learning_server")
    try:
        config = ServerConfig.from_dict(rospy.get_param("~"))
        kinematics = core.PandaKinematics(rospy.get_param("/robot_description"),
                                          config.base_frame, config.tip_frame)
    except (KeyError, ValueError) as error:
        rospy.logfatal(f"learning_server: bad configuration: {error}")
        raise SystemExit(1) from error
    server = LearningServer(config, kinematics)
    server.start()
    from harness_learning.ros.transit import TransitServer  # imports this module

    _transit = TransitServer.from_params(server)  # MoveTo at ~move_to
    rospy.loginfo(f"learning_server: serving {rospy.resolve_name('~execute_path')}, "
                  f"commands on {config.command_topic}")
    rospy.spin()
