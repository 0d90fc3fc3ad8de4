"""ideal_robot_node: a kinematic Panda that follows JointTrajectory commands exactly.

Subscribes the controller command topic (trajectory_msgs/JointTrajectory); publishes
/joint_states and /ft_sensor/wrench (frame ft_sensor) from the spring profile of
harness_learning.robot.ideal_model. Its controller refuses a command with non-finite values
or whose first point is more than max_start_distance from the arm (logged, the arm goes on).
Faults are switched with std_srvs/SetBool services ~<fault>, fault in ideal_robot_model.FAULTS:
drop_wrench, freeze_joint_states, ignore_commands, force_spike, nan_joint_state (NaN in joint
nan_joint), nan_wrench (NaN in component nan_wrench_component), creep (joint 1 drifts at
creep_rate, dropping the trajectory, as an arm pushed away), bias_drift (the sensor bias
bias_drift grows from switch-on).

Parameters (private): the keys of config/robot.yaml and config/ideal_robot.yaml;
/robot_description (URDF) for the kinematics.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import rospy
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, SetBoolRequest, SetBoolResponse
from trajectory_msgs.msg import JointTrajectory

from harness_learning import core
from harness_learning.common.quoting import quote
from harness_learning.execution.planning import check_start
from harness_learning.robot.config import RobotConfig
from harness_learning.robot.ideal_model import FAULTS, IdealRobotConfig, TrajectoryFollower
from harness_learning.ros import convert

MAX_BACKLOG = 0.5  # [s] longest stall whose samples are published late rather than skipped


class IdealRobot:
    """Publishes joint states and wrenches of a robot that moves exactly as commanded."""

    def __init__(self, config: IdealRobotConfig, urdf_xml: str, base_frame: str) -> None:
        self._config = config
        self._kinematics = core.PandaKinematics(urdf_xml, base_frame, config.tcp_frame)
        self._follower = TrajectoryFollower(config.initial_joints)
        self._faults = dict(config.faults)
        self._drift_on = 0.0  # [s] rospy time the bias drift was switched on
        self._rng = np.random.default_rng(config.seed)
        self._lock = threading.Lock()
        # Queues that hold a MAX_BACKLOG burst of late samples (spin).
        self._joint_pub = rospy.Publisher("/joint_states", JointState,
                                          queue_size=math.ceil(config.joint_state_rate
                                                               * MAX_BACKLOG) + 10)
        self._wrench_pub = rospy.Publisher("/ft_sensor/wrench", WrenchStamped,
                                           queue_size=math.ceil(config.wrench_rate
                                                                * MAX_BACKLOG) + 10)
        rospy.Subscriber(config.command_topic, JointTrajectory, self._on_command, queue_size=10)
        self._services = [rospy.Service(f"~{name}", SetBool, self._fault_switch(name))
                          for name in FAULTS]

    def _fault_switch(self, name: str):
        def handle(request: SetBoolRequest) -> SetBoolResponse:
            with self._lock:
                if name == "bias_drift" and request.data and not self._faults[name]:
                    self._drift_on = rospy.get_rostime().to_sec()
                self._faults[name] = bool(request.data)
            rospy.loginfo("ideal_robot: fault %s %s", name, "on" if request.data else "off")
            return SetBoolResponse(success=True, message=f"{name} = {bool(request.data)}")
        return handle

    def _on_command(self, msg: JointTrajectory) -> None:
        now = rospy.get_rostime().to_sec()
        with self._lock:
            if self._faults["ignore_commands"]:
                return
        try:
            times, joints = convert.joint_trajectory_to_arrays(msg, self._config.joint_names)
            start = msg.header.stamp.to_sec() if not msg.header.stamp.is_zero() else now
            with self._lock:
                if len(times):  # the controller refuses a trajectory it would jump to
                    check_start(joints[0], self._follower.position(now), self._config.joint_names,
                                self._config.max_start_distance)
                self._follower.command(start, times, joints, now)
        except ValueError as error:  # GoalError included
            rospy.logerr("ideal_robot: command rejected: %s", quote(error))

    def _wrench(self, q: np.ndarray, faults: dict[str, bool], now: float) -> np.ndarray:
        cfg = self._config
        profile = cfg.profile
        base_from_sensor = self._kinematics.forward_link(q, cfg.sensor_frame)
        p_tcp = self._kinematics.forward(q)[:3, 3]
        extra = np.zeros(3)
        if faults["force_spike"]:
            extra[2] += cfg.spike_force
        if faults["bias_drift"]:
            extra += cfg.drift.force(max(0.0, now - self._drift_on))
        noise = self._rng.normal(0.0, profile.noise_std, 3) if profile.noise_std > 0 else None
        wrench = profile.wrench(base_from_sensor, p_tcp, extra_force=extra, noise=noise)
        if faults["nan_wrench"]:
            wrench[cfg.nan_wrench_component] = np.nan
        return wrench

    def spin(self) -> None:
        """Publishes a wrench every 1/wrench_rate [s] and a joint state every k-th sample
        (k = wrench/joint rate), each taken at its time on a fixed grid and stamped with it,
        as a sensor samples on its own clock: after a stall of this node (a loaded machine)
        the samples due meanwhile go out at once, late, not lost (up to MAX_BACKLOG [s]; a
        longer stall or a clock jump restarts the grid at the present)."""
        cfg = self._config
        every = max(1, round(cfg.wrench_rate / cfg.joint_state_rate))
        period = 1.0 / max(cfg.wrench_rate, cfg.joint_state_rate)  # [s]
        cycle, due = 0, rospy.get_rostime().to_sec()
        while not rospy.is_shutdown():
            now = rospy.get_rostime().to_sec()
            if now - due > MAX_BACKLOG or due - now > 2.0 * period:
                due = now
            while due <= now:
                self._publish_sample(due, cycle % every == 0, period)
                cycle, due = cycle + 1, due + period
            try:
                rospy.sleep(due - rospy.get_rostime().to_sec())
            except rospy.ROSTimeMovedBackwardsException:
                continue

    def _publish_sample(self, t: float, with_joints: bool, period: float) -> None:
        """The wrench (and, with_joints, the joint state) of the arm at time t [s]."""
        cfg = self._config
        stamp = rospy.Time.from_sec(t)
        with self._lock:
            faults = dict(self._faults)
            q = self._follower.position(t)
            if faults["creep"]:
                q = q + np.eye(len(q))[0] * cfg.creep_rate * period
                self._follower.hold(q)
        if with_joints and not faults["freeze_joint_states"]:
            published = q.copy()
            if faults["nan_joint_state"]:
                published[cfg.nan_joint] = np.nan
            self._joint_pub.publish(convert.joint_state_msg(cfg.joint_names, published, stamp))
        if not faults["drop_wrench"]:
            wrench = self._wrench(q, faults, t)
            self._wrench_pub.publish(convert.array_to_wrench(wrench, cfg.sensor_frame, stamp))


def main() -> None:
    """Entry point of nodes/ideal_robot_node."""
    rospy.init_node("ideal_robot")
    params = rospy.get_param("~")
    try:
        robot_config = RobotConfig.from_dict(params, rospy.resolve_name("~"))
        config = IdealRobotConfig.from_config(robot_config, params)
        urdf_xml = rospy.get_param("/robot_description")
        robot = IdealRobot(config, urdf_xml, robot_config.arm.base_frame)
    except (KeyError, ValueError) as error:
        rospy.logfatal("ideal_robot: bad configuration: %s", error)
        raise SystemExit(1) from error
    rospy.loginfo("ideal_robot: following %s, wrench at %.0f Hz, joint states at %.0f Hz",
                  config.command_topic, config.wrench_rate, config.joint_state_rate)
    try:
        robot.spin()
    except rospy.ROSInterruptException:
        pass
