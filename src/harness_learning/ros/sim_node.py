"""sim_node: the MuJoCo harness board behind exactly the robot's ROS interface.

Follows trajectory_msgs/JointTrajectory on the controller command topic in simulation time and
publishes /joint_states, /ft_sensor/wrench (1 kHz, frame ft_sensor), /top_camera/image_raw
(bgr8, only while subscribed), /wrist_camera/image_raw + camera_info (only while subscribed),
/sim/board_markers (cables and clips for rviz, only while subscribed) and /clock. Simulation
time runs as fast as the physics allows (or at most max_real_time_factor × wall time).

Services: ~reset, ~grasp, ~release, ~save_state (std_srvs/Trigger), ~set_board_pose
(harness_learning/SetBoardPose). World calls run in the stepping thread, between steps.

Parameters (private): task (default spc1; ~reset restores its start state), reset_state (a
named world state ~reset restores instead, default ""), save_state_name (default "saved"),
board (default config/board.yaml), robot (default config/robot.yaml), tasks_dir, seed (0),
noise (true), command_topic, joint_state_rate [Hz] (250), top_camera_rate [Hz] (2),
wrist_camera_rate [Hz] (1), marker_rate [Hz] (2), max_real_time_factor (0 = unlimited).
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable

import numpy as np
import rospy
from geometry_msgs.msg import Point, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_srvs.srv import Trigger, TriggerResponse
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from harness_learning.ros import convert
from harness_learning.sim import World, load_board_config
from harness_learning.sim.runner import PACKAGE_ROOT, SENSOR_PERIOD, Runner, TrajectoryFollower
from harness_learning.srv import SetBoardPose, SetBoardPoseResponse

JOINT_NAMES = [f"panda_joint{i}" for i in range(1, 8)]


def image_msg(bgr: np.ndarray, frame_id: str, stamp: rospy.Time) -> Image:
    """HxWx3 BGR uint8 array -> sensor_msgs/Image (bgr8)."""
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(bgr.shape[0]), int(bgr.shape[1])
    msg.encoding = "bgr8"
    msg.is_bigendian = 0
    msg.step = 3 * msg.width
    msg.data = np.ascontiguousarray(bgr, dtype=np.uint8).tobytes()
    return msg


def camera_info_msg(info: dict, stamp: rospy.Time) -> CameraInfo:
    """World.camera_info dict (width, height, K (3x3), frame_id) -> ideal pinhole CameraInfo."""
    k = np.asarray(info["K"], dtype=float).reshape(3, 3)
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = info["frame_id"]
    msg.width, msg.height = int(info["width"]), int(info["height"])
    msg.distortion_model = "plumb_bob"
    msg.D = [0.0] * 5
    msg.K = k.reshape(-1).tolist()
    msg.R = np.eye(3).reshape(-1).tolist()
    msg.P = np.hstack((k, np.zeros((3, 1)))).reshape(-1).tolist()
    return msg


class SimNode:
    """Steps the world, follows commands, publishes sensors, serves the world's services."""

    def __init__(self) -> None:
        p = rospy.get_param
        board = p("~board", str(PACKAGE_ROOT / "config" / "board.yaml"))
        robot = p("~robot", str(PACKAGE_ROOT / "config" / "robot.yaml"))
        self.world = World(load_board_config(board), robot_yaml=robot,
                           seed=int(p("~seed", 0)), noise=bool(p("~noise", True)))
        self.runner = Runner(self.world, robot,
                             p("~tasks_dir", str(PACKAGE_ROOT / "config" / "tasks")))
        self.task = str(p("~task", "spc1"))
        self.max_rtf = float(p("~max_real_time_factor", 0.0))
        dt = self.world.dt
        self.every_sample = max(1, round(SENSOR_PERIOD / dt))
        self.every_joint = max(1, round(1.0 / float(p("~joint_state_rate", 250.0)) / dt))
        self.every_top = max(1, round(1.0 / float(p("~top_camera_rate", 2.0)) / dt))
        self.every_wrist = max(1, round(1.0 / float(p("~wrist_camera_rate", 1.0)) / dt))
        self.every_marker = max(1, round(1.0 / float(p("~marker_rate", 2.0)) / dt))
        self.sensor_frame = "ft_sensor"
        self.timing = {"physics": 0.0, "publish": 0.0, "render": 0.0}

        self._requests: queue.Queue = queue.Queue()
        self.reset_world()
        self.follower = TrajectoryFollower(self.world.joint_positions)

        self.clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
        self.joint_pub = rospy.Publisher("/joint_states", JointState, queue_size=10)
        self.wrench_pub = rospy.Publisher("/ft_sensor/wrench", WrenchStamped, queue_size=100)
        self.top_pub = rospy.Publisher("/top_camera/image_raw", Image, queue_size=1)
        self.wrist_pub = rospy.Publisher("/wrist_camera/image_raw", Image, queue_size=1)
        self.wrist_info_pub = rospy.Publisher("/wrist_camera/camera_info", CameraInfo,
                                              queue_size=1)
        self.marker_pub = rospy.Publisher("/sim/board_markers", MarkerArray, queue_size=1)
        rospy.Subscriber(p("~command_topic", "/position_joint_trajectory_controller/command"),
                         JointTrajectory, self._on_command, queue_size=10, tcp_nodelay=True)
        self._services = [
            rospy.Service("~reset", Trigger, self._trigger(self._reset)),
            rospy.Service("~grasp", Trigger, self._trigger(self._grasp)),
            rospy.Service("~release", Trigger, self._trigger(self._release)),
            rospy.Service("~save_state", Trigger, self._trigger(self._save)),
            rospy.Service("~set_board_pose", SetBoardPose, self._set_board_pose),
        ]

    # --- world operations (run in the stepping thread) ------------------------------------
    def reset_world(self) -> str:
        name = str(rospy.get_param("~reset_state", ""))
        if name:
            self.world.restore_state(name)
            return f"restored state {name!r}"
        self.runner.prepare(self.task)
        return f"restored the start state of task {self.task!r}"

    def _reset(self) -> str:
        message = self.reset_world()
        self.follower.hold(self.world.joint_positions)
        return message

    def _grasp(self) -> str:
        self.world.grasp()
        return "grasped"

    def _release(self) -> str:
        self.world.release()
        return "released"

    def _save(self) -> str:
        name = str(rospy.get_param("~save_state_name", "saved"))
        self.world.save_state(name)
        return f"saved state {name!r}"

    def _run_in_loop(self, fn: Callable[[], str], timeout: float = 120.0) -> tuple[bool, str]:
        done = threading.Event()
        box: list[tuple[bool, str]] = []

        def job() -> None:
            try:
                box.append((True, fn()))
            except (ValueError, KeyError, RuntimeError) as error:
                box.append((False, str(error)))
            done.set()

        self._requests.put(job)
        if not done.wait(timeout):
            return False, f"the simulation did not serve the request within {timeout} s"
        return box[0]

    def _trigger(self, fn: Callable[[], str]):
        def handle(_request) -> TriggerResponse:
            ok, message = self._run_in_loop(fn)
            if not ok:
                rospy.logerr("sim_node: %s", message)
            return TriggerResponse(success=ok, message=message)
        return handle

    def _set_board_pose(self, request) -> SetBoardPoseResponse:
        def move() -> str:
            self.world.set_board_pose(request.x, request.y, request.yaw)
            return ""
        ok, message = self._run_in_loop(move)
        return SetBoardPoseResponse(success=ok, message=message)

    def _on_command(self, msg: JointTrajectory) -> None:
        try:
            times, joints = convert.joint_trajectory_to_arrays(msg, JOINT_NAMES)
            start = msg.header.stamp.to_sec() if not msg.header.stamp.is_zero() else 0.0
            self.follower.command(max(start, self.world.time), times, joints)
        except ValueError as error:
            rospy.logerr("sim_node: command rejected: %s", error)

    # --- stepping -------------------------------------------------------------------------
    def _markers(self, stamp: rospy.Time) -> MarkerArray:
        array = MarkerArray()
        for i, (name, cable) in enumerate(self.world.board.cables.items()):
            m = Marker()
            m.header.frame_id, m.header.stamp = "panda_link0", stamp
            m.ns, m.id, m.type, m.action = "cables", i, Marker.LINE_STRIP, Marker.ADD
            m.pose.orientation.w = 1.0
            m.scale.x = float(cable.diameter)
            r, g, b = cable.rgb
            m.color.r, m.color.g, m.color.b, m.color.a = r, g, b, 1.0
            m.points = [Point(*map(float, q)) for q in self.world.cable_points(name)]
            array.markers.append(m)
        return array

    def step_once(self, k: int) -> None:
        """One physics step and whatever is due after it (k: step counter)."""
        world = self.world
        t0 = time.perf_counter()
        q = self.follower.sample(world.time + world.dt)
        world.step(q)
        t1 = time.perf_counter()
        self.timing["physics"] += t1 - t0
        if k % self.every_sample:
            return
        stamp = rospy.Time.from_sec(world.time)
        self.clock_pub.publish(Clock(clock=stamp))
        self.wrench_pub.publish(convert.array_to_wrench(world.wrench(), self.sensor_frame, stamp))
        if k % self.every_joint == 0:
            self.joint_pub.publish(convert.joint_state_msg(JOINT_NAMES, world.joint_positions,
                                                           stamp))
        t2 = time.perf_counter()
        self.timing["publish"] += t2 - t1
        if k % self.every_top == 0 and self.top_pub.get_num_connections() > 0:
            self.top_pub.publish(image_msg(world.render_top(), "top_camera", stamp))
        if k % self.every_wrist == 0 and (self.wrist_pub.get_num_connections() > 0
                                          or self.wrist_info_pub.get_num_connections() > 0):
            info = world.camera_info("wrist")
            self.wrist_pub.publish(image_msg(world.render_wrist(), info["frame_id"], stamp))
            self.wrist_info_pub.publish(camera_info_msg(info, stamp))
        if k % self.every_marker == 0 and self.marker_pub.get_num_connections() > 0:
            self.marker_pub.publish(self._markers(stamp))
        self.timing["render"] += time.perf_counter() - t2

    def spin(self) -> None:
        k = 0
        wall0, sim0 = time.monotonic(), self.world.time
        while not rospy.is_shutdown():
            while not self._requests.empty():
                self._requests.get()()
                wall0, sim0 = time.monotonic(), self.world.time
            k += 1
            self.step_once(k)
            if self.max_rtf > 0.0:
                ahead = (self.world.time - sim0) / self.max_rtf - (time.monotonic() - wall0)
                if ahead > 0.0:
                    time.sleep(ahead)


def main() -> None:
    """Entry point of nodes/sim_node."""
    rospy.init_node("sim_node")
    try:
        node = SimNode()
    except (KeyError, ValueError, RuntimeError, OSError) as error:
        rospy.logfatal("sim_node: cannot start: %s", error)
        raise SystemExit(1) from error
    rospy.loginfo("sim_node: world dt %.4f s, task %s, max real-time factor %s",
                  node.world.dt, node.task, node.max_rtf or "unlimited")
    node.spin()
    rospy.loginfo("sim_node: %.1f s simulated; wall s in physics %.1f, publish %.1f, render %.1f",
                  node.world.time, *node.timing.values())

