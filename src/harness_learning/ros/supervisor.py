"""supervisor: learns one sub-path with an ask/tell learner (thesis Algorithm 3, DESIGN.md
"The learning loop").

For each candidate path: ExecutePath → on success release the bundle, move to the picture pose
(use_move_to: MoveTo the named pose "picture" with a lift, collision-free; else ExecutePath:
lift, then the task's picture position), GetMask, insertion check on the task's
clip region → the force score or −10⁶ → restore (simulation: the sim's reset service; robot:
back down to the end, grasp, the task's path reversed; use_move_to: the approach to a point
is a MoveTo to a pose `lift` above it, then ExecutePath down) → tell the learner. With
realign, the board shift since calibration is fetched from /alignment_node/realign before
learning starts or resumes, and every path sent to ExecutePath is carried along with the board
(realign_path) while the learner keeps working in the calibration frame. Every finished
trial is appended (fsync'ed) to RUN_DIR/trials.jsonl before the next starts, the checkpoint
is replaced after each tell, the best path is written as YAML, /harness/paths (latched
MarkerArray) is updated after each trial, and at the end the report figures are written.

Parameters (private; lengths [m], speeds [m/s], times [s]): see :class:`SupervisorParams`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields, replace
from pathlib import Path

import actionlib
import numpy as np
import rospy
from geometry_msgs.msg import PoseStamped
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from harness_learning import msg as hl_msg
from harness_learning import path as hl_path
from harness_learning import scoring, vision
from harness_learning.learners import from_state, load_learner_config, make_learner
from harness_learning.learners.base import Learner, TrialResult
from harness_learning.memory import RunMemory
from harness_learning.msg import ExecutePathAction, ExecutePathGoal, MoveToAction, MoveToGoal
from harness_learning.realignment import AlignmentRecord, realign_path, shift_parameters
from harness_learning.ros.path_markers import paths_marker_array
from harness_learning.trial_log import (
    TrialClock,
    best_score,
    initial_score,
    progress_line,
    trial_line,
)
from harness_learning.srv import GetMask


def mask_to_array(image) -> np.ndarray:
    """sensor_msgs/Image mono8 → H×W uint8 array (row padding of `step` dropped)."""
    if image.encoding not in ("mono8", "8UC1"):
        raise ValueError(f"mask encoding must be mono8, got {image.encoding!r}")
    rows = np.frombuffer(image.data, dtype=np.uint8).reshape(image.height, image.step)
    return rows[:, : image.width].copy()


@dataclass(frozen=True)
class SupervisorParams:
    """The node's private parameters, validated at start.

    task_file: config/tasks/<task>.yaml; run_dir: the run directory; learner_config:
    config/learner.yaml; camera_config: config/camera.yaml (clip regions);
    budget: trial budget (0: the learner config's); seed, population, elite: learner overrides
    for a fresh run (-1 / 0: the config's); resume: continue the run in run_dir;
    sim: restore by reset_service (else by the robot restore path and grasp_service);
    lift [m]: rise above the end before the picture move; move_speed [m/s] of the picture and
    restore moves; action_timeout [s] (ROS time) of one ExecutePath; connect_timeout [s] for
    the servers; restore_settle [s] (ROS time) of waiting after a simulation reset;
    mask_attempts: GetMask calls before giving up (a slow camera or simulation);
    retry_on: ExecutePath failure messages that are no fault of the path (sensor, joint-state
    streams), after which the same path is run again, at most max_retries times;
    report: write the figures at the end; linger: keep the node (and its latched
    markers) up after learning stopped, until shutdown;
    use_move_to: transit moves (picture pose, robot approach) through the MoveTo action
    move_to_action (else ExecutePath); picture_pose: the named MoveTo pose of the picture,
    reached after a lift of picture_lift [m]; realign: apply the board shift from
    realign_service (its calibration record alignment_record must exist).
    """

    task_file: str
    run_dir: str
    learner_config: str
    camera_config: str
    budget: int = 0
    seed: int = -1
    population: int = 0
    elite: int = 0
    resume: bool = False
    sim: bool = True
    execute_action: str = "/learning_server/execute_path"
    get_mask_service: str = "/camera_node/get_mask"
    reset_service: str = "/sim_node/reset"
    grasp_service: str = "/sim_node/grasp"
    release_service: str = "/sim_node/release"
    lift: float = 0.05
    move_speed: float = 0.2
    action_timeout: float = 300.0
    connect_timeout: float = 60.0
    restore_settle: float = 0.2
    mask_attempts: int = 3
    max_retries: int = 2
    retry_on: tuple[str, ...] = ("sensor timeout", "joint states stale", "no /joint_states")
    report: bool = True
    linger: bool = False
    use_move_to: bool = True
    move_to_action: str = "/learning_server/move_to"
    picture_pose: str = "picture"
    picture_lift: float = 0.06
    realign: bool = False
    realign_service: str = "/alignment_node/realign"
    alignment_record: str = ""

    def __post_init__(self) -> None:
        for name in ("task_file", "run_dir", "learner_config", "camera_config"):
            if not getattr(self, name):
                raise ValueError(f"supervisor parameter ~{name} must be set, got empty")
        for name, low in (("budget", 0), ("seed", -1), ("population", 0), ("elite", 0),
                          ("mask_attempts", 1), ("max_retries", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"supervisor parameter ~{name} must be an integer >= {low}, "
                                 f"got {v!r}")
        if self.realign and not self.alignment_record:
            raise ValueError("supervisor parameter ~alignment_record must be set when ~realign")
        for name, low, high in (("lift", 0.0, 0.3), ("picture_lift", 0.0, 0.3),
                                ("move_speed", 1e-3, 0.25),
                                ("action_timeout", 1.0, 3600.0),
                                ("connect_timeout", 1.0, 3600.0),
                                ("restore_settle", 0.0, 10.0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not low <= v <= high:
                raise ValueError(f"supervisor parameter ~{name} must be in [{low}, {high}], "
                                 f"got {v!r}")

    @classmethod
    def from_params(cls) -> SupervisorParams:
        values = {}
        for f in fields(cls):
            key = f"~{f.name}"
            if rospy.has_param(key):
                value = rospy.get_param(key)
                values[f.name] = tuple(value) if isinstance(value, list) else value
        return cls(**values)


class Supervisor:
    """Runs the learning loop of one task; see the module docstring."""

    def __init__(self, params: SupervisorParams) -> None:
        self.params = params
        self.task = hl_path.load_task(params.task_file)
        self.initial_path = self.task.initial_path
        camera = vision.load_camera_config(params.camera_config)
        self.roi = camera.roi(self.task.clip)
        self._opening_kernel = camera.opening_kernel
        self._min_blob_area = camera.min_blob_area
        self.memory = RunMemory(params.run_dir)
        self.learner = self._make_learner()
        self.budget = params.budget or self.learner.config.budget
        self.score_kind = self.learner.config.score_kind
        self.records = [r.result for r in self.memory.read_trials()]
        self._markers = rospy.Publisher("/harness/paths", MarkerArray, queue_size=1, latch=True)
        self._execute = actionlib.SimpleActionClient(params.execute_action, ExecutePathAction)
        self._get_mask = rospy.ServiceProxy(params.get_mask_service, GetMask)
        self._release = rospy.ServiceProxy(params.release_service, Trigger)
        self._grasp = rospy.ServiceProxy(params.grasp_service, Trigger)
        self._reset = rospy.ServiceProxy(params.reset_service, Trigger)
        self._move_to = actionlib.SimpleActionClient(params.move_to_action, MoveToAction)
        self._realign = rospy.ServiceProxy(params.realign_service, Trigger)
        self.shift: np.ndarray | None = None  # board shift since calibration (4×4), realign

    # --- start ---------------------------------------------------------------------------

    def _make_learner(self) -> Learner:
        p = self.params
        overrides = {"budget": p.budget or None, "seed": None if p.seed < 0 else p.seed,
                     "population": p.population or None, "elite": p.elite or None}
        config = load_learner_config(p.learner_config, **overrides)
        if p.resume and self.memory.has_progress():
            saved = self.memory.task()
            if saved.to_dict() != self.task.to_dict():
                raise ValueError(f"run directory {p.run_dir} learns {saved.name!r} from "
                                 f"{self.memory.task_file}, which differs from {p.task_file}")
            learner = self.memory.resume(lambda: make_learner(self.initial_path, config),
                                         from_state)
            rospy.loginfo("resuming %s: %d trials done, generation %d", p.run_dir,
                          learner.trials, learner.generation)
            return learner
        self.memory.start(self.task)
        rospy.loginfo("new run in %s (learner %s, population %d, seed %d)", p.run_dir,
                      config.kind, config.population, config.seed)
        return make_learner(self.initial_path, config)

    def connect(self) -> None:
        """Wait for the action server and the services (connect_timeout, ROS time)."""
        timeout = self.params.connect_timeout
        if not self._execute.wait_for_server(rospy.Duration(timeout)):
            raise RuntimeError(f"ExecutePath server {self.params.execute_action} not available "
                               f"after {timeout} s")
        if self.params.use_move_to and not self._move_to.wait_for_server(
                rospy.Duration(timeout)):
            raise RuntimeError(f"MoveTo server {self.params.move_to_action} not available "
                               f"after {timeout} s")
        proxies = [self._get_mask, self._release, self._grasp]
        if self.params.sim:
            proxies.append(self._reset)
        if self.params.realign:
            proxies.append(self._realign)
        for proxy in proxies:
            try:
                proxy.wait_for_service(timeout)
            except rospy.ROSException as error:
                raise RuntimeError(f"service {proxy.resolved_name} not available after "
                                   f"{timeout} s") from error

    def realign_board(self) -> None:
        """Fetch the board shift since calibration from the alignment node (realign)."""
        record = Path(self.params.alignment_record)
        if not record.exists():
            raise RuntimeError(f"realign: no calibration record {record}; call "
                               "/alignment_node/calibrate with the board in its calibration "
                               "place first")
        if self.params.sim:
            # The marker-view move is made without the bundle (as the calibration was): the
            # world's start state, released; take_static's reset grasps it again.
            for proxy in (self._reset, self._release):
                ok, message = self._trigger(proxy)
                if not ok:
                    raise RuntimeError(f"realign: {message}")
        ok, message = self._trigger(self._realign)
        if not ok:
            raise RuntimeError(f"realign failed: {message}")
        self.shift = AlignmentRecord.load(record).shift
        s = shift_parameters(self.shift)
        rospy.loginfo("realigned task %s by dx=%+.1f mm dy=%+.1f mm yaw=%+.2f°", self.task.name,
                      s["x"] * 1e3, s["y"] * 1e3, s["yaw_deg"])

    # --- motions and services ------------------------------------------------------------

    def _move(self, positions: np.ndarray, speed: float, name: str, then=()):
        """ExecutePath through `positions` (M, 3) [m, calibration frame: realigned], then the
        off-board points `then` (not realigned); returns the result (None: timeout)."""
        board = tuple(hl_path.Waypoint(tuple(p)) for p in np.asarray(positions, dtype=float))
        extra = tuple(hl_path.Waypoint(tuple(float(v) for v in p)) for p in then)
        request = hl_path.Path(board + extra, name=name, frame=self.task.frame,
                               orientation=self.task.orientation, speed=speed)
        if self.shift is not None:
            moved = realign_path(request, self.shift)
            request = replace(moved, waypoints=moved.waypoints[:len(board)] + extra)
        return self._execute_path(request, aligned=True)

    def _execute_path(self, path: hl_path.Path, aligned: bool = False):
        """ExecutePath of `path` (calibration frame, realigned unless `aligned`)."""
        if self.shift is not None and not aligned:
            path = realign_path(path, self.shift)
        goal = ExecutePathGoal(path=hl_path.to_msg(path, hl_msg))
        self._execute.send_goal(goal)
        if not self._execute.wait_for_result(rospy.Duration(self.params.action_timeout)):
            self._execute.cancel_goal()
            return None
        return self._execute.get_result()

    def _transit(self, goal: MoveToGoal) -> tuple[bool, str]:
        """MoveTo `goal` (action_timeout): (success, message)."""
        self._move_to.send_goal(goal)
        if not self._move_to.wait_for_result(rospy.Duration(self.params.action_timeout)):
            self._move_to.cancel_goal()
            return False, "move_to: timeout"
        result = self._move_to.get_result()
        if result is None or not result.success:
            return False, f"move_to: {'no result' if result is None else result.message}"
        return True, ""

    def _to_picture(self, board_point: np.ndarray, name: str) -> tuple[bool, str]:
        """From `board_point` (where the bundle was released) to the picture pose."""
        if self.params.use_move_to:
            return self._transit(MoveToGoal(named=self.params.picture_pose,
                                            lift=self.params.picture_lift))
        lifted = board_point + np.array([0.0, 0.0, self.params.lift])
        result = self._move(np.array([lifted]), self.params.move_speed, name,
                            then=[self.task.picture_position])
        if result is None or not result.success:
            return False, "timeout" if result is None else result.message
        return True, ""

    def _approach(self, point: np.ndarray, name: str) -> tuple[bool, str]:
        """Robot: to `point` [m, calibration frame] from above: MoveTo (use_move_to) or
        ExecutePath to a pose `lift` above it, then ExecutePath down to it."""
        above = point + np.array([0.0, 0.0, self.params.lift])
        if self.params.use_move_to:
            target = hl_path.Path((hl_path.Waypoint(tuple(above)),), name=name,
                                  frame=self.task.frame, orientation=self.task.orientation)
            if self.shift is not None:
                target = realign_path(target, self.shift)
            pose = PoseStamped()
            pose.header.frame_id = target.frame
            (pose.pose.position.x, pose.pose.position.y,
             pose.pose.position.z) = target.waypoints[0].position
            (pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z,
             pose.pose.orientation.w) = target.orientation
            ok, message = self._transit(MoveToGoal(pose=pose))
            if not ok:
                return False, message
        result = self._move(np.array([above, point]), self.params.move_speed, name)
        if result is None or not result.success:
            return False, "timeout" if result is None else result.message
        return True, ""

    def _trigger(self, proxy: rospy.ServiceProxy) -> tuple[bool, str]:
        try:
            response = proxy()
        except rospy.ServiceException as error:
            return False, f"{proxy.resolved_name}: {error}"
        return bool(response.success), f"{proxy.resolved_name}: {response.message}"

    def _mask(self, new_static: bool):
        """GetMask, tried up to mask_attempts times: (response, "") or (None, why)."""
        message = ""
        for attempt in range(1, self.params.mask_attempts + 1):
            try:
                response = self._get_mask(new_static=new_static)
            except rospy.ServiceException as error:
                response, message = None, f"get_mask failed: {error}"
            else:
                if response.success:
                    return response, ""
                message = f"get_mask failed: {response.message}"
            rospy.logwarn("%s (attempt %d of %d)", message, attempt, self.params.mask_attempts)
        return None, message

    def _picture(self) -> tuple[bool, str]:
        """Move to the picture position and check the insertion: (inserted, message)."""
        end = np.asarray(self.initial_path.waypoints[-1].position)
        ok, message = self._to_picture(end, f"{self.task.name}_picture")
        if not ok:
            return False, f"picture move failed: {message}"
        response, message = self._mask(new_static=False)
        if response is None:
            return False, message
        check = vision.insertion_detected(mask_to_array(response.mask), self.roi,
                                          self._opening_kernel, self._min_blob_area)
        what = f"{check.n_components} components {list(check.areas)} px in {self.task.clip}"
        return check.inserted, ("" if check.inserted else f"not inserted: {what}")

    def restore(self, released_at: np.ndarray | None) -> None:
        """Bring the arm back to the start with the bundle grasped. `released_at`: where the
        fingers let the bundle go [m] (None: still grasped). Simulation: the reset service.
        Robot: down to `released_at`, grasp, then the task's path reversed back to the start
        (or, still grasped, straight back above the start and down to it)."""
        if self.params.sim:
            ok, message = self._trigger(self._reset)
            if not ok:
                raise RuntimeError(f"restore failed: {message}")
            # Let the world settle and fresh /joint_states reach the learning server, which
            # plans the next path from the latest joint state it received.
            rospy.sleep(self.params.restore_settle)
            return
        start = np.asarray(self.initial_path.waypoints[0].position)
        if released_at is None:
            ok, message = self._approach(start, f"{self.task.name}_restore")
            if not ok:
                raise RuntimeError(f"restore failed: no approach to {start.tolist()} m: "
                                   f"{message}")
            return
        ok, message = self._approach(released_at, "approach")
        if not ok:
            raise RuntimeError(f"restore failed: no approach to {released_at.tolist()} m: "
                               f"{message}")
        ok, message = self._trigger(self._grasp)
        if not ok:
            raise RuntimeError(f"restore failed: {message}")
        if np.allclose(released_at, start):
            return
        result = self._move(self.initial_path.positions[::-1], self.task.speed,
                            f"{self.task.name}_restore")
        if result is None or not result.success:
            raise RuntimeError(f"restore path failed: "
                               f"{'timeout' if result is None else result.message}")

    def take_static(self) -> None:
        """The camera's static frame: the bundle at its start, the arm at the picture position."""
        self.restore(None)
        start = np.asarray(self.initial_path.waypoints[0].position)
        ok, message = self._trigger(self._release)
        if not ok:
            raise RuntimeError(f"release for the static frame failed: {message}")
        ok, message = self._to_picture(start, "static_picture")
        if not ok:
            raise RuntimeError(f"could not reach the picture pose for the static frame: "
                               f"{message}")
        response, message = self._mask(new_static=True)
        if response is None:
            raise RuntimeError(f"static frame failed: {message}")
        self.restore(start)

    # --- one trial -----------------------------------------------------------------------

    def trial(self, path: hl_path.Path, clock: TrialClock) -> TrialResult:
        """Execute `path`, check the insertion, score, restore (Algorithm 3's inner loop)."""
        clock.lap("ask")
        for attempt in range(self.params.max_retries + 1):
            result = self._execute_path(path)
            clock.lap("execute", own=False)
            fault = next((f for f in self.params.retry_on
                          if result is not None and f in result.message), None)
            if fault is None or attempt == self.params.max_retries:
                break
            # A sensor or state-stream fault is not the path's doing: run it again.
            rospy.logwarn("trial %d: %r, not the path's fault: restore and run it again "
                          "(retry %d of %d)", self.learner.trials + 1, result.message,
                          attempt + 1, self.params.max_retries)
            self.restore(None)
            clock.lap("restore", own=False)
        success = result is not None and result.success
        forces = np.asarray(result.forces if success else [], dtype=float)
        if result is None:
            message = f"execute: no result within {self.params.action_timeout} s"
        else:
            message = "" if success else f"execute failed: {result.message or 'no message'}"
        inserted, released_at = False, None
        if success:
            ok, release_message = self._trigger(self._release)
            if ok:
                released_at = np.asarray(self.initial_path.waypoints[-1].position)
            inserted, message = self._picture() if ok else (False, release_message)
            clock.lap("picture", own=False)
        score, penalties = scoring.trial_score(success, inserted, forces, self.score_kind)
        clock.lap("score")
        self.restore(released_at)
        clock.lap("restore", own=False)
        return TrialResult(path=path, success=success, insertion=inserted, forces=forces,
                           score=score, penalties=penalties,
                           duration=0.0 if result is None else float(result.duration),
                           message=message, timing=dict(clock.laps))

    # --- the loop ------------------------------------------------------------------------

    def _stop_reasons(self) -> dict:
        reasons = {k: v for k, v in self.learner.stop().items() if k != "budget"}
        if self.learner.trials >= self.budget:
            reasons["budget"] = self.budget
        return reasons

    def publish_markers(self) -> None:
        explored = [r.path.positions for r in self.records]
        best = self.learner.result
        self._markers.publish(paths_marker_array(
            self.initial_path.positions, explored,
            None if best is None else best.path.positions, frame=self.task.frame))

    def run(self) -> dict:
        """Learn until saturation, budget or shutdown; returns the stop reasons."""
        started = time.monotonic()
        done_at_start = self.learner.trials
        saved_best = None  # (path, mean score) last written to best_path.yaml
        self.publish_markers()
        while not rospy.is_shutdown():
            reasons = self._stop_reasons()
            if reasons:
                break
            clock = TrialClock()
            path = self.learner.ask()[0]
            generation = self.learner.generation
            result = self.trial(path, clock)
            if rospy.is_shutdown():
                break
            index = self.memory.append_trial(result, generation, self.score_kind)
            self.records.append(result)
            self.learner.tell([result])
            self.memory.save_checkpoint(self.learner.state())
            best = self.learner.result
            if best is not None and (best.path, best.mean_score) != saved_best:
                self.memory.save_best(self.task, best.path, best.mean_score)
                saved_best = (best.path, best.mean_score)
            self.publish_markers()
            clock.lap("memory")
            done = self.learner.trials - done_at_start
            rospy.loginfo(trial_line(index + 1, self.budget, generation, result.score,
                                     best_score(best, self.records),
                                     initial_score(self.records)))
            rospy.loginfo(progress_line(index + 1, self.budget, done,
                                        time.monotonic() - started, clock))
        else:
            return {"shutdown": True}
        return reasons

    def write_report(self) -> None:
        from harness_learning import report

        report.write_report(self.params.run_dir)


def main() -> None:
    rospy.init_node("supervisor")
    params = SupervisorParams.from_params()
    supervisor = Supervisor(params)
    supervisor.connect()
    if params.realign:
        supervisor.realign_board()
    supervisor.take_static()
    reasons = supervisor.run()
    rospy.loginfo("learning stopped: %s; run directory %s", reasons, params.run_dir)
    if params.report and "shutdown" not in reasons:
        supervisor.write_report()
        rospy.loginfo("report written to %s", params.run_dir)
    if params.linger:
        rospy.spin()
