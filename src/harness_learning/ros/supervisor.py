"""supervisor: learns one sub-path with an ask/tell learner (thesis Algorithm 3, DESIGN.md
"The learning loop"): the ROS wiring of harness_learning.learning.loop.

The node reads its parameters once (:class:`SupervisorParams`), builds or resumes the learner
from the run directory (:func:`~harness_learning.learning.loop.start_learner`), builds the
cell — :class:`~harness_learning.ros.cells.SimCell` (sim) or
:class:`~harness_learning.ros.cells.RobotCell`, with MoveTo or straight transit moves
(use_move_to), realigned with the board (realign), recording a rosbag per trial (record) —
and runs the loop. Every finished trial is appended (fsync'ed) to RUN_DIR/trials.jsonl before
the next starts, the checkpoint is replaced after each tell, the best path is written as YAML,
/harness/paths (latched MarkerArray) is updated after each trial, and at the end the report
figures are written.

Exit status: 0 when learning stopped (budget, saturation) or was shut down; 1 when it cannot go
on — a lost learning server that did not come back (the message names the node), a failed
restore, a bad parameter. roslaunch itself exits 0 whatever its required nodes do: run
learn.launch through ``rosrun harness_learning learn`` (harness_learning.ros.launcher) for an
exit status that reports it.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path as FsPath
from typing import Any

import rospy
from visualization_msgs.msg import MarkerArray

from harness_learning.learning.learners import load_learner_config
from harness_learning.learning.loop import LearningLoop, Trial, start_learner
from harness_learning.learning.memory import RunMemory
from harness_learning.learning.trial_log import (
    TrialClock,
    best_score,
    evaluation_line,
    initial_score,
    progress_line,
    stop_line,
    trial_line,
)
from harness_learning.learning.warm_start import load_warm_start, start_warm_learner
from harness_learning.ros.arm_client import ArmClient
from harness_learning.ros.cells import MoveToTransit, RobotCell, RosCell, SimCell, StraightTransit
from harness_learning.ros.path_markers import paths_marker_array
from harness_learning.ros.supervisor_params import SupervisorParams
from harness_learning.tasks import path as hl_path

__all__ = ["Supervisor", "SupervisorParams", "build_cell", "main"]


def bag_recorder(params: SupervisorParams) -> Any:
    """The per-trial rosbag recorder (record), or None. Its constructor refuses a run
    directory that is not writable, so a bad one ends the supervisor at start."""
    if not params.record:
        return None
    from harness_learning.ros.trial_bag import TrialBagRecorder

    command_topic = rospy.get_param(params.command_topic_param, "")
    if not command_topic:
        raise ValueError(f"record: no command topic in parameter {params.command_topic_param}")
    topics = [*params.bag_topics, command_topic]
    return TrialBagRecorder(directory=FsPath(params.run_dir) / "bags", topics=topics)


def build_cell(params: SupervisorParams, task: hl_path.Task, recorder: Any = None) -> RosCell:
    """The cell the parameters ask for: simulation or robot, MoveTo or straight transits."""
    arm = ArmClient(task, params.execute_action,
                    params.move_to_action if params.use_move_to else None,
                    params.action_timeout, params.heartbeat_timeout)
    transit = (MoveToTransit if params.use_move_to else StraightTransit)(arm, params)
    return (SimCell if params.sim else RobotCell)(params, task, arm, transit, recorder)


class Supervisor:
    """The learning loop of one task on its ROS cell; see the module docstring."""

    def __init__(self, params: SupervisorParams) -> None:
        self.params = params
        self.task = hl_path.load_task(params.task_file)
        self.memory = RunMemory(params.run_dir)
        if params.warm_start and not (params.resume and self.memory.has_progress()):
            warm = load_warm_start(params.warm_start, self.task, params.warm_start_factor)
            rospy.loginfo("%s", warm.describe())
            self.learner = start_warm_learner(self.memory, self.task, self._learner_config(),
                                              warm, params.budget)
        else:
            self.learner = start_learner(self.memory, self.task, self._learner_config(),
                                         params.resume, params.budget)
        if self.learner.trials:
            rospy.loginfo("resuming %s: %d trials done, generation %d", params.run_dir,
                          self.learner.trials, self.learner.generation)
        else:
            c = self.learner.config
            per_generation = (f"batch {c.batch}" if c.kind == "bo"
                              else f"population {c.population}")
            rospy.loginfo("new run in %s (learner %s, %s, seed %d)", params.run_dir, c.kind,
                          per_generation, c.seed)
        self.cell = build_cell(params, self.task, bag_recorder(params))
        self._markers = rospy.Publisher("/harness/paths", MarkerArray, queue_size=1, latch=True)
        self.loop = LearningLoop(self.learner, self.cell, self.memory, self.task,
                                 on_trial=self._on_trial, interrupted=rospy.is_shutdown)
        self._started = time.monotonic()
        self._done_at_start = self.learner.trials

    def _learner_config(self):
        p = self.params
        return load_learner_config(p.learner_config, **p.learner_overrides())

    def publish_markers(self) -> None:
        explored = [r.path.positions for r in self.loop.records]
        best = self.learner.result
        self._markers.publish(paths_marker_array(
            self.task.initial_path.positions, explored,
            None if best is None else best.path.positions, frame=self.task.frame))

    def _on_trial(self, trial: Trial, clock: TrialClock) -> None:
        clock.lap("memory")
        self.publish_markers()
        clock.lap("markers")
        budget, k = self.loop.budget, trial.index + 1
        records = self.loop.records
        rospy.loginfo(trial_line(k, budget, trial.generation, trial.result.score,
                                 best_score(self.learner.result, records),
                                 initial_score(records)))
        rospy.loginfo(progress_line(k, budget, self.learner.trials - self._done_at_start,
                                    time.monotonic() - self._started, clock))

    def run(self) -> dict:
        """Learn until saturation, budget or shutdown, then the evaluation runs (a resume
        does the ones missing); returns the stop reasons."""
        self.publish_markers()
        self._started = time.monotonic()
        reasons = self.loop.run()
        if "shutdown" in reasons or not self.params.evaluation_runs:
            return reasons
        n = self.params.evaluation_runs
        rospy.loginfo("evaluation: the initial and the learned path, %d runs each", n)
        runs = self.loop.evaluate(n)
        if rospy.is_shutdown():
            return {**reasons, "shutdown": True}
        rospy.loginfo("evaluation: %s", evaluation_line(runs))
        return reasons

    def write_report(self) -> None:
        from harness_learning.learning import report

        report.write_report(self.params.run_dir)


def main() -> None:
    rospy.init_node("supervisor")
    try:
        params = SupervisorParams.from_params()
        supervisor = Supervisor(params)
        reasons = supervisor.run()
    except (RuntimeError, ValueError, OSError, rospy.ROSException) as error:
        if rospy.is_shutdown():
            rospy.loginfo("supervisor shut down during learning (%s)", error)
            return
        rospy.logfatal("supervisor: %s", error)
        sys.exit(1)
    rospy.loginfo("learning stopped: %s; run directory %s", stop_line(reasons), params.run_dir)
    if params.report and "shutdown" not in reasons:
        supervisor.write_report()
        rospy.loginfo("report written to %s", params.run_dir)
    if params.linger:
        rospy.spin()
