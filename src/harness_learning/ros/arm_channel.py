"""ArmChannel: the arm as the learning server node's action servers see it.

(Over 400 lines: one class whose methods all share one lock and the execution it guards —
the hold, the fault, the monitor; split, that lock's invariants would span files.)

One channel per node, shared by ExecutePath (ros/learning_server.py) and MoveTo
(ros/move_to_server.py): the /joint_states and /ft_sensor/wrench subscribers, the lock, the
controller command publisher, the tf lookup, the start joints (the first joint state stamped
after the goal came), the tare, sending a trajectory, the hold and the execution monitor
(cancel, force limit, non-finite samples, stream gaps, settle timeout). One motion at a time:
a second one is refused while one is executing.

Under use_sim_time rospy reads 0 until the node's first /clock message: a goal is planned and
sent only once the clock runs (waited for, up to CLOCK_START_TIMEOUT wall seconds), never
stamped or timed from 0 (harness_learning.execution.arm_state.goal_since).

Every stop holds the arm at a joint state measured at or after the stop (its header stamp),
the first that comes, waited for up to arm_state.HOLD_STATE_WAIT; else at
arm_state.hold_estimate. A state measured before the stop lies behind a moving arm, and a
controller refuses a hold farther than its max_start_distance (the arm then goes on).

A non-finite joint state or wrench (any component) is a fault of its stream, handled in the
subscriber callback: hold at the last finite joint state, abort naming topic and component.
Holds use only finite in-limit joints. Commands are serialised before publishing, so none can
break the publisher; a failed publish is reported. Times: rospy [s]; joints [rad]; N, N·m.
(Over 400 lines on purpose: it is the one arm both servers share; split, they would reach into
each other's state again.)
"""

from __future__ import annotations

import io
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rospy
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from harness_learning.common.quoting import quote
from harness_learning.execution.arm_state import (
    CLOCK_START_TIMEOUT,
    HOLD_STATE_WAIT,
    goal_since,
    hold_estimate,
    hold_from_latest,
    wait_for_clock,
)
from harness_learning.execution.force_recording import ForceRecorder, tare_bias
from harness_learning.execution.planning import (
    Plan,
    check_plan,
    check_start,
    fresh_start_state,
    joint_error,
    usable_joints,
)
from harness_learning.execution.server_config import ServerConfig
from harness_learning.execution.validation import (
    WRENCH_COMPONENTS,
    GoalError,
    nonfinite_component,
    tf2_frame,
)
from harness_learning.ros import convert

JOINT_TOPIC = "/joint_states"
WRENCH_TOPIC = "/ft_sensor/wrench"
#: diagnostic_msgs/DiagnosticArray: the simulated physics diverged; stamped when the world was
#: restored, so that the hold waits for a joint state of the restored world.
SIMULATION_FAULT_TOPIC = "/sim_node/fault"
# [messages] each stream's subscriber queue: rospy drops the oldest of a burst beyond it, and a
# stall of this process (a loaded machine) delivers one; 1 s of either stream at 1 kHz.
STREAM_QUEUE = 1000
HOLD_WALL_WAIT = 2.0 * HOLD_STATE_WAIT  # [s] wall bound of that wait (a clock standing still)


@dataclass
class Execution:
    """State of the motion being executed; guarded by the channel's lock."""

    plan: Plan
    recorder: ForceRecorder
    owner: object = None  # the action server the motion belongs to (its preempts stop it)
    start: float = 0.0  # [s] rospy time the trajectory was published
    last_wrench: float = 0.0  # [s] rospy time of the latest wrench (or start)
    last_wrench_stamp: float = 0.0  # [s] header stamp of the latest wrench recorded
    commanded: bool = False  # the trajectory went out
    recording: bool = False  # wrench and joint samples are being collected
    held: bool = False  # a hold command went out
    hold_after: float | None = None  # [s] the stop: the hold waits for a state measured since
    preempted: bool = False
    stop_message: str | None = None  # set by a callback: force limit, non-finite sample
    hold_times: list[float] = field(default_factory=list)  # [s] when holds went out
    joint_times: list[float] = field(default_factory=list)  # [s] stamps of joint states
    joint_samples: list[np.ndarray] = field(default_factory=list)  # (7,) [rad] measured


@dataclass(frozen=True)
class Outcome:
    """How a monitored motion ended: status 'succeeded', 'aborted' or 'preempted'."""

    status: str
    message: str
    elapsed: float  # [s] from the trajectory's start to the end


class ArmChannel:
    """Subscribers, command publisher, lock, tf, hold, send and monitor; see the module."""

    def __init__(self, config: ServerConfig, kinematics) -> None:
        self.config = config
        self.kinematics = kinematics  # core.PandaKinematics (base_frame to tip_frame)
        self._lower = np.asarray(kinematics.lower, dtype=float)
        self._upper = np.asarray(kinematics.upper, dtype=float)
        self._joint_labels = list(config.joint_names)
        self._lock = threading.Lock()
        self._joint_arrived = threading.Condition(self._lock)  # notified on each joint state
        self._q: np.ndarray | None = None  # latest finite joint positions [rad]
        self._q_time = 0.0  # [s] rospy time the latest finite joint state arrived
        self._q_stamp = 0.0  # [s] its header stamp
        self._joint_fault: str | None = None  # the latest joint state was not finite
        self._execution: Execution | None = None
        self._tare_samples: list[np.ndarray] | None = None  # collecting while not None
        self._tf_buffer = tf2_ros.Buffer()
        self._tf_listener = tf2_ros.TransformListener(self._tf_buffer)
        self._command_pub = self._new_publisher()
        rospy.Subscriber(JOINT_TOPIC, JointState, self._on_joint_state, queue_size=STREAM_QUEUE,
                         tcp_nodelay=True)
        rospy.Subscriber(WRENCH_TOPIC, WrenchStamped, self._on_wrench, queue_size=STREAM_QUEUE,
                         tcp_nodelay=True)
        # The simulation's divergence reports (sim_node's ~fault; none on the robot).
        rospy.Subscriber(rospy.get_param("~simulation_fault_topic", SIMULATION_FAULT_TOPIC),
                         DiagnosticArray, self._on_simulation_fault, queue_size=10)

    def _new_publisher(self) -> rospy.Publisher:
        return rospy.Publisher(self.config.command_topic, JointTrajectory, queue_size=10)

    # -- subscriber callbacks ----------------------------------------------------------------

    def _on_joint_state(self, msg: JointState) -> None:
        now = rospy.get_rostime().to_sec()
        try:
            q = convert.joint_positions(msg, self.config.joint_names)
        except (ValueError, IndexError) as error:
            rospy.logwarn_throttle(5.0, f"learning_server: joint state ignored: {quote(error)}")
            return
        bad = nonfinite_component(q, self._joint_labels)
        stamp = msg.header.stamp.to_sec() if not msg.header.stamp.is_zero() else now
        with self._lock:
            execution = self._execution
            if bad is not None:
                self._joint_fault = f"non-finite joint state on {JOINT_TOPIC}: {bad}"
                if execution is not None:  # no finite state follows: the last one at once
                    self._fault_locked(execution, self._joint_fault, now, stop=-np.inf)
                return
            self._joint_fault = None
            self._q, self._q_time, self._q_stamp = q, now, stamp
            self._joint_arrived.notify_all()
            if execution is None:
                return
            if execution.recording:
                execution.joint_times.append(stamp)
                execution.joint_samples.append(q)
            if execution.hold_after is not None and not execution.held:
                self._try_hold_locked(execution, now)

    def _on_wrench(self, msg: WrenchStamped) -> None:
        """Records the sample; stops the arm at once on the force limit or a bad sample."""
        now = rospy.get_rostime().to_sec()
        wrench = convert.wrench_to_array(msg)
        with self._lock:
            if self._tare_samples is not None:
                stamp = msg.header.stamp.to_sec() if not msg.header.stamp.is_zero() else now
                self._tare_samples.append((stamp, wrench))
            execution = self._execution
            if execution is None or not execution.recording:
                return
            execution.last_wrench = now
            bad = nonfinite_component(wrench, WRENCH_COMPONENTS)
            stamp = msg.header.stamp.to_sec() if not msg.header.stamp.is_zero() else now
            if bad is not None:
                self._fault_locked(execution, f"non-finite wrench on {WRENCH_TOPIC}: {bad}", now,
                                   stop=stamp)
                return
            execution.last_wrench_stamp = stamp
            failure = execution.recorder.add(wrench, stamp)
            if failure is not None:  # the stop is the instant that wrench was measured
                self._fault_locked(execution, failure, now, stop=stamp)

    def _on_simulation_fault(self, msg: DiagnosticArray) -> None:
        """The simulation diverged and restored its start state: the running motion fails
        with a message that names the simulation, the arm held where the next joint state
        (the restored one) finds it."""
        now = rospy.get_rostime().to_sec()
        restored = max(now, msg.header.stamp.to_sec())
        text = "; ".join(s.message for s in msg.status) or "the simulation diverged"
        if not text.startswith("simulation fault"):
            text = f"simulation fault: {text}"
        with self._lock:
            execution = self._execution
            if execution is not None:
                self._fault_locked(execution, text, now, stop=restored)

    def _fault_locked(self, execution: Execution, message: str, now: float,
                      stop: float | None = None) -> None:
        """Stops a commanded motion for message (the first one counts) at stop [s] (None:
        now; -inf: hold at once, no newer finite state will come); caller holds the lock."""
        if not execution.commanded or execution.stop_message is not None:
            return
        execution.recording = False
        execution.stop_message = message
        self._request_hold_locked(execution, now if stop is None else stop, now)

    def preempt(self, owner: object) -> None:
        """Holds the arm when the running motion belongs to owner (its cancel): at once at the
        first joint state measured since (the monitor's stop bounds the wait)."""
        now = rospy.get_rostime().to_sec()
        with self._lock:
            execution = self._execution
            if execution is not None and execution.owner is owner:
                execution.preempted = True
                execution.recording = False
                if execution.commanded:
                    self._request_hold_locked(execution, now, now)

    # -- hold and publish --------------------------------------------------------------------

    def _request_hold_locked(self, execution: Execution, stop: float, now: float) -> None:
        """Asks for the hold after a stop at stop [s]: at once when the latest joint state was
        measured at or after it, else at the first one that is (_on_joint_state) or, once
        HOLD_STATE_WAIT has passed, at the estimate (the monitor's stop); caller holds the
        lock. The first request counts."""
        if execution.held or execution.hold_after is not None:
            return
        execution.hold_after = stop
        self._try_hold_locked(execution, now)

    def _try_hold_locked(self, execution: Execution, now: float, force: bool = False) -> None:
        """Sends the requested hold when its joint state is there (arm_state.hold_from_latest);
        force: now in any case (the estimate when none measured since the stop came)."""
        if execution.held or execution.hold_after is None:
            return
        stamp = self._latest_stamp()
        decision = hold_from_latest(stamp, execution.hold_after, now)
        if decision and usable_joints(self._q, self._lower, self._upper):
            self._hold_at_locked(execution, self._q, now)
        elif decision is not None or force:
            self._hold_locked(execution, now)

    def _hold_locked(self, execution: Execution, now: float) -> None:
        """Commands a single point at arm_state.hold_estimate (caller holds the lock): the
        latest joint state when it was measured within joint_state_timeout, else the planned
        position at this time, else the last finite joint state; only finite joints within
        the limits are used."""
        if execution.held:
            return
        q = hold_estimate(self._q, self._latest_stamp(), now,
                          self.config.joint_state_timeout, execution.plan.times,
                          execution.plan.joints, now - execution.start, self._lower,
                          self._upper)
        self._hold_at_locked(execution, q, now)

    def _hold_at_locked(self, execution: Execution, q: np.ndarray | None, now: float) -> None:
        """Commands a single point at q (7,) [rad] (None: nothing usable, logged); once."""
        if execution.held:
            return
        execution.held = True
        if q is None:
            rospy.logerr("learning_server: no finite joints within the limits to hold at")
            return
        msg = convert.joint_trajectory(self.config.joint_names, [self.config.hold_time],
                                       [np.clip(q, self._lower, self._upper)],
                                       stamp=rospy.Time.from_sec(now))
        error = self._publish(msg)
        if error is not None:
            rospy.logerr(f"learning_server: hold not sent: {error}")
            return
        execution.hold_times.append(now)

    def _publish(self, msg: JointTrajectory) -> str | None:
        """Serialises msg first (a failure never reaches the publisher), then publishes it.

        Returns the failure text, else None. A failed publish renews the publisher.
        """
        try:
            msg.serialize(io.BytesIO())
        except Exception as error:  # genpy raises struct, type, value and overflow errors
            return f"the command cannot be serialised: {quote(error)}"
        try:
            self._command_pub.publish(msg)
        except (rospy.ROSException, rospy.ROSSerializationException) as error:
            self._command_pub.unregister()
            self._command_pub = self._new_publisher()
            return f"publishing on {self.config.command_topic} failed: {quote(error)}"
        return None

    # -- before a motion ---------------------------------------------------------------------

    def lookup(self, frame: str) -> np.ndarray:
        """(4, 4) T_base_frame from tf (a tf1-style leading slash dropped); LookupError."""
        try:
            transform = self._tf_buffer.lookup_transform(
                tf2_frame(self.config.base_frame), tf2_frame(frame), rospy.Time(0),
                rospy.Duration.from_sec(self.config.tf_timeout))
        except (tf2_ros.LookupException, tf2_ros.ConnectivityException,
                tf2_ros.ExtrapolationException, tf2_ros.InvalidArgumentException,
                tf2_ros.TransformException) as error:
            raise LookupError(quote(error)) from error
        return convert.transform_to_matrix(transform)

    def _latest_stamp(self) -> float | None:
        """[s] header stamp of the latest finite joint state (None: none yet)."""
        return None if self._q is None else self._q_stamp

    def clock_time(self) -> float:
        """[s] rospy time now, once the clock runs: under use_sim_time rospy reads 0 until the
        node's first /clock message; waited for up to CLOCK_START_TIMEOUT wall seconds
        (arm_state.wait_for_clock). GoalError when it does not come (or on shutdown)."""
        now, waited = wait_for_clock(lambda: rospy.get_rostime().to_sec(), rospy.is_shutdown,
                                     CLOCK_START_TIMEOUT)
        if waited is not None:
            rospy.loginfo(f"learning_server: a goal came before the first /clock; "
                          f"waited {waited:.3f} s (wall) for it, t = {now:.3f} s")
        return now

    def start_joints(self, since: float | None = None) -> np.ndarray:
        """(7,) [rad] the joints to plan from: the first joint state stamped after since [s]
        (rospy time the goal came; None: now), waited for up to joint_state_timeout
        (execution.fresh_start_state). A state stamped earlier may show the world before what
        the goal's sender did just before (a reset, a gripper opening), even when it arrived
        just now. A goal that came while the clock read 0 (use_sim_time, no /clock yet) counts
        from the clock's first reading (arm_state.goal_since; clock_time waits for it).
        GoalError when none comes, or the latest is not finite.
        """
        timeout = self.config.joint_state_timeout
        came = rospy.get_rostime().to_sec() if since is None else float(since)
        start = goal_since(came, self.clock_time())
        if start is None:  # not reached: clock_time returns only a reading > 0
            raise GoalError("the ROS clock reads 0 (use_sim_time, no /clock yet)")
        with self._joint_arrived:
            while True:
                if self._joint_fault is not None:
                    raise GoalError(self._joint_fault)
                stamp = self._latest_stamp()
                if fresh_start_state(stamp, start, rospy.get_rostime().to_sec(), timeout,
                                     JOINT_TOPIC):
                    return self._q.copy()
                if rospy.is_shutdown():
                    raise GoalError(f"shut down while waiting for {JOINT_TOPIC}")
                # Wall-time waits: woken by each joint state; the timeout is in rospy time.
                self._joint_arrived.wait(0.01)

    def require_controller(self) -> None:
        """GoalError when nobody subscribes the command topic."""
        if self._command_pub.get_num_connections() == 0:
            raise GoalError(f"no controller subscribes {self.config.command_topic}")

    def tare(self, preempted: Callable[[], bool]) -> np.ndarray:
        """(6,) [N, N·m] mean of the wrenches stamped within config.tare_window [s] from now:
        the bias. The arm must be at rest (nothing executing).

        Waits for the window to pass and for a sample stamped after it (at most
        sensor_timeout more), so late deliveries count and earlier ones do not. GoalError
        when no sample came, one was not finite, or preempted() became true.
        """
        cfg = self.config
        with self._lock:
            self._tare_samples = []
        begin = rospy.get_rostime().to_sec()
        end = begin + cfg.tare_window
        try:
            while not rospy.is_shutdown():
                now = rospy.get_rostime().to_sec()
                with self._lock:
                    latest = self._tare_samples[-1][0] if self._tare_samples else -np.inf
                if (now >= end and latest >= end) or now > end + cfg.sensor_timeout:
                    break
                if preempted():
                    raise GoalError("preempted during the tare")
                rospy.sleep(min(0.01, cfg.tare_window))
        finally:
            with self._lock:
                samples, self._tare_samples = self._tare_samples, None
        window = [w for stamp, w in samples if begin <= stamp < end]
        try:
            return tare_bias(np.array(window).reshape(-1, 6))
        except GoalError as error:
            raise GoalError(f"{error} ({WRENCH_TOPIC})") from error

    # -- the motion --------------------------------------------------------------------------

    def send(self, execution: Execution, cause: str = "the goal") -> None:
        """Publishes execution.plan as one JointTrajectory stamped now and makes it the
        running motion (its samples are recorded from here on).

        GoalError, nothing sent, when: another motion runs, the plan is not finite or lasts
        over max_duration (cause names what set it), its first point is over
        max_start_distance from the current joints, or the command fails to go out.
        """
        cfg = self.config
        check_plan(execution.plan, cfg.max_duration, cause)
        try:
            trajectory = convert.joint_trajectory(cfg.joint_names, execution.plan.times,
                                                  execution.plan.joints)
        except (ValueError, OverflowError, TypeError) as error:
            raise GoalError(f"the trajectory cannot be built: {quote(error)}") from error
        with self._lock:
            if self._execution is not None:
                raise GoalError("busy: another motion is executing")
            if self._q is None:
                raise GoalError(f"no {JOINT_TOPIC} received yet")
            check_start(execution.plan.joints[0], self._q, cfg.joint_names,
                        cfg.max_start_distance)
            stamp = rospy.get_rostime()
            if stamp.is_zero():  # timed from 0, the monitor would end it at the first /clock
                raise GoalError("the ROS clock reads 0 (use_sim_time, no /clock yet): the "
                                "trajectory cannot be stamped")
            trajectory.header.stamp = stamp
            error = self._publish(trajectory)
            if error is not None:
                raise GoalError(error)
            execution.start = execution.last_wrench = stamp.to_sec()
            execution.commanded = execution.recording = True
            self._execution = execution

    def release(self, execution: Execution) -> None:
        """Ends execution as the running motion (after its monitor returned)."""
        with self._lock:
            if self._execution is execution:
                self._execution = None

    def stop(self, execution: Execution) -> None:
        """Stops recording and holds the arm: at the first joint state measured at or after
        the stop (this call's, unless a callback's came first), waited for up to
        HOLD_STATE_WAIT (rospy) and HOLD_WALL_WAIT (wall), else at the estimate."""
        wall_end = time.monotonic() + HOLD_WALL_WAIT
        with self._joint_arrived:
            execution.recording = False
            now = rospy.get_rostime().to_sec()
            self._request_hold_locked(execution, now, now)
            while not execution.held:
                if time.monotonic() >= wall_end or rospy.is_shutdown():
                    self._try_hold_locked(execution, now, force=True)
                    break
                self._joint_arrived.wait(0.002)
                now = rospy.get_rostime().to_sec()
                self._try_hold_locked(execution, now)

    def monitor(self, execution: Execution, preempt_requested: Callable[[], bool],
                feedback: Callable[[float, float], None]) -> Outcome:
        """Follows the motion until success, a failure or a cancel; every stop holds first.

        feedback(progress 0..1, contact force [N]) is called at config.feedback_rate.
        """
        cfg = self.config
        rate = rospy.Rate(cfg.monitor_rate)
        next_feedback = execution.start
        while True:
            now = rospy.get_rostime().to_sec()
            requested = preempt_requested()
            with self._lock:
                stop_message = execution.stop_message
                preempted = execution.preempted or requested
                q, q_time, q_stamp = self._q, max(self._q_time, execution.start), self._q_stamp
                wrench_gap = now - execution.last_wrench
                force = execution.recorder.latest
            elapsed = now - execution.start
            if preempted:
                self.stop(execution)
                return Outcome("preempted", "preempted: the arm was stopped", elapsed)
            failure = stop_message or self._gap_failure(now, q_time, wrench_gap)
            error = joint_error(q, execution.plan.joints[-1]) if q is not None else float("inf")
            duration = execution.plan.duration
            if failure is None and elapsed >= duration and error <= cfg.joint_tolerance:
                self._finish_recording(execution, q_stamp)
                return Outcome("succeeded", "", elapsed)
            if failure is None and elapsed > duration + cfg.settle_time:
                failure = (f"timeout: final point not reached within {elapsed:.2f} s "
                           f"(trajectory {duration:.2f} s + settle_time {cfg.settle_time} s); "
                           f"largest joint error {error:.4f} rad > joint_tolerance "
                           f"{cfg.joint_tolerance} rad")
            if failure is not None:
                self.stop(execution)
                rospy.logwarn(f"learning_server: {failure}")
                return Outcome("aborted", failure, elapsed)
            if now >= next_feedback:
                feedback(float(min(1.0, elapsed / duration)) if duration > 0 else 1.0, force)
                next_feedback = now + 1.0 / cfg.feedback_rate
            try:
                rate.sleep()
            except rospy.ROSTimeMovedBackwardsException:
                continue
            except rospy.ROSInterruptException:
                self.stop(execution)
                return Outcome("aborted", "learning_server shut down during the motion", elapsed)

    def _finish_recording(self, execution: Execution, arrival: float) -> None:
        """Stops recording once a wrench stamped at or after arrival [s] (the joint state that
        showed the end reached) came, or after sensor_timeout: the wrench of that instant
        may arrive after the joint state."""
        deadline = rospy.get_rostime().to_sec() + self.config.sensor_timeout
        while rospy.get_rostime().to_sec() < deadline and not rospy.is_shutdown():
            with self._lock:
                if execution.last_wrench_stamp >= arrival:
                    break
            rospy.sleep(0.002)
        with self._lock:
            execution.recording = False

    def run_goal(self, execution: Execution, action: Any, feedback: Callable[[float, float], None],
                 result: Any) -> Outcome | None:
        """Monitors a sent execution for an actionlib goal of `action` (a SimpleActionServer)
        and releases the arm. Sets result.duration [s] and result.message; a cancelled or
        failed motion ends the goal (preempted / aborted) and gives None, a finished one is
        returned for the server to end with its own result."""
        try:
            outcome = self.monitor(execution, action.is_preempt_requested, feedback)
        finally:
            self.release(execution)
        result.duration = outcome.elapsed
        result.message = outcome.message
        if outcome.status == "preempted":
            action.set_preempted(result, result.message)
        elif outcome.status == "aborted":
            action.set_aborted(result, result.message)
        else:
            return outcome
        return None

    def _gap_failure(self, now: float, q_time: float, wrench_gap: float) -> str | None:
        cfg = self.config
        if wrench_gap > cfg.sensor_timeout:
            return (f"sensor timeout: no wrench on {WRENCH_TOPIC} for {wrench_gap:.3f} s > "
                    f"sensor_timeout {cfg.sensor_timeout} s")
        if now - q_time > cfg.joint_state_timeout:
            return (f"joint states stale: no {JOINT_TOPIC} for {now - q_time:.3f} s > "
                    f"joint_state_timeout {cfg.joint_state_timeout} s")
        return None

    def joint_record(self, execution: Execution) -> tuple[np.ndarray, np.ndarray]:
        """(N,) [s] from the trajectory's start and (N, 7) [rad]: the measured joint states."""
        with self._lock:
            times = np.array(execution.joint_times, dtype=float) - execution.start
            joints = np.array(execution.joint_samples, dtype=float).reshape(-1, 7)
        return times, joints
