"""Executing tool paths in the simulated world without ROS, with the learning server's code.

A trial is what the learning server does for an ExecutePath goal (harness_learning.execution:
`validate_path`, `plan_path`, the tare, `ForceRecorder` with its force-limit stop, the
resampling, `measured_waypoint_times`), done directly on a `World`: the arm follows the plan
through the controller's `TrajectoryFollower` and `ArmTracking`, the F/T sensor is read at its
sample rate. The runner and sim_node give the same trial from the same state.

Reproducible trials: a trial depends only on the world state it starts from and its
noise seed. The follower runs on the trial's own clock (0 at its start, k·dt after k steps),
so the world clock's reading never enters the arithmetic; a restored state holds everything
that moves (harness_learning.sim.state); `noise_seed` restarts the sensor noise stream.

`Runner` also prepares the named world states the sub-paths start from: the tasks form a
chain (``task_order``; the thesis' six by default: spc1, spc2, tpc1, tpc2, epc1, epc2, and a
generated harness's own, harness_learning.harness.generation) in which each task's
``initial_state`` is the
``<previous>_done`` state saved right after the previous task's path, with the bundle still
grasped. That path is the task's initial path, or the one given for it in ``done_paths`` (a
harness learning offline gives the earlier sub-paths' *learned* paths: each sub-path then starts
where the learned paths before it leave the world, as in harness.launch).
Frames: positions in ``panda_link0``; quaternions (x, y, z, w). Units: m, rad, s, N.

Over 400 lines: a trial (plan, tare, follow, record) and the chain of named states trials start
from share the world's state and its saved names; apart, each would reach into the other.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from harness_learning import core
from harness_learning.common.rotations import quaternion_from_axis_angle, quaternion_multiply
from harness_learning.execution.force_recording import ForceRecorder, tare_bias
from harness_learning.execution.planning import Plan, plan_path
from harness_learning.execution.trajectory_follower import TrajectoryFollower
from harness_learning.execution.validation import GoalError, PathRequest, validate_path
from harness_learning.execution.waypoint_timing import measured_waypoint_times
from harness_learning.robot.config import RobotConfig
from harness_learning.robot.description import panda_kinematics
from harness_learning.sim.fault import SimulationFault
from harness_learning.sim.tasks import check_task
from harness_learning.tasks import path as hl_path

PACKAGE_ROOT = Path(__file__).resolve().parents[3]
TASKS_DIR = PACKAGE_ROOT / "config" / "tasks"
TASK_ORDER = ("spc1", "spc2", "tpc1", "tpc2", "epc1", "epc2")
SENSOR_PERIOD = 0.001  # [s] the F/T sensor's sample period (1 kHz)
APPROACH_HEIGHT = 0.06  # [m] height above a grasp point from which the fingers descend
FREE_SPEED = 0.15  # [m/s] TCP speed of the motions between sub-paths
START_TOLERANCE = 0.003  # [m] TCP within this of a task's start counts as being there
GRASP_ALIGN_ANGLE = math.radians(15.0)  # [rad] bundles further off the channel are grasped turned
TRACKING_BANDWIDTH = 60.0  # [rad/s] of the arm's joint tracking (ArmTracking)
TRACKING_SETTLE = 0.1  # [s] the arm needs after the command's end to reach it (< 1 mrad)
PLAN_CACHE = 64  # plans kept for repeated goals


def tare_noise_seed(noise_seed: int) -> list[int]:
    """The seed of the noise of the tare readings taken before a trial of noise_seed (apart
    from the motion's stream, which starts from noise_seed itself)."""
    return [int(noise_seed), 0]


@dataclass(frozen=True)
class RunResult:
    """One execution: success, why not, contact forces and timing.

    forces (n_r,) [N] resampled contact force (empty on failure); raw_forces (N_s,) [N] one per
    sensor sample; duration [s] simulated time of the motion; waypoint_times (M,) [s] from the
    motion's start at which the arm passed each point of the path, start included (0), measured
    on the tracked joints; bias (6,) [N, N·m] the tare subtracted from every wrench.
    """

    success: bool
    message: str
    forces: np.ndarray
    raw_forces: np.ndarray
    duration: float
    waypoint_times: np.ndarray
    bias: np.ndarray


def _failed(message: str) -> RunResult:
    return RunResult(False, message, np.zeros(0), np.zeros(0), 0.0, np.zeros(0), np.zeros(6))


class ArmTracking:
    """The arm's tracking of its joint command: a critically damped second-order lag per joint.

    The real Panda under its joint trajectory controller does not jump in velocity at the
    corners of a piecewise-linear command; following it exactly would shake the fingers'
    mass (0.35 kg) with accelerations of ~50 m/s² that the wrist sensor would read as force
    spikes. bandwidth [rad/s] (natural frequency ω): a ramp is followed with a lag of 2/ω s.
    `update(q_command, dt)` advances the filter by dt [s] and returns the joints (7,) [rad].
    """

    def __init__(self, q: np.ndarray, bandwidth: float = TRACKING_BANDWIDTH) -> None:
        if not bandwidth > 0.0:
            raise ValueError(f"tracking bandwidth must be > 0 rad/s, got {bandwidth!r}")
        self.bandwidth = float(bandwidth)
        self.reset(q)

    def reset(self, q: np.ndarray) -> None:
        self.q = np.asarray(q, dtype=float).reshape(7).copy()
        self.qd = np.zeros(7)

    def update(self, q_command: np.ndarray, dt: float) -> np.ndarray:
        w = self.bandwidth
        qdd = w * w * (np.asarray(q_command, dtype=float) - self.q) - 2.0 * w * self.qd
        self.qd = self.qd + dt * qdd  # semi-implicit Euler: stable for w·dt < 1
        self.q = self.q + dt * self.qd
        return self.q.copy()


def task_file(name_or_path: str | Path, tasks_dir: str | Path | None = None) -> Path:
    """The file of task `name_or_path`: config/tasks/<name>.yaml, or the given .yaml path."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml"):
        return candidate
    return Path(tasks_dir or TASKS_DIR) / f"{name_or_path}.yaml"


def task_positions(task: Any) -> np.ndarray:
    """(n_points, 3) [m] every point of the task's initial path, start to end."""
    return np.asarray(task.initial_path.positions, dtype=float)


class Runner:
    """Executes paths and tasks in `world` (a `harness_learning.sim.World`)."""

    def __init__(self, world: Any, robot: RobotConfig | None = None,
                 tasks_dir: str | Path | None = None,
                 done_paths: Mapping[str, np.ndarray] | None = None,
                 task_order: Sequence[str] = TASK_ORDER) -> None:
        """robot: the robot config (default: the world's, read once with it). done_paths:
        {task: positions (M, 3) [m] in panda_link0, the first the task's start}, the path
        whose execution from the task's start state is its ``<task>_done`` state (default, and
        for every task not named: the task's initial path); see :meth:`set_done_paths`.
        task_order: the tasks of tasks_dir in harness order (the chain of their
        initial_state)."""
        self.world = world
        self.task_order = tuple(task_order)
        robot = robot or world.robot
        self.config = robot.server
        self.kinematics = panda_kinematics(robot)
        self.tasks_dir = Path(tasks_dir or TASKS_DIR)
        self._states: set[str] = set()
        self._tasks: dict[str, Any] = {}
        self._plans: dict[tuple, Plan] = {}  # the latest PLAN_CACHE plans, oldest first
        self._done_paths: dict[str, np.ndarray] = {}
        self.set_done_paths(done_paths or {})

    # --- single motions -------------------------------------------------------------------
    def plan(self, positions: np.ndarray, orientation: Sequence[float], speed: float) -> Plan:
        """The server's plan of a goal (positions (M, 3) [m] in panda_link0, orientation x, y,
        z, w, speed [m/s]) from the world's current joints; GoalError naming the input.

        A goal planned before from the same joints gets the same plan again (kept for the
        PLAN_CACHE latest goals): a repeated trial cannot differ by its plan, and the
        learners' re-executed paths are not planned again."""
        config = self.config
        q = self.world.joint_positions
        request = validate_path(PathRequest(config.base_frame, np.asarray(positions, float),
                                            np.asarray(orientation, float), float(speed)),
                                config)
        key = (q.tobytes(), request.positions.tobytes(), request.orientation.tobytes(),
               request.speed)
        if key not in self._plans:
            if len(self._plans) >= PLAN_CACHE:
                self._plans.pop(next(iter(self._plans)))
            self._plans[key] = plan_path(self.kinematics, q, request, config.cartesian_step,
                                         config.max_duration)
        return self._plans[key]

    def execute(self, positions: np.ndarray, orientation: Sequence[float], speed: float,
                record: bool = True, settle: float = 0.0, force_limit: float | None = -1.0,
                noise_seed: int | None = None) -> RunResult:
        """One ExecutePath goal: the TCP through positions (M >= 2, 3) [m] in panda_link0 at
        speed [m/s], planned from the world's current joints (a learned path's first point is
        where the TCP is; the orientation turns along the first segment).

        As the learning server: the goal validated and planned, the sensor tared at rest (when
        robot.yaml's server.tare is on), the contact force recorded and, above force_limit [N]
        (-1: the server's; None: no stop), the arm stopped where it is and the trial failed.
        settle [s]: extra time holding the last point, not recorded. noise_seed: restart the
        sensor noise for this trial (None: the stream goes on). A diverging simulation
        (sim.fault.SimulationFault) fails the trial with the fault's message.
        """
        config, world = self.config, self.world
        limit = config.force_limit if force_limit == -1.0 else force_limit
        try:
            plan = self.plan(positions, orientation, speed)
            bias = self._tare(noise_seed) if record and config.tare else np.zeros(6)
        except GoalError as error:
            return _failed(str(error))
        if noise_seed is not None:
            world.seed_noise(noise_seed)
        recorder = ForceRecorder(config.d_sc, math.inf if limit is None else limit, core, bias)
        follower = TrajectoryFollower(world.joint_positions)
        follower.command(0.0, plan.times, plan.joints)  # the trial's clock: 0 at its start
        arm = ArmTracking(world.joint_positions)
        duration = plan.duration + TRACKING_SETTLE
        steps_per_sample = max(1, round(SENSOR_PERIOD / world.dt))
        n_steps = math.ceil(duration / world.dt - 1e-9)
        times, joints = np.zeros(n_steps + 1), np.empty((n_steps + 1, 7))
        joints[0] = world.joint_positions
        message, k = "", 0
        try:
            for k in range(1, n_steps + 1):
                joints[k] = arm.update(follower.position(k * world.dt), world.dt)
                world.step(joints[k])
                times[k] = k * world.dt
                if record and k % steps_per_sample == 0:
                    failure = recorder.add(world.wrench(), stamp=times[k])
                    if failure:
                        message = f"{failure} at t = {times[k]:.3f} s"
                        break
            if settle > 0.0 and not message:
                world.step(plan.joints[-1], n=max(1, round(settle / world.dt)))
        except SimulationFault as fault:
            # A failed trial, not a crash of the learning run; the world stays faulted (every
            # step raises) until the next trial restores its start state.
            return RunResult(False, str(fault), np.zeros(0), recorder.forces, times[k],
                             np.zeros(0), bias)
        raw_forces = recorder.forces
        passed = measured_waypoint_times(times[:k + 1], joints[:k + 1],
                                         plan.joints[plan.waypoint_indices])
        if message:
            return RunResult(False, message, np.zeros(0), raw_forces, times[k], passed, bias)
        # The server's window: from leaving the start to arriving at the last waypoint.
        forces = (recorder.resampled(config.n_r, float(passed[0]), float(passed[-1]))
                  if record else np.zeros(0))
        return RunResult(True, "", forces, raw_forces, times[k], passed, bias)

    def _tare(self, noise_seed: int | None) -> np.ndarray:
        """(6,) the server's tare: the mean wrench over its window with the arm at rest at the
        start. The world is not stepped meanwhile (the readings are of the state as it is), so
        that the trial starts from exactly the state restored."""
        if noise_seed is not None:
            self.world.seed_noise(tare_noise_seed(noise_seed))
        n = max(1, round(self.config.tare_window / SENSOR_PERIOD))
        return tare_bias(np.array([self.world.wrench() for _ in range(n)]))

    def move_free(self, positions: np.ndarray, orientation: Sequence[float],
                  speed: float = FREE_SPEED) -> None:
        """Moves the TCP from where it is through positions (M, 3) [m] without recording;
        raises RuntimeError on failure. The orientation turns along the first segment."""
        points = np.asarray(positions, float).reshape(-1, 3)
        if len(points) == 1:  # a goal has >= 2 points: the first one half-way there
            points = np.vstack([0.5 * (self.tcp_position() + points[0]), points])
        result = self.execute(points, orientation, speed, record=False)
        if not result.success:
            raise RuntimeError(f"free motion failed: {result.message}")

    def tcp_position(self) -> np.ndarray:
        """(3,) [m] the TCP in panda_link0 at the world's current joints."""
        return np.asarray(self.kinematics.forward(self.world.joint_positions))[:3, 3].copy()

    # --- tasks and their named states -----------------------------------------------------
    def task(self, name: str) -> Any:
        """The task `name` (config/tasks/<name>.yaml, read once)."""
        if name not in self._tasks:
            task = hl_path.load_task(task_file(name, self.tasks_dir))
            check_task(task, self.world.board, self.task)  # on its cable / at sub-path 1's end
            self._tasks[name] = task
        return self._tasks[name]

    def cable_path(self, *names: str) -> Any:
        """The cable's whole path: `path.concatenate` of the initial paths of its sub-path
        tasks `names` in route order (executed as one goal from the first one's start)."""
        return hl_path.concatenate([self.task(name).initial_path for name in names])

    def prepare(self, name: str) -> None:
        """Puts the world into task `name`'s start state: its initial_state (the earlier
        sub-paths' bundles routed), the fingers at its start holding its cable.

        The states are built once per world (running the earlier tasks' :meth:`done_path`:
        their initial paths unless done_paths names them) and saved as ``<task>_start`` /
        ``<task>_done``; every call ends with the start state restored (a restored state's
        sensor readings are of its positions).

        A sub-path 2 starts in its sub-path 1's ``_done`` state (fingers closed); any other
        task whose fingers are not at its start holding its cable (a new cable's sub-path 1)
        gets :meth:`approach_and_grasp` (let go, lift, above the start, down, close).
        harness.launch's supervisor (HarnessSupervisor.start_state / grasp_at_start) does the
        same with the robot's motions: release, MoveTo above the start (with its lift), a
        straight move down at its move speed, the grasp service; where that grasp misses a
        bundle moved by the cables routed before, it closes the fingers where the bundle lies
        (within 10 mm) and carries it to the start. The runner instead moves at FREE_SPEED and
        turns the fingers to a bundle lying more than GRASP_ALIGN_ANGLE off the clip's channel
        (:meth:`_grasp_orientation`); a grasp of another cable fails.
        """
        start_state = f"{name}_start"
        if start_state in self._states:
            self.restore(start_state)
            return
        task = self.task(name)
        if task.initial_state is None:
            self.restore("initial")
        else:
            self._ensure_state(task.initial_state)
            self.restore(task.initial_state)
        start = np.asarray(task.start, dtype=float)
        if not (self.world.grasped == task.cable
                and np.linalg.norm(self.tcp_position() - start) < START_TOLERANCE):
            self.approach_and_grasp(task)
        self.world.save_state(start_state)
        self._states.add(start_state)
        self.restore(start_state)  # the first trial starts as every later one: restored

    def restore(self, state: str, noise_seed: int | None = None) -> None:
        """Restores the named world state: everything that affects the next trial (cables,
        clip lips, fingers, grasp, contacts, the solver's warm start). The clock keeps running
        forward (sim_node's /clock never goes back); trials do not read it. noise_seed:
        restart the sensor noise stream (None: it goes on)."""
        now = self.world.time
        self.world.restore_state(state)
        self.world.data.time = now
        if noise_seed is not None:
            self.world.seed_noise(noise_seed)

    def run_task(self, name: str, positions: np.ndarray | None = None, settle: float = 0.2,
                 force_limit: float | None = -1.0, noise_seed: int | None = None) -> RunResult:
        """One trial of task `name`: prepares its start state and executes its initial path
        (or positions (M, 3) [m], the first the task's start) with noise_seed.

        After a successful run of the task's :meth:`done_path` (its initial path, positions
        None, unless done_paths names another) the world is saved as ``<name>_done`` (still
        grasped).
        """
        task = self.task(name)
        self.prepare(name)
        points = task_positions(task) if positions is None else np.asarray(positions, float)
        result = self.execute(points, task.orientation, task.speed, settle=settle,
                              force_limit=force_limit, noise_seed=noise_seed)
        done = positions is None if name not in self._done_paths else np.array_equal(
            points, self._done_paths[name])
        if result.success and done:
            self.world.save_state(f"{name}_done")
            self._states.add(f"{name}_done")
        return result

    def done_path(self, name: str) -> np.ndarray:
        """(M, 3) [m] the path whose run from task `name`'s start is its ``<name>_done``
        state: the one done_paths gives, else the task's initial path."""
        if name in self._done_paths:
            return self._done_paths[name]
        return task_positions(self.task(name))

    def set_done_paths(self, done_paths: Mapping[str, np.ndarray]) -> None:
        """Replace the done paths (see ``__init__``; tasks not named: initial paths). The
        named states that may depend on a changed one are dropped and built again when
        needed: only the states of the tasks before the first changed one in the task order and
        that task's ``_start`` stay (a task prepared by its file's path is dropped too).
        ValueError naming the task for an unknown task or positions not (M >= 2, 3) finite
        [m]."""
        new: dict[str, np.ndarray] = {}
        order = self.task_order
        for name, positions in done_paths.items():
            if name not in order:
                raise ValueError(f"done_paths: task {name!r} is not one of {order}")
            points = np.array(positions, dtype=float)
            if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2 \
                    or not np.all(np.isfinite(points)):
                raise ValueError(f"done_paths[{name!r}]: expected finite positions (M >= 2, 3) "
                                 f"[m], got shape {points.shape}")
            points.setflags(write=False)
            new[name] = points
        changed = [k for k, name in enumerate(order)
                   if not np.array_equal(new.get(name, np.zeros(0)),
                                         self._done_paths.get(name, np.zeros(0)))]
        self._done_paths = new
        if changed:
            first = changed[0]
            self._states &= {f"{order[first]}_start"} | {
                f"{name}_{kind}" for name in order[:first] for kind in ("start", "done")}

    def _ensure_state(self, state: str) -> None:
        if state in self._states:
            return
        for name in self.task_order:
            if f"{name}_done" == state:
                which = "given" if name in self._done_paths else "initial"
                result = self.run_task(name, positions=self._done_paths.get(name))
                if not result.success:
                    raise RuntimeError(f"preparing state {state!r}: task {name}'s {which} "
                                       f"path failed: {result.message}")
                return
        raise ValueError(f"initial_state {state!r} is not '<task>_done' of a task in "
                         f"{self.task_order}")

    def _grasp_orientation(self, task: Any) -> np.ndarray:
        """(4,) x, y, z, w: the task's orientation turned about the vertical so that the
        fingers take the bundle along its local direction at the start, when that lies more
        than GRASP_ALIGN_ANGLE off the clip's channel. The path then turns
        them back to the task's orientation, which aligns the held stretch with the channel
        of the task's clip (the grasp is rigid: the stretch turns with the fingers)."""
        points = np.asarray(self.world.cable_points(task.cable), dtype=float)
        start = np.asarray(task.start, dtype=float)
        i = int(np.argmin(np.linalg.norm(points - start, axis=1)))
        a, b = points[max(i - 1, 0)], points[min(i + 1, len(points) - 1)]
        delta = math.atan2(b[1] - a[1], b[0] - a[0]) - self.world.board.clips[task.clip].yaw
        delta = (delta + math.pi / 2) % math.pi - math.pi / 2  # an axis: modulo half a turn
        if abs(delta) < GRASP_ALIGN_ANGLE:
            return np.asarray(task.orientation, dtype=float)
        turn = quaternion_from_axis_angle((0.0, 0.0, 1.0), delta)
        return quaternion_multiply(turn, np.asarray(task.orientation, dtype=float))

    def approach_and_grasp(self, task: Any) -> None:
        """Releases what is held, lifts, moves above the task's start, descends and grasps
        (turned to the bundle, see :meth:`_grasp_orientation`); RuntimeError when the fingers
        hold another cable or none."""
        world = self.world
        start = np.asarray(task.start, dtype=float)
        above = start + np.array([0.0, 0.0, APPROACH_HEIGHT])
        if world.grasped is not None:
            world.release()
        lift = self.tcp_position() + np.array([0.0, 0.0, APPROACH_HEIGHT])
        lift[2] = max(lift[2], above[2])
        turned = self._grasp_orientation(task)
        if np.allclose(turned, task.orientation):
            self.move_free(np.array([lift, above, start]), task.orientation)
        else:
            self.move_free(np.array([lift, above]), task.orientation)
            self.move_free(np.array([start]), turned)
        world.grasp()
        if world.grasped != task.cable:
            raise RuntimeError(f"task {task.name}: the fingers at start {start.tolist()} m "
                               f"grasped {world.grasped!r}, not cable {task.cable!r}")
        world.step(world.joint_positions, n=max(1, round(0.1 / world.dt)))
