"""Shared client side of the learning_server rostests (run against ideal_robot_node).

Records every JointTrajectory on the command topic and every wrench, with receipt times, so
that a test can check what the server commanded and recompute the forces it returned.
"""

from __future__ import annotations

import threading
import time

import actionlib
import numpy as np
import rospy
from geometry_msgs.msg import WrenchStamped
from harness_learning.msg import ExecutePathAction, ExecutePathGoal
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool
from trajectory_msgs.msg import JointTrajectory

from harness_learning import core
from harness_learning.execution.server_config import ServerConfig
from harness_learning.execution.validation import PathRequest
from harness_learning.robot.ideal_model import FAULTS
from harness_learning.ros import convert

DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # TCP orientation x, y, z, w: fingers pointing down
# Two short 4-waypoint loops near the ready pose (TCP at 0.307, 0, 0.465) [m] in panda_link0.
PATH_A = np.array([[0.35, 0.00, 0.40], [0.40, 0.05, 0.40], [0.45, 0.00, 0.38],
                   [0.40, -0.05, 0.40]])
PATH_B = np.array([[0.42, -0.03, 0.36], [0.38, 0.02, 0.38], [0.36, -0.04, 0.41],
                   [0.40, 0.00, 0.42]])


def goal(positions: np.ndarray, speed: float = 0.25, frame: str = "panda_link0",
         orientation: np.ndarray = DOWN) -> ExecutePathGoal:
    """An ExecutePath goal through positions (M, 3) [m] at speed [m/s]."""
    request = PathRequest(frame=frame, positions=np.asarray(positions, dtype=float),
                          orientation=np.asarray(orientation, dtype=float), speed=speed)
    return ExecutePathGoal(path=convert.path_to_msg(request))


class ServerHarness:
    """Action client, topic recorders, fault switches and the robot's kinematics."""

    def __init__(self) -> None:
        params = rospy.get_param("/learning_server")
        self.config = ServerConfig.from_dict(params)
        self.kinematics = core.PandaKinematics(rospy.get_param("/robot_description"),
                                               self.config.base_frame, self.config.tip_frame)
        self._lock = threading.Lock()
        self.commands: list[tuple[float, JointTrajectory]] = []
        self.wrenches: list[tuple[float, float, np.ndarray]] = []  # receipt, stamp, (6,)
        self.q: np.ndarray | None = None
        self.joint_log: list[tuple[float, np.ndarray]] = []  # header stamp, (7,) as received
        self.feedback: list[tuple[float, float, float]] = []  # receipt, progress, force
        self._command_sub = rospy.Subscriber(self.config.command_topic, JointTrajectory,
                                             self._on_command, queue_size=100)
        rospy.Subscriber("/ft_sensor/wrench", WrenchStamped, self._on_wrench, queue_size=1000)
        rospy.Subscriber("/joint_states", JointState, self._on_joint_state, queue_size=10)
        self.client = actionlib.SimpleActionClient("/learning_server/execute_path",
                                                   ExecutePathAction)
        if not self.client.wait_for_server(rospy.Duration(60.0)):
            raise RuntimeError("/learning_server/execute_path did not come up within 60 s")
        self._faults = {}
        for name in FAULTS:
            rospy.wait_for_service(f"/ideal_robot/{name}", 30.0)
            self._faults[name] = rospy.ServiceProxy(f"/ideal_robot/{name}", SetBool)
        deadline = rospy.get_time() + 30.0
        while (self.current_joints() is None or self._command_sub.get_num_connections() < 2) \
                and rospy.get_time() < deadline:
            rospy.sleep(0.05)  # the server's and the robot's ends of the command topic

    def _on_command(self, msg: JointTrajectory) -> None:
        with self._lock:
            self.commands.append((rospy.get_time(), msg))

    def _on_wrench(self, msg: WrenchStamped) -> None:
        with self._lock:
            self.wrenches.append((rospy.get_time(), msg.header.stamp.to_sec(),
                                  convert.wrench_to_array(msg)))

    def _on_joint_state(self, msg: JointState) -> None:
        q = convert.joint_positions(msg, self.config.joint_names)
        with self._lock:
            self.joint_log.append((msg.header.stamp.to_sec(), q))
            if np.all(np.isfinite(q)):
                self.q = q

    def current_joints(self) -> np.ndarray | None:
        with self._lock:
            return None if self.q is None else self.q.copy()

    def stamped_commands_since(self, t: float) -> list[tuple[float, JointTrajectory]]:
        """(receipt time [s], command) of the commands received at or after t [s]."""
        with self._lock:
            return [(stamp, msg) for stamp, msg in self.commands if stamp >= t]

    def commands_since(self, t: float) -> list[JointTrajectory]:
        return [msg for _, msg in self.stamped_commands_since(t)]

    def holds_since(self, t: float, timeout: float = 1.0) -> list[JointTrajectory]:
        """Single-point (hold) commands received since t [s].

        Waits up to timeout [s] wall for the first one: the command and the action result
        travel on different connections, so the result may be read first on a loaded machine.
        Then waits a little longer so that a duplicate hold would be counted too.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(len(m.points) == 1 for m in self.commands_since(t)):
                time.sleep(0.1)
                break
            time.sleep(0.01)
        return [m for m in self.commands_since(t) if len(m.points) == 1]

    def wrenches_between(self, t0: float, t1: float) -> np.ndarray:
        """(N, 6) wrenches received in [t0, t1] [s]."""
        with self._lock:
            rows = [w for receipt, _, w in self.wrenches if t0 <= receipt <= t1]
        return np.array(rows).reshape(-1, 6)

    def stamped_wrenches_since(self, t: float) -> list[tuple[float, np.ndarray]]:
        """(header stamp [s], (6,) wrench) of the wrenches stamped at or after t [s]."""
        with self._lock:
            return [(stamp, w) for _, stamp, w in self.wrenches if stamp >= t]

    def joints_since(self, t: float) -> list[tuple[float, np.ndarray]]:
        """(header stamp [s], (7,) joints) of the joint states stamped at or after t [s]."""
        with self._lock:
            return [(stamp, q) for stamp, q in self.joint_log if stamp >= t]

    def fault(self, name: str, on: bool) -> None:
        self._faults[name](on)

    def clear_faults(self) -> None:
        for name in FAULTS:
            self.fault(name, False)

    def run(self, path_goal: ExecutePathGoal, timeout: float = 30.0):
        """Sends the goal, waits; returns (state, result, t_sent, t_done) in rospy seconds."""
        t_sent = rospy.get_time()
        self.client.send_goal(path_goal, feedback_cb=self._on_feedback)
        if not self.client.wait_for_result(rospy.Duration(timeout)):
            raise AssertionError(f"no result within {timeout} s")
        return self.client.get_state(), self.client.get_result(), t_sent, rospy.get_time()

    def _on_feedback(self, feedback) -> None:
        with self._lock:
            self.feedback.append((rospy.get_time(), feedback.progress, feedback.contact_force))

    def trajectory_received_at(self, since: float) -> float:
        """When [s] the first multi-point command after since [s] was received."""
        stamps = [stamp for stamp, msg in self.stamped_commands_since(since)
                  if len(msg.points) > 1]
        if not stamps:
            raise AssertionError(f"no trajectory command since {since:.3f} s")
        return stamps[0]

    def wait_for_trajectory(self, since: float, timeout: float = 5.0) -> JointTrajectory:
        """The first multi-point command received after since [s]."""
        deadline = rospy.get_time() + timeout
        while rospy.get_time() < deadline:
            multi = [m for m in self.commands_since(since) if len(m.points) > 1]
            if multi:
                return multi[0]
            rospy.sleep(0.002)
        raise AssertionError(f"no trajectory command within {timeout} s")

    def tcp_position(self, q: np.ndarray) -> np.ndarray:
        return self.kinematics.forward(q)[:3, 3]
