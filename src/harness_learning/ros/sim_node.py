"""sim_node: the MuJoCo harness board behind exactly the robot's ROS interface.

Follows trajectory_msgs/JointTrajectory on the controller command topic in simulation time (the
arm tracks the command through `ArmTracking`, as the runner's arm does) and publishes
/joint_states, /ft_sensor/wrench (1 kHz, frame ft_sensor), /top_camera/image_raw (bgr8),
/wrist_camera/image_raw + camera_info (only while subscribed), /sim/board_markers (cables for
rviz and tests, only while subscribed) and /clock (250 Hz). Wrench and joint-state messages
are written in batches just before each /clock message (every 4 ms of simulated time).
Simulation time runs as fast as the physics allows (or at most max_real_time_factor × wall
time) and never goes backwards, not even across ~reset (a restored state keeps the clock).

The top camera renders at top_camera_rate only while the arm is idle (no trajectory running:
the learning loop takes its pictures at rest; the first frame as soon as the arm has come to
rest) and at top_camera_moving_rate while it moves (default 0: none), and only while someone
subscribes. Rendering stops the stepping thread, so
it costs wall time, never simulated time.

Services: ~reset, ~grasp, ~release, ~save_state (std_srvs/Trigger), ~set_board_pose
(harness_learning/SetBoardPose). World calls run in the stepping thread, between steps.

Parameters (private): task (default spc1; ~reset restores its start state), reset_state (a
named world state ~reset restores instead, default ""), save_state_name (default "saved"),
board (default config/board.yaml), robot (default config/robot.yaml), tasks_dir, seed (0),
noise (true), command_topic, joint_state_rate [Hz] (250), clock_rate [Hz] (250: every node
subscribes /clock, so each message costs one write per node), top_camera_rate [Hz] (2),
top_camera_moving_rate [Hz] (0), wrist_camera_rate [Hz] (1), marker_rate [Hz] (2),
max_real_time_factor (0 = unlimited). Rates are in simulated time.
"""

from __future__ import annotations

import queue
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import rospy
from geometry_msgs.msg import Point, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_srvs.srv import Trigger, TriggerResponse
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from harness_learning.ros import convert
from harness_learning.ros.batch import Batch
from harness_learning.sim import World, load_board_config
from harness_learning.sim.runner import (
    PACKAGE_ROOT,
    SENSOR_PERIOD,
    TRACKING_SETTLE,
    ArmTracking,
    Runner,
    TrajectoryFollower,
)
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


@dataclass(frozen=True)
class Rates:
    """Publishing rates [Hz of simulated time]; 0 = never (top_camera_moving only)."""

    joint_state: float = 250.0
    clock: float = 250.0
    top_camera: float = 2.0
    top_camera_moving: float = 0.0
    wrist_camera: float = 1.0
    markers: float = 2.0

    def __post_init__(self) -> None:
        for key, value in vars(self).items():
            least = "≥ 0" if key == "top_camera_moving" else "> 0"
            if not (value >= 0.0 if key == "top_camera_moving" else value > 0.0):
                raise ValueError(f"sim_node rate {key} = {value!r} Hz: must be {least}")

    @staticmethod
    def from_parameters() -> Rates:
        """From the private parameters ~<field>_rate (~marker_rate for markers)."""
        d = Rates()
        return Rates(**{f: float(rospy.get_param(f"~{f.rstrip('s')}_rate", v))
                        for f, v in vars(d).items()})


def _every(rate: float, dt: float) -> int:
    """Steps of dt [s] between two events at rate [Hz]; 0 = never."""
    return max(1, round(1.0 / rate / dt)) if rate > 0.0 else 0


class SimNode:
    """Steps the world, follows commands, publishes sensors, serves the world's services.

    make_publisher(topic, type, queue_size) builds the publishers (rospy.Publisher; the bench
    passes one that only serialises). `connect()` adds the command subscriber and services.
    """

    def __init__(self, world: World, runner: Runner, task: str, rates: Rates | None = None,
                 max_rtf: float = 0.0, make_publisher: Callable = rospy.Publisher) -> None:
        self.world, self.runner, self.task = world, runner, task
        rates = rates or Rates()
        self.max_rtf = float(max_rtf)
        dt = world.dt
        self.every_sample = max(1, round(SENSOR_PERIOD / dt))
        self.every_joint = _every(rates.joint_state, dt)
        self.every_clock = _every(rates.clock, dt)
        self.top_period = 1.0 / rates.top_camera  # [s] at rest
        self.top_period_moving = 1.0 / rates.top_camera_moving if rates.top_camera_moving else 0.0
        self._was_moving = False
        self._next_top = world.time  # [s] world time of the next top frame
        self.every_wrist = _every(rates.wrist_camera, dt)
        self.every_marker = _every(rates.markers, dt)
        self.timing = dict.fromkeys(("physics", "messages", "top camera", "wrist camera",
                                     "markers"), 0.0)
        self.k = 0  # steps so far
        self.timer = time.perf_counter  # what `timing` [s] is measured with
        self._requests: queue.Queue = queue.Queue()
        self.follower = TrajectoryFollower(world.joint_positions)
        self.arm = ArmTracking(world.joint_positions)

        def pub(topic, kind, size):
            with warnings.catch_warnings():  # queue_size None (synchronous) is meant here
                warnings.simplefilter("ignore", SyntaxWarning)
                return make_publisher(topic, kind, queue_size=size)
        # The 1 kHz streams are written synchronously and in batches, flushed before each
        # /clock: rospy's queued publishing hands every message to a writer thread per
        # subscriber and yields the GIL to it, and every write wakes a subscriber, which cost
        # more wall time than the physics. Images stay queued (latest only).
        self.clock_pub = pub("/clock", Clock, None)
        self.joint_pub = pub("/joint_states", JointState, None)
        self.wrench_pub = pub("/ft_sensor/wrench", WrenchStamped, None)
        self._batches = (Batch(self.wrench_pub), Batch(self.joint_pub))
        self.top_pub = pub("/top_camera/image_raw", Image, 1)
        self.wrist_pub = pub("/wrist_camera/image_raw", Image, 1)
        self.wrist_info_pub = pub("/wrist_camera/camera_info", CameraInfo, 1)
        self.marker_pub = pub("/sim/board_markers", MarkerArray, 1)
        # Reused messages: publish() serialises at once, so filling them again is safe.
        self._clock = Clock()
        self._wrench = WrenchStamped()
        self._wrench.header.frame_id = "ft_sensor"
        self._joints = JointState()
        self._joints.name = list(JOINT_NAMES)

    def connect(self, command_topic: str) -> None:
        """Subscribes the trajectory commands and offers the services (needs rospy.init_node)."""
        rospy.Subscriber(command_topic, JointTrajectory, self._on_command, queue_size=10,
                         tcp_nodelay=True)
        self._services = [
            rospy.Service("~reset", Trigger, self._trigger(self._reset)),
            rospy.Service("~grasp", Trigger, self._trigger(self._grasp)),
            rospy.Service("~release", Trigger, self._trigger(self._release)),
            rospy.Service("~save_state", Trigger, self._trigger(self._save)),
            rospy.Service("~set_board_pose", SetBoardPose, self._set_board_pose),
        ]

    # --- world operations (run in the stepping thread) ------------------------------------
    def reset_world(self, state: str = "") -> str:
        """Restores the named world state (or the task's start state) with the clock kept."""
        if state:
            self.runner.restore(state)  # not world.restore_state: that rewinds the clock
            message = f"restored state {state!r}"
        else:
            self.runner.prepare(self.task)
            message = f"restored the start state of task {self.task!r}"
        q = self.world.joint_positions
        self.follower.hold(q)
        self.arm.reset(q)
        return message

    def _reset(self) -> str:
        return self.reset_world(str(rospy.get_param("~reset_state", "")))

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
            self.command(max(start, self.world.time), times, joints)
        except ValueError as error:
            rospy.logerr("sim_node: command rejected: %s", error)

    def command(self, start: float, times: np.ndarray, joints: np.ndarray) -> None:
        """Queues a joint trajectory: times (K,) [s] after start [s of world time], joints
        (K, 7) [rad]."""
        self.follower.command(start, times, joints)

    # --- stepping -------------------------------------------------------------------------
    @property
    def moving(self) -> bool:
        """True while a trajectory runs (and the arm settles after its end)."""
        return self.world.time < self.follower.end_time + TRACKING_SETTLE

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
            m.points = [Point(*q) for q in self.world.cable_points(name).tolist()]
            array.markers.append(m)
        return array

    def _top_due(self) -> bool:
        """A top frame is due: at once when the arm comes to rest (or starts moving), then
        every top_period (top_period_moving while it moves; 0 = none)."""
        now, moving = self.world.time, self.moving
        if moving != self._was_moving:
            self._was_moving, self._next_top = moving, now
        period = self.top_period_moving if moving else self.top_period
        if period <= 0.0 or now < self._next_top - 1e-9:
            return False
        self._next_top = now + period
        return True

    def step_once(self) -> None:
        """One physics step and whatever is due after it."""
        world, timing = self.world, self.timing
        t0 = self.timer()
        world.step(self.arm.update(self.follower.sample(world.time + world.dt), world.dt))
        t1 = self.timer()
        timing["physics"] += t1 - t0
        self.k += 1
        k = self.k
        if k % self.every_sample:
            return
        stamp = rospy.Time.from_sec(world.time)
        w = self._wrench
        w.header.stamp = stamp
        f, tq = w.wrench.force, w.wrench.torque
        f.x, f.y, f.z, tq.x, tq.y, tq.z = world.wrench().tolist()
        wrenches, joints = self._batches
        wrenches.add(w)
        if k % self.every_joint == 0:
            self._joints.header.stamp = stamp
            self._joints.position = world.joint_positions.tolist()
            joints.add(self._joints)
        if k % self.every_clock == 0:  # after the samples it covers: none arrives "late"
            wrenches.flush()
            joints.flush()
            self._clock.clock = stamp
            self.clock_pub.publish(self._clock)
        t2 = self.timer()
        timing["messages"] += t2 - t1
        if self._top_due() and self.top_pub.get_num_connections() > 0:
            self.top_pub.publish(image_msg(world.render_top(), "top_camera", stamp))
            t3 = self.timer()
            timing["top camera"] += t3 - t2
            t2 = t3
        if k % self.every_wrist == 0 and (self.wrist_pub.get_num_connections() > 0
                                          or self.wrist_info_pub.get_num_connections() > 0):
            info = world.camera_info("wrist")
            self.wrist_pub.publish(image_msg(world.render_wrist(), info["frame_id"], stamp))
            self.wrist_info_pub.publish(camera_info_msg(info, stamp))
            t3 = self.timer()
            timing["wrist camera"] += t3 - t2
            t2 = t3
        if k % self.every_marker == 0 and self.marker_pub.get_num_connections() > 0:
            self.marker_pub.publish(self._markers(stamp))
            timing["markers"] += self.timer() - t2

    def serve_requests(self) -> bool:
        """Runs the queued service jobs; True if there were any."""
        served = False
        while not self._requests.empty():
            self._requests.get()()
            served = True
        return served

    def spin(self) -> None:
        wall0, sim0 = time.monotonic(), self.world.time
        while not rospy.is_shutdown():
            if self.serve_requests():
                wall0, sim0 = time.monotonic(), self.world.time
            self.step_once()
            if self.max_rtf > 0.0:
                ahead = (self.world.time - sim0) / self.max_rtf - (time.monotonic() - wall0)
                if ahead > 0.0:
                    time.sleep(ahead)


def main() -> None:
    """Entry point of nodes/sim_node."""
    rospy.init_node("sim_node")
    p = rospy.get_param
    try:
        robot = p("~robot", str(PACKAGE_ROOT / "config" / "robot.yaml"))
        world = World(load_board_config(p("~board", str(PACKAGE_ROOT / "config" / "board.yaml"))),
                      robot_yaml=robot, seed=int(p("~seed", 0)), noise=bool(p("~noise", True)))
        runner = Runner(world, robot, p("~tasks_dir", str(PACKAGE_ROOT / "config" / "tasks")))
        node = SimNode(world, runner, str(p("~task", "spc1")), Rates.from_parameters(),
                       float(p("~max_real_time_factor", 0.0)))
        node.reset_world(str(p("~reset_state", "")))
    except (KeyError, ValueError, RuntimeError, OSError) as error:
        rospy.logfatal("sim_node: cannot start: %s", error)
        raise SystemExit(1) from error
    node.connect(p("~command_topic", "/position_joint_trajectory_controller/command"))
    rospy.loginfo("sim_node: world dt %.4f s, task %s, max real-time factor %s",
                  world.dt, node.task, node.max_rtf or "unlimited")
    node.spin()
    rospy.loginfo("sim_node: %.1f s simulated; wall s %s", world.time,
                  ", ".join(f"{k} {v:.1f}" for k, v in node.timing.items()))
