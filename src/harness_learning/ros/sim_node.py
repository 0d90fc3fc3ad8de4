"""sim_node: the MuJoCo harness board behind exactly the robot's ROS interface.

(Slightly over 400 lines: the stepping loop, its trial clock and the services that act
between steps share the node's state; splitting them would pass that state around.)

Follows trajectory_msgs/JointTrajectory on the controller command topic in simulation time (the
arm tracks the command through `ArmTracking`, as the runner's arm does) and publishes
/joint_states, /ft_sensor/wrench (1 kHz, frame ft_sensor), /top_camera/image_raw (bgr8),
/wrist_camera/image_raw + camera_info (only while subscribed), /sim/board_markers (each
cable's shape as a LINE_STRIP in panda_link0, only while subscribed) and /clock (250 Hz).
Wrench and joint-state messages are written in batches just before each /clock message (every
4 ms of simulated time). Simulation time runs as fast as the physics allows (or at most
max_real_time_factor × wall time) and never goes backwards, not even across ~reset.

The controller refuses (logging both) a trajectory whose first point lies more than
max_start_distance from the arm's joints, as ros_control's would.

Reproducible trials: ~reset restores the named state and then holds the world
still, the clock running, until a trajectory moves the arm (or a grasp, release or board move
asks for physics; the clock meanwhile at most FROZEN_RTF × wall time): the idle time before a
trial changes nothing. The trial then runs on its own clock (0 at the trajectory's start,
quantised to the physics step) with the sensor noise restarted from the trial's seed (the
readings before it, e.g. the server's tare, from runner.tare_noise_seed(seed)), exactly as
`Runner.execute`. The trial seed is ~trial_seed when set (>= 0; read at each reset), else
seed + the number of resets so far.

The top camera renders at top_camera_rate only while the arm is idle (no trajectory running:
the learning loop takes its pictures at rest; the first frame as soon as the arm has come to
rest) and at top_camera_moving_rate while it moves (default 0: none), and only while someone
subscribes. Rendering stops the stepping thread, so it costs wall time, never simulated time.

Services: ~reset, ~grasp (success false with the world's reason when no bundle is between the
fingers), ~release, ~save_state (std_srvs/Trigger), ~set_board_pose
(harness_learning/SetBoardPose). World calls run in the stepping thread, between steps.

Parameters (private): task (default spc1; ~reset restores its start state), reset_state (a
named world state ~reset restores instead, default ""), save_state_name (default "saved"),
board (default config/board.yaml), robot (default config/robot.yaml), tasks_dir, task_order
(the tasks of tasks_dir in harness order, the chain of their initial_state; default the
thesis' six), seed (0),
trial_seed (-1: from seed), noise (true), command_topic, max_start_distance [rad] (0.05),
bias_drift [N/min ×3, N·m/min ×3] (zeros: off; the sensor bias grows linearly with simulated
time from the node's start, for the tare test), joint_state_rate [Hz] (250), clock_rate [Hz]
(250: every node subscribes /clock, so each message costs one write per node),
top_camera_rate [Hz] (2), top_camera_moving_rate [Hz] (0), wrist_camera_rate [Hz] (1),
marker_rate [Hz] (2), max_real_time_factor (0 = unlimited). Rates are in simulated time.
"""

from __future__ import annotations

import math
import queue
import threading
import time
import warnings
from collections.abc import Callable, Sequence

import numpy as np
import rospy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import ColorRGBA
from std_srvs.srv import Trigger, TriggerResponse
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from harness_learning.execution.planning import check_start
from harness_learning.execution.trajectory_follower import TrajectoryFollower
from harness_learning.robot.config import load_robot_config
from harness_learning.ros import convert
from harness_learning.ros.batch import Batch, Rates, every
from harness_learning.ros.path_markers import line_strip
from harness_learning.sim import SimulationFault, World, load_board_config
from harness_learning.sim.runner import (
    PACKAGE_ROOT,
    SENSOR_PERIOD,
    TASK_ORDER,
    TRACKING_SETTLE,
    ArmTracking,
    Runner,
    tare_noise_seed,
)
from harness_learning.srv import SetBoardPose, SetBoardPoseResponse

MAX_START_DISTANCE = 0.05  # [rad] default: farthest first trajectory point from the joints
FROZEN_RTF = 2.0  # real-time factor while the world is held still after a reset


class SimNode:
    """Steps the world, follows commands, publishes sensors, serves the world's services.

    make_publisher(topic, type, queue_size) builds the publishers (rospy.Publisher; the bench
    passes one that only serialises). `connect()` adds the command subscriber and services.
    """

    def __init__(self, world: World, runner: Runner, task: str, rates: Rates | None = None,
                 max_rtf: float = 0.0, make_publisher: Callable = rospy.Publisher,
                 max_start_distance: float = MAX_START_DISTANCE,
                 bias_drift: Sequence[float] = (0.0,) * 6, seed: int = 0) -> None:
        self.world, self.runner, self.task = world, runner, task
        self.max_start_distance = float(max_start_distance)
        self.bias_drift = np.asarray(bias_drift, dtype=float).reshape(6) / 60.0  # [N/s, N·m/s]
        if not np.all(np.isfinite(self.bias_drift)):
            raise ValueError(f"sim_node bias_drift = {list(bias_drift)}: must be finite")
        self._drift_origin = world.time  # [s] the drift grows from here
        self.seed, self.resets = int(seed), 0
        self.trial_seed = self.seed
        self._frozen = False  # True from a reset until the next trial needs physics
        self._queued: list | None = None  # [steps to wait, times, joints] of the trial
        self._kl = 0  # steps of the controller's clock (0 at the reset or the trial's start)
        self._commands: queue.Queue = queue.Queue()
        rates = rates or Rates()
        self.max_rtf = float(max_rtf)
        dt = world.dt
        self.every_sample = max(1, round(SENSOR_PERIOD / dt))
        self.every_joint = every(rates.joint_state, dt)
        self.every_clock = every(rates.clock, dt)
        self.top_period = 1.0 / rates.top_camera  # [s] at rest
        self.top_period_moving = 1.0 / rates.top_camera_moving if rates.top_camera_moving else 0.0
        self._was_moving = False
        self._next_top = world.time  # [s] world time of the next top frame
        self.every_wrist = every(rates.wrist_camera, dt)
        self.every_marker = every(rates.markers, dt)
        self.timing = dict.fromkeys(("physics", "messages", "top camera", "wrist camera",
                                     "markers"), 0.0)
        self.k = 0  # steps so far
        self.timer = time.perf_counter  # what `timing` [s] is measured with
        self._requests: queue.Queue = queue.Queue()
        self.follower = TrajectoryFollower(world.joint_positions)  # on the controller's clock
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
        # A diverged simulation (sim.fault): the learning server fails the running goal.
        self.fault_pub = pub("~fault", DiagnosticArray, 10)
        self._start_state = ""  # the state the last reset restored ("": the task's start)
        self.faults = 0
        # Reused messages: publish() serialises at once, so filling them again is safe.
        self._clock = Clock()
        self._wrench = WrenchStamped()
        self._wrench.header.frame_id = "ft_sensor"
        self._joints = JointState()
        self._joints.name = list(self.world.robot.arm.joint_names)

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
    def reset_world(self, state: str = "", trial_seed: int | None = None) -> str:
        """Restores the named world state (or the task's start state) with the clock kept, and
        holds the world still until the next trial (see the module's doc). trial_seed: the
        next trial's noise seed (None: seed + the number of resets so far)."""
        self._start_state = state
        if state:
            self.runner.restore(state)  # not world.restore_state: that rewinds the clock
            message = f"restored state {state!r}"
        else:
            self.runner.prepare(self.task)
            message = f"restored the start state of task {self.task!r}"
        self.trial_seed = self.seed + self.resets if trial_seed is None else int(trial_seed)
        self.resets += 1
        self.world.seed_noise(tare_noise_seed(self.trial_seed))
        q = self.world.joint_positions
        self.follower.hold(q)
        self.arm.reset(q)
        self._kl, self._frozen, self._queued = 0, True, None
        return f"{message}; next trial's noise seed {self.trial_seed}"

    def _reset(self) -> str:
        seed = int(rospy.get_param("~trial_seed", -1))
        return self.reset_world(str(rospy.get_param("~reset_state", "")),
                                seed if seed >= 0 else None)

    def _thaw(self) -> None:
        """Physics runs again (a service changes the world), the arm holding its joints."""
        self._frozen, self._queued = False, None

    def _grasp(self) -> str:
        self._thaw()
        result = self.world.grasp()
        if not result:
            raise RuntimeError(str(getattr(result, "message", "")
                                   or "grasp failed: no bundle between the fingers"))
        return str(getattr(result, "message", "") or "grasped")

    def _release(self) -> str:
        self._thaw()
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
            except SimulationFault as fault:  # a service's steps diverged (grasp, release)
                self.recover(fault)
                box.append((False, str(fault)))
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
            self._thaw()
            self.world.set_board_pose(request.x, request.y, request.yaw)
            return ""
        ok, message = self._run_in_loop(move)
        return SetBoardPoseResponse(success=ok, message=message)

    def _on_command(self, msg: JointTrajectory) -> None:
        try:
            names = self.world.robot.arm.joint_names
            times, joints = convert.joint_trajectory_to_arrays(msg, names)
            start = msg.header.stamp.to_sec() if not msg.header.stamp.is_zero() else 0.0
            self.command(max(start, self.world.time), times, joints)
        except ValueError as error:
            rospy.logerr("sim_node: command rejected: %s", error)

    def command(self, start: float, times: np.ndarray, joints: np.ndarray) -> None:
        """Queues a joint trajectory: times (K,) [s] after start [s of world time], joints
        (K, 7) [rad]; the stepping thread takes it before its next step."""
        self._commands.put((float(start), np.asarray(times, float), np.asarray(joints, float)))

    def _take_commands(self) -> None:
        """The controller's side of the commands received: refuse a far first point, start it
        on the physics step grid (the controller's clock)."""
        dt = self.world.dt
        while not self._commands.empty():
            start, times, joints = self._commands.get()
            q = self.world.joint_positions
            try:
                check_start(joints[0], q, self.world.robot.arm.joint_names, self.max_start_distance)
            except ValueError as error:
                rospy.logerr("sim_node: %s", error)
                continue
            wait = max(0, math.ceil((start - self.world.time) / dt - 1e-6))  # steps
            if self._frozen:
                if not np.array_equal(joints, np.broadcast_to(q, joints.shape)):
                    self._queued = [wait, times, joints]  # a hold of q changes nothing
                continue
            kl = self._kl
            self.follower.command((kl + wait) * dt, times, joints, now=kl * dt)

    def _start_trial(self, times: np.ndarray, joints: np.ndarray) -> None:
        """The world moves again: the trial's clock starts at 0 with its noise seed."""
        world = self.world
        self._frozen, self._queued, self._kl = False, None, 0
        world.seed_noise(self.trial_seed)
        q = world.joint_positions
        self.follower.hold(q)
        self.arm.reset(q)
        self.follower.command(0.0, times, joints)

    # --- stepping -------------------------------------------------------------------------
    @property
    def moving(self) -> bool:
        """True while a trajectory runs (and the arm settles after its end)."""
        return (not self._frozen
                and self._kl * self.world.dt < self.follower.end_time + TRACKING_SETTLE)

    def _markers(self, stamp: rospy.Time) -> MarkerArray:
        array = MarkerArray()
        for i, (name, cable) in enumerate(self.world.board.cables.items()):
            m = line_strip(self.world.cable_points(name), "cables", i, ColorRGBA(*cable.rgb, 1.0),
                           float(cable.diameter), "panda_link0")
            m.header.stamp = stamp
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

    def recover(self, fault: SimulationFault) -> None:
        """After a diverged physics step: logs it, restores the state the last reset restored
        (the running trial's start), holds the world, and tells the learning server on ~fault
        (a DiagnosticArray stamped at the restore: every joint state from then on is of the
        restored world), which fails the running goal naming the simulation."""
        self.faults += 1
        # MuJoCo's own reset set the clock to 0: the simulated time goes on from the fault's
        # step (the clock never goes back), then the start state is restored at that time.
        self.world.data.time = fault.time + self.world.dt
        restored = self.reset_world(self._start_state, None)
        text = f"{fault} in sim_node; {restored}"
        rospy.logerr("%s", text)
        report = DiagnosticArray()
        report.header.stamp = rospy.Time.from_sec(self.world.time)
        report.status = [DiagnosticStatus(level=DiagnosticStatus.ERROR, name="sim_node: physics",
                                          message=text, hardware_id="mujoco")]
        self.fault_pub.publish(report)

    def _advance(self) -> None:
        """One step of the world; while it is held still, only its clock advances."""
        try:
            self._advance_world()
        except SimulationFault as fault:
            self.recover(fault)

    def _advance_world(self) -> None:
        world = self.world
        if self._frozen and self._queued is not None:
            if self._queued[0] <= 0:
                self._start_trial(self._queued[1], self._queued[2])
            else:
                self._queued[0] -= 1
        if self._frozen:
            world.data.time += world.dt
            return
        self._kl += 1
        world.step(self.arm.update(self.follower.position(self._kl * world.dt), world.dt))

    def step_once(self) -> None:
        """One physics step and whatever is due after it."""
        world, timing = self.world, self.timing
        t0 = self.timer()
        self._take_commands()
        self._advance()
        t1 = self.timer()
        timing["physics"] += t1 - t0
        self.k += 1
        k = self.k
        if (k if self._frozen else self._kl) % self.every_sample:
            return
        stamp = rospy.Time.from_sec(world.time)
        w = self._wrench
        w.header.stamp = stamp
        f, tq = w.wrench.force, w.wrench.torque
        reading = world.wrench() + self.bias_drift * (world.time - self._drift_origin)
        f.x, f.y, f.z, tq.x, tq.y, tq.z = reading.tolist()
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
            self.top_pub.publish(convert.bgr_to_image(world.render_top(), "top_camera", stamp))
            t3 = self.timer()
            timing["top camera"] += t3 - t2
            t2 = t3
        if k % self.every_wrist == 0 and (self.wrist_pub.get_num_connections() > 0
                                          or self.wrist_info_pub.get_num_connections() > 0):
            info = world.camera_info("wrist")
            self.wrist_pub.publish(convert.bgr_to_image(world.render_wrist(), info["frame_id"],
                                                        stamp))
            self.wrist_info_pub.publish(convert.camera_info_msg(
                info["width"], info["height"], info["K"], info["frame_id"], stamp))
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

    def real_time_cap(self) -> float:
        """Simulated s per wall s the loop may reach now (0: no cap): max_real_time_factor,
        and at most FROZEN_RTF while the world is held still (its steps cost nothing, and a
        clock racing ahead would starve the other nodes' stream timeouts)."""
        if not self._frozen:
            return self.max_rtf
        return min(self.max_rtf, FROZEN_RTF) if self.max_rtf > 0.0 else FROZEN_RTF

    def spin(self) -> None:
        wall0, sim0, cap = time.monotonic(), self.world.time, self.real_time_cap()
        while not rospy.is_shutdown():
            if self.serve_requests() or self.real_time_cap() != cap:
                wall0, sim0, cap = time.monotonic(), self.world.time, self.real_time_cap()
            self.step_once()
            if cap > 0.0:
                ahead = (self.world.time - sim0) / cap - (time.monotonic() - wall0)
                if ahead > 0.0:
                    time.sleep(ahead)


def main() -> None:
    """Entry point of nodes/sim_node."""
    rospy.init_node("sim_node")
    p = rospy.get_param
    try:
        robot = load_robot_config(p("~robot", str(PACKAGE_ROOT / "config" / "robot.yaml")))
        world = World(load_board_config(p("~board", str(PACKAGE_ROOT / "config" / "board.yaml"))),
                      robot=robot, seed=int(p("~seed", 0)), noise=bool(p("~noise", True)))
        runner = Runner(world, robot, p("~tasks_dir", str(PACKAGE_ROOT / "config" / "tasks")),
                        task_order=[str(t) for t in p("~task_order", list(TASK_ORDER))])
        node = SimNode(world, runner, str(p("~task", "spc1")), Rates.from_parameters(),
                       float(p("~max_real_time_factor", 0.0)),
                       max_start_distance=float(p("~max_start_distance", MAX_START_DISTANCE)),
                       bias_drift=[float(v) for v in p("~bias_drift", [0.0] * 6)],
                       seed=int(p("~seed", 0)))
        seed = int(p("~trial_seed", -1))
        node.reset_world(str(p("~reset_state", "")), seed if seed >= 0 else None)
    except (KeyError, ValueError, RuntimeError, OSError) as error:
        rospy.logfatal("sim_node: cannot start: %s", error)
        raise SystemExit(1) from error
    node.connect(p("~command_topic", "/position_joint_trajectory_controller/command"))
    rospy.loginfo("sim_node: world dt %.4f s, task %s, max real-time factor %s",
                  world.dt, node.task, node.max_rtf or "unlimited")
    node.spin()
    rospy.loginfo("sim_node: %.1f s simulated; wall s %s", world.time,
                  ", ".join(f"{k} {v:.1f}" for k, v in node.timing.items()))
