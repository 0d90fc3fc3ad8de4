"""harness_supervisor: learns the harness's six sub-paths in order, then the final run.

(Over 400 lines: the node's services, the start states and the final run act on one
supervisor's state, the sim_node proxies and the harness directory it writes.)

The ROS wiring of :mod:`harness_learning.harness`. For each sub-path not finished (a resume
skips the finished ones, harness_state.json) it builds the sub-path's start state from the
*learned* paths of the sub-paths before it, then runs the ordinary learning
(:class:`~harness_learning.ros.supervisor.Supervisor`, its cell and loop) in ``DIR/<task>/``
(resumed from its checkpoint when it holds trials). A resume logs where each finished sub-path's
learned path comes from and refuses, before anything moves, one whose best_path.yaml is missing
(harness_dir.HarnessDir.learned_sources). Then the final run: from the start state,
each cable's two learned sub-paths joined (path.concatenate) as one ExecutePath goal, cable
after cable; after each cable the fingers let go, the arm goes to the picture pose and the top
camera checks every clip of every routed cable; each cable's forces and checks are a line of
``DIR/final/final.jsonl``.

Start states in the simulation (sim_node's services; world states named ``harness_<task>_start``
/ ``harness_<task>_done``): the first sub-path starts from sim_node's own task start (its ~task
is the plan's first task); a task's ``_done`` state is its start state with its learned path
executed; a sub-path 2 starts in its sub-path 1's ``_done`` state (fingers still closed); a
later cable's sub-path 1 starts from the previous ``_done`` state with the fingers released,
moved (MoveTo) above its start, down, and closed on the bundle. ~reset_state of sim_node is
set to the state a learning's restores go back to. The states are built again after a restart
(a new sim_node knows none).

Start states on the robot (sim false; :mod:`harness_learning.harness.start` decides): a
learning leaves the arm at its sub-path's start holding the bundle (the robot cell's restore);
from there the next sub-path's start is this sub-path's learned path executed, and for a
cable's first sub-path the fingers then let go and close on its bundle at its start
(:meth:`HarnessSupervisor.grasp_at_start`). A new harness starts from the harness start the
operator prepared (as for learn.launch). Whenever the board's state is not what this process
left (a resume; the final run, which starts from the harness start with nothing routed) nothing
moves: the node logs, cable by cable, what must be routed and where the fingers must hold, and
waits for the operator's ``rosservice call /harness_supervisor/start_ready`` (std_srvs/Trigger,
~start_ready).

/harness/harness_paths (latched MarkerArray, :mod:`harness_learning.ros.harness_markers`):
every sub-path's initial path and, once learned, its learned path; the sub-path being learned
(the final run: the cable being routed) highlighted. Published when the current sub-path
changes, when a sub-path finishes, for each cable of the final run and at the end.

Exit status: 0 when the harness is done and every insertion was confirmed; 1 on a bad config
or directory, a failed state, or an insertion the final run's camera did not confirm (the line
names the cable and the clip; the directory stays consistent).
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import replace
from pathlib import Path as FsPath
from typing import Any

import numpy as np
import rospy
import yaml
from std_srvs.srv import Trigger, TriggerRequest, TriggerResponse
from visualization_msgs.msg import MarkerArray

from harness_learning.harness import directory as harness_dir
from harness_learning.harness import plan as harness_plan
from harness_learning.harness import start as harness_start
from harness_learning.learning.loop import Trial
from harness_learning.learning.trial_log import TrialClock, stop_line
from harness_learning.msg import MoveToGoal
from harness_learning.ros import convert
from harness_learning.ros.cells import RosCell
from harness_learning.ros.harness_markers import harness_lines, harness_marker_array
from harness_learning.ros.supervisor import Supervisor, build_cell
from harness_learning.ros.supervisor_params import SupervisorParams
from harness_learning.tasks import path as hl_path
from harness_learning.vision import clip_check

SIM_NODE = "/sim_node"
BACK_HEIGHT = 0.1  # [m] above the clip the fingers let go, on the way back from the picture
MAX_GRIP_SHIFT = 0.01  # [m] farthest from a task's start the fingers may take a moved bundle
MIN_CARRY = 0.001  # [m] a bundle lying nearer its start than this is grasped where it lies
# (a shorter carry is pointless; the server refuses one that moves the joints less than
# execution.MIN_JOINT_MOTION, about 0.25 mm, and used to fail it: no wrench sample while moving)
PATHS_TOPIC = "/harness/harness_paths"
REMIND_EVERY = 60.0  # [s] wall: the operator's instructions are logged again while waiting


def _hms(seconds: float) -> str:
    s = max(0, round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class SubPathLearning(Supervisor):
    """The ordinary supervisor of one sub-path, with a progress line for the whole harness."""

    def __init__(self, params: SupervisorParams, owner: HarnessSupervisor,
                 sub: harness_plan.SubPath) -> None:
        super().__init__(params)
        self.owner, self.sub = owner, sub

    def _on_trial(self, trial: Trial, clock: TrialClock) -> None:
        super()._on_trial(trial, clock)
        o = self.owner
        done = self.learner.trials - self._done_at_start
        per_trial = (time.monotonic() - self._started) / max(1, done)
        eta = harness_dir.harness_eta(o.plan, o.state, self.sub.name, trial.index + 1,
                                  self.loop.budget, per_trial)
        rospy.loginfo("harness: sub-path %d/%d %s, trial %d/%d; ETA of the harness %s",
                      self.sub.index + 1, len(o.plan.sub_paths), self.sub.name,
                      trial.index + 1, self.loop.budget, _hms(eta))


class HarnessSupervisor:
    """The harness on ROS; see the module docstring."""

    def __init__(self, config: str, root: str, base: SupervisorParams, resume: bool) -> None:
        self.plan = harness_plan.load_plan(config)  # refused before anything moves
        self.dir = harness_dir.HarnessDir(root, self.plan)
        self.state = self.dir.begin(resume)  # a finished sub-path's missing best path: refused
        if resume:
            for name, source in self.dir.learned_sources(self.state).items():
                rospy.loginfo("harness: resumed: %s finished (%s trials), its learned path: %s",
                              name, self.state.finished[name].get("trials", "?"), source)
        self.base = base
        self.built: set[str] = set()
        # What this process knows of the board (robot): a new harness starts from the harness
        # start, a resume from a board it did not leave.
        self.world: str | None = None if resume else harness_start.HARNESS_START
        self._paths = rospy.Publisher(PATHS_TOPIC, MarkerArray, queue_size=1, latch=True)
        self._ready = threading.Event()
        self._waiting = ""  # what the operator is asked to confirm ("": nothing)
        self._ready_service = None if base.sim else rospy.Service(
            "~start_ready", Trigger, self._on_start_ready)
        # Where a moved bundle's shape is seen (_grasp_near): sim_node's cable markers in the
        # simulation; on the robot none unless ~cables_topic names one.
        self.cables_topic = str(rospy.get_param(
            "~cables_topic", "/sim/board_markers" if base.sim else ""))
        self.board_file = str(rospy.get_param("/sim_node/board", "")) or str(
            FsPath(__file__).resolve().parents[3] / "config" / "board.yaml")
        first = self.plan.sub_paths[0]
        self.cell = build_cell(self._params(first, False), first.task)
        self._reset = rospy.ServiceProxy(f"{SIM_NODE}/reset", Trigger)
        self._save = rospy.ServiceProxy(f"{SIM_NODE}/save_state", Trigger)

    def connect(self) -> None:
        """Wait for the learning server's actions and (sim) sim_node's services."""
        self.cell.arm.connect(self.base.connect_timeout)
        proxies = [self._reset, self._save] if self.base.sim else []
        for proxy in [*proxies, self.cell._release, self.cell._grasp]:
            proxy.wait_for_service(self.base.connect_timeout)

    def publish_paths(self, highlight: tuple[str, ...] = (), current: str | None = None) -> None:
        """/harness/harness_paths: every sub-path, `highlight` (names) highlighted, `current`
        labelled as being learned."""
        self._paths.publish(harness_marker_array(
            harness_lines(self.plan, self.dir, self.state, current), highlight))

    def _params(self, sub: harness_plan.SubPath, resume: bool) -> SupervisorParams:
        return replace(self.base, task_file=str(sub.file),
                       run_dir=str(self.dir.run_dir(sub.name)), resume=resume)

    # --- world states ------------------------------------------------------------------

    def _call(self, proxy: rospy.ServiceProxy, what: str) -> None:
        ok, message = self.cell._trigger(proxy)
        if not ok:
            raise RuntimeError(f"{what}: {message}")

    def _restore(self, state: str) -> None:
        rospy.set_param(f"{SIM_NODE}/reset_state", "" if state == "<start>" else state)
        self._call(self._reset, f"reset to {state}")
        # No wait: sim_node holds the world still after a reset until a trajectory, grasp or
        # release moves it, and the learning server (ExecutePath, MoveTo) plans only from a
        # joint state stamped after the goal came (execution.fresh_start_state).

    def _save_as(self, state: str) -> None:
        rospy.set_param(f"{SIM_NODE}/save_state_name", state)
        self._call(self._save, f"save state {state}")
        self.built.add(state)

    def start_state(self, sub: harness_plan.SubPath) -> str:
        """The named state `sub` starts in, built from the learned paths before it."""
        earlier = self.plan.before(sub.name)
        if not earlier:
            return "<start>"
        previous = earlier[-1]
        done = self.done_state(previous)
        if not sub.first:
            return done
        name = f"harness_{sub.name}_start"
        if name not in self.built:
            self._restore(done)
            self.grasp_at_start(sub.task)
            self._save_as(name)
        return name

    def done_state(self, sub: harness_plan.SubPath) -> str:
        """`sub`'s start state with its learned path executed (fingers still closed)."""
        name = f"harness_{sub.name}_done"
        if name in self.built:
            return name
        start = self.start_state(sub)
        self._restore(start)
        path = self.dir.learned_path(sub.name)
        result = self.cell.arm.execute_path(path)
        if result is None or not result.success:
            raise RuntimeError(f"building {name}: the learned path of {sub.name} failed: "
                               f"{'timeout' if result is None else result.message}")
        self._save_as(name)
        return name

    def grasp_at_start(self, task: hl_path.Task, back_to: np.ndarray | None = None) -> None:
        """Let go, (final run: MoveTo above `back_to` [m], where the fingers let go, so that
        the arm comes as in the learning) MoveTo above the task's start after a lift, down to
        it, close the fingers on its bundle."""
        self._call(self.cell._release, "release")
        start = np.asarray(task.start, dtype=float)
        above = start + np.array([0.0, 0.0, self.base.lift])
        saved_task, self.cell.arm.task = self.cell.arm.task, task
        try:
            ok, message = True, ""
            if self.base.use_move_to:  # else straight from where the fingers are
                if back_to is not None:  # from the picture pose: first back above the clip
                    back = np.asarray(back_to, dtype=float) + np.array([0.0, 0.0, BACK_HEIGHT])
                    ok, message = self.cell.arm.move_to(MoveToGoal(pose=convert.pose_stamped(
                        tuple(back), task.orientation, task.frame)))
                pose = convert.pose_stamped(tuple(above), task.orientation, task.frame)
                if ok:
                    ok, message = self.cell.arm.move_to(MoveToGoal(pose=pose,
                                                                   lift=self.base.picture_lift))
            if ok:
                ok, message = self.cell.arm.move_ok(np.array([above, start]),
                                                    self.base.move_speed, f"{task.name}_down")
        finally:
            self.cell.arm.task = saved_task
        if not ok:
            raise RuntimeError(f"approach to {task.name}'s start {start.tolist()} m: {message}")
        self._grasp_near(task, start)

    def _grasp_near(self, task: hl_path.Task, start: np.ndarray) -> None:
        """Close the fingers at `start` [m]; when the bundle lies off it (moved by the cables
        routed before), close them where it lies nearest (its shape on ~cables_topic, sim:
        /sim/board_markers) and carry it to `start` along the board."""
        ok, message = self.cell._trigger(self.cell._grasp)
        if ok:
            return
        grip = self._bundle_point(task.cable, start) if self.cables_topic else None
        if grip is None or np.linalg.norm(grip - start) > MAX_GRIP_SHIFT:
            raise RuntimeError(f"grasp of cable {task.cable} at {task.name}'s start: {message}")
        rospy.logwarn("harness: %s; grasping %s %.1f mm away where it lies, then to the start",
                      message, task.cable, 1e3 * float(np.linalg.norm(grip - start)))
        self._call(self.cell._release, "release")
        moves = [(np.array([start, grip]), "to the bundle"), (None, ""),
                 (np.array([grip, start]), "to the start")]
        if np.linalg.norm(grip - start) < MIN_CARRY:  # where it lies: grasp again, no move
            moves = [(None, "")]
        for points, what in moves:
            if points is None:
                self._call(self.cell._grasp, f"grasp of cable {task.cable} where it lies")
                continue
            ok, why = self.cell.arm.move_ok(points, 0.01, f"{task.name}_{what.split()[-1]}")
            if not ok:
                raise RuntimeError(f"{task.name}: move {what} failed: {why}")

    def _bundle_point(self, cable: str, near: np.ndarray) -> np.ndarray | None:
        """[m] the point of `cable`'s shape nearest `near` in x-y, at `near`'s height."""
        try:
            markers = rospy.wait_for_message(self.cables_topic, MarkerArray, timeout=10.0)
        except rospy.ROSException:
            return None
        index = list(yaml.safe_load(FsPath(self.board_file).read_text())["cables"]).index(cable)
        strip = next((m for m in markers.markers if m.ns == "cables" and m.id == index), None)
        if strip is None or not strip.points:
            return None
        pts = np.array([[p.x, p.y] for p in strip.points])
        seg_a, seg_b = pts[:-1], pts[1:]
        d = seg_b - seg_a
        t = np.clip(np.einsum("ij,ij->i", near[:2] - seg_a, d)
                    / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0.0, 1.0)
        foot = seg_a + t[:, None] * d
        best = foot[int(np.argmin(np.linalg.norm(foot - near[:2], axis=1)))]
        return np.array([best[0], best[1], near[2]])

    def enter_start(self, sub: harness_plan.SubPath) -> None:
        """The world in `sub`'s start state and (sim) the restores going back to it."""
        if not self.base.sim:
            self.robot_start(sub)
            return
        state = self.start_state(sub)
        rospy.set_param(f"{SIM_NODE}/reset_state", "" if state == "<start>" else state)

    # --- start states on the robot -------------------------------------------------------

    def robot_start(self, sub: harness_plan.SubPath) -> None:
        """The robot in `sub`'s start state: the moves from what this process left, else the
        operator's confirmation (see the module docstring)."""
        moves = harness_start.learning_start_moves(self.plan, sub.name, self.world)
        if moves.confirm:
            self.wait_for_operator(f"the start state of sub-path {sub.name}",
                                   harness_start.describe_learning_start(
                                       self.plan, sub.name, self.dir.learned_sources(self.state)))
        for name in moves.execute:
            rospy.loginfo("harness: to %s's start: executing %s's learned path", sub.name, name)
            result = self.cell.arm.execute_path(self.dir.learned_path(name))
            if result is None or not result.success:
                raise RuntimeError(f"to {sub.name}'s start: the learned path of {name} failed: "
                                   f"{'timeout' if result is None else result.message}")
        if moves.regrasp:
            rospy.loginfo("harness: to %s's start: release, grasp cable %s at its start",
                          sub.name, sub.task.cable)
            self.grasp_at_start(sub.task)
        self.world = harness_start.at_start(sub.name)

    def _on_start_ready(self, request: TriggerRequest) -> TriggerResponse:
        if not self._waiting:
            return TriggerResponse(success=False, message="nothing to confirm: the harness "
                                   "supervisor is not waiting for a start state")
        what = self._waiting
        self._ready.set()
        return TriggerResponse(success=True, message=f"confirmed: {what}")

    def wait_for_operator(self, what: str, lines: list[str]) -> None:
        """Log `what` the board must be (`lines`), every REMIND_EVERY s, until ~start_ready is
        called; nothing moves meanwhile. Raises RuntimeError when shut down while waiting."""
        service = rospy.resolve_name("~start_ready")
        text = "\n".join([f"harness on the robot: the board's state is not known; set up {what}:",
                          *(f"  - {line}" for line in lines),
                          f"then confirm: rosservice call {service}"])
        self._ready.clear()
        self._waiting = what
        try:
            reminded = float("-inf")
            while not self._ready.wait(0.5) and not rospy.is_shutdown():
                if time.monotonic() - reminded >= REMIND_EVERY:
                    rospy.logwarn("%s", text)
                    reminded = time.monotonic()
        finally:
            self._waiting = ""
        if not self._ready.is_set():
            raise RuntimeError(f"shut down while waiting for the operator to confirm {what}")
        rospy.loginfo("harness: operator confirmed %s", what)

    # --- learning ----------------------------------------------------------------------

    def learn(self) -> bool:
        """Every sub-path not finished, in order; False when shut down."""
        while True:
            step = self.dir.next_step(self.state)
            if step.kind != "learn":
                return True
            sub = step.sub_path
            rospy.loginfo("harness: sub-path %d/%d %s (%s)", sub.index + 1,
                          len(self.plan.sub_paths), sub.name,
                          "resumed from its checkpoint" if step.resume else "new")
            self.publish_paths((sub.name,), sub.name)
            self.enter_start(sub)
            learning = SubPathLearning(self._params(sub, step.resume), self, sub)
            reasons = learning.run()
            if "shutdown" in reasons:
                return False
            learning.write_report()
            self.state = self.dir.finish_sub_path(self.state, sub.name, reasons)
            self.publish_paths((sub.name,))
            rospy.loginfo("harness: %s learned (%s)", sub.name, stop_line(reasons))

    # --- the final run -----------------------------------------------------------------

    def final_run(self) -> list[str]:
        """Each cable's learned path as one goal; returns the insertions not confirmed."""
        step = self.dir.next_step(self.state)
        if step.kind == "done":
            self.publish_paths()
            return self._missed(self.dir.final_records())
        self.state = replace(self.state, final="running")
        self.dir.write_state(self.state)
        if self.base.sim:
            self._restore("<start>")
            self.cell.prepare()  # the camera's static frame: nothing routed
        else:
            self._robot_final_start(step.cable_index)
        missed: list[str] = []
        for k in range(step.cable_index, len(self.plan.cables)):
            cable = self.plan.cables[k]
            first = cable.sub_paths[0]
            self.publish_paths(tuple(s.name for s in cable.sub_paths))
            if k == step.cable_index:  # the robot: there by _robot_final_start
                if self.base.sim:  # resumed: the earlier cables routed by their paths
                    self._restore("<start>" if k == 0 else self.start_state(first))
            else:
                self.grasp_at_start(first.task, back_to=np.asarray(
                    self.plan.cables[k - 1].sub_paths[1].task.end))
            missed += self._final_cable(k, cable)
        self.state = replace(self.state, final="done")
        self.dir.write_state(self.state)
        self.publish_paths()
        return self._missed(self.dir.final_records())

    def _robot_final_start(self, cable_index: int) -> None:
        """The robot at the start of the final run's cable `cable_index`: the operator's
        confirmation unless this process left the harness start; from cable 0 the camera's
        static frame is taken (nothing routed), resumed later the camera node's is kept."""
        moves = harness_start.final_start_moves(self.plan, cable_index, self.world)
        if moves.confirm:
            what = ("the harness start for the final run" if cable_index == 0 else
                    f"the final run's start of cable {self.plan.cables[cable_index].cable}")
            self.wait_for_operator(what, harness_start.describe_final_start(self.plan,
                                                                            cable_index))
        if cable_index == 0:
            self.cell.prepare()  # the static frame, back at spc1's start holding the bundle
        else:
            rospy.logwarn("harness: final run resumed at cable %s: the insertion checks use "
                          "the static frame camera_node took at the final run's start (a "
                          "restarted camera_node has none of the unrouted board)",
                          self.plan.cables[cable_index].cable)
        self.world = None  # the final run leaves the board routed

    def _final_cable(self, k: int, cable: harness_plan.CablePlan) -> list[str]:
        path = self.dir.cable_path(cable)
        rospy.loginfo("harness: final run, cable %d/%d %s (%d points)", k + 1,
                      len(self.plan.cables), cable.cable, len(path))
        result = self.cell.arm.execute_path(path)
        success = result is not None and result.success
        message = "" if success else ("timeout" if result is None else result.message)
        insertions = {f"{c}/{clip}": False for c, clip in harness_plan.insertions_due(self.plan, k)}
        if success:
            self._call(self.cell._release, "release")
            ok, why = self.cell.transit.to_picture(np.asarray(path.positions[-1]), "picture")
            if ok:
                insertions, why = self._check(k)
            message = why
        self.dir.append_final(cable, path, success, [] if result is None else result.forces,
                              0.0 if result is None else result.duration, insertions, message)
        missed = [name for name, ok in insertions.items() if not ok]
        for name in missed:
            rospy.logerr("harness: final run after cable %s: %s not confirmed by the camera",
                         cable.cable, name)
        return missed

    def _check(self, k: int) -> tuple[dict[str, bool], str]:
        response, message = self.cell._mask(new_static=False)
        due = harness_plan.insertions_due(self.plan, k)
        if response is None:
            return {f"{c}/{clip}": False for c, clip in due}, message
        mask = convert.mask_to_array(response.mask)
        camera = clip_check.load_camera_config(self.base.camera_config)
        found = {}
        for c, clip in due:
            check = clip_check.insertion_detected(mask, camera.roi(clip), camera.opening_kernel,
                                              camera.min_blob_area)
            found[f"{c}/{clip}"] = bool(check.inserted)
        return found, ""

    @staticmethod
    def _missed(records: list[dict[str, Any]]) -> list[str]:
        last = records[-1]["insertions"] if records else {}
        return [f"{name} (after cable {records[-1]['cable']})"
                for name, ok in last.items() if not ok]


def _base_params() -> tuple[str, str, bool, SupervisorParams]:
    p = rospy.get_param
    config, root = str(p("~harness_config", "")), str(p("~run_dir", ""))
    if not config or not root:
        raise ValueError("harness_supervisor parameters ~harness_config and ~run_dir must be set")
    resume = p("~resume", False)
    if not isinstance(resume, bool):
        raise ValueError(f"harness_supervisor parameter ~resume must be true or false, "
                         f"got {resume!r}")
    keys = ("learner_config", "camera_config", "budget", "seed", "sim", "grasp_service",
            "release_service", "use_move_to", "server_wait", "population", "elite", "learner",
            "evaluation_runs")
    values = {k: p(f"~{k}") for k in keys if rospy.has_param(f"~{k}")}
    base = SupervisorParams(task_file="-", run_dir=root, report=True, linger=False, **values)
    return config, root, resume, base


def main() -> None:
    rospy.init_node("harness_supervisor")
    try:
        config, root, resume, base = _base_params()
        node = HarnessSupervisor(config, root, base, resume)
        node.connect()
        if not node.learn():
            rospy.loginfo("harness shut down during learning; resume with resume:=true")
            return
        missed = node.final_run()
        from harness_learning.harness import report as harness_report

        harness_report.write_harness_report(root)
    except (RuntimeError, ValueError, OSError, rospy.ROSException) as error:
        if rospy.is_shutdown():
            rospy.loginfo("harness shut down (%s); resume with resume:=true", error)
            return
        rospy.logfatal("harness_supervisor: %s", error)
        sys.exit(1)
    if missed:
        rospy.logerr("harness: final run done, not confirmed: %s", ", ".join(missed))
        sys.exit(1)
    rospy.loginfo("harness routed: every insertion confirmed; report in %s/report.md", root)


__all__ = ["HarnessSupervisor", "RosCell", "main"]
