"""The learning loop (thesis Algorithm 3, DESIGN.md "The learning loop"), without ROS.

    ask → cell.perform(path) → score → memory → tell → checkpoint

A *cell* is where trials happen: the robot, the simulation behind the robot's topics (both in
``harness_learning.ros.cells``) or a simulation runner with no ROS at all. It executes a path
from the task's start state, checks the insertion and brings the world back to the start
state; it neither scores nor remembers. The loop scores the measured forces with the learner's
score function (DESIGN §8), turns the measured waypoint times into force-sample indices
(DESIGN §9), appends the trial to the run directory, tells the learner, and replaces the
checkpoint. The trial budget is decided once, when the learner is built or restored
(:func:`start_learner`); the loop stops on ``learner.stop()`` only.

After learning, :meth:`LearningLoop.evaluate` re-runs the initial and the learned path a few
times each (evaluation.jsonl, outside the budget, never told to the learner), so that the
report's initial and result rows are means of repeated runs of the same two paths.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from harness_learning.learning import scoring
from harness_learning.learning.learners import from_state, make_learner
from harness_learning.learning.learners.base import Learner, TrialResult
from harness_learning.learning.learners.config import LearnerConfig
from harness_learning.learning.memory import RunMemory
from harness_learning.learning.trial_log import TrialClock
from harness_learning.tasks.path import Path, Task


@dataclass
class TrialOutcome:
    """What a cell measured in one trial (its score is the loop's business).

    success:        the motion reached the path's end without a safety stop.
    insertion:      the camera found the cable in the clip (False when not checked).
    forces:         (N_r,) contact-force module [N] resampled along the path; empty on failure.
    duration:       [s] of the executed trajectory, from its start to its end.
    waypoint_times: (N_p,) [s] from the trajectory's start at which the arm passed each point
                    of the path, its start included; None when not measured (the learner then
                    estimates the samples from the path length).
    message:        why the trial failed ("" on success).
    timing:         wall-clock laps [s] of the cell, e.g. {"execute": 3.1, "restore": 1.2}.
    extra:          JSON fields for the trial's line in trials.jsonl (e.g. "bias", "bag").
    failure_time:   [s] from the trajectory's start at which the trial failed: the motion's
                    stop (force limit, fault) or, not inserted, its end; None on success or
                    when not known (the failure's kind comes from success, insertion and
                    message: learners.base.failure_kind_of).
    """

    success: bool
    insertion: bool
    forces: np.ndarray = field(default_factory=lambda: np.zeros(0))
    duration: float = 0.0
    waypoint_times: np.ndarray | None = None
    message: str = ""
    timing: dict[str, float] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    failure_time: float | None = None


@dataclass(frozen=True)
class Trial:
    """A remembered trial: its 0-based index in trials.jsonl, the learner's generation, the
    scored result and the cell's extra fields written with it."""

    index: int
    generation: int
    result: TrialResult
    extra: dict[str, Any]


class Cell(Protocol):
    """Where the loop's trials are performed."""

    def prepare(self) -> None:
        """Once before the first trial of a session (new or resumed): connect, take the
        camera's static frame, leave the world in the task's start state."""

    def perform(self, path: Path, trial_index: int) -> TrialOutcome:
        """Execute `path` (the task's frame) from the start state, check the insertion, and
        bring the world back to the start state. `trial_index`: the 0-based index the trial
        gets in trials.jsonl. Raises when the cell cannot go on (the trial is then not
        recorded and a resumed run performs it again)."""


class BatchCell(Cell, Protocol):
    """A cell that performs several trials at once (harness_learning.sim.offline: worker
    processes, each with its own world in the task's start state)."""

    def perform_batch(self, paths: Sequence[Path], first_index: int) -> list[TrialOutcome]:
        """The outcomes of `paths` in their order, the k-th performed as trial
        first_index + k (its noise and its line in trials.jsonl); raises as perform."""


def trial_result(path: Path, outcome: TrialOutcome, score_kind: str) -> TrialResult:
    """The scored trial: S(F) or −10⁶ (DESIGN §8) and the measured waypoint samples
    (scoring.waypoint_samples_from_times over the span from the first waypoint's pass to the
    last one's, which the N_r forces cover, as the server and the runner record them;
    DESIGN §9). Raises ValueError when the waypoint times do not match the path's points."""
    success = bool(outcome.success)
    forces = np.asarray(outcome.forces if success else [], dtype=float).reshape(-1)
    score, penalties = scoring.trial_score(success, outcome.insertion, forces, score_kind)
    samples = None
    if success and forces.size and outcome.waypoint_times is not None:
        times = np.asarray(outcome.waypoint_times, dtype=float).reshape(-1)
        if times.size != len(path):
            raise ValueError(f"waypoint_times has {times.size} entries, the path {len(path)} "
                             "points (start included)")
        span = float(times[-1] - times[0])  # the forces cover the first pass to the last
        if span > 0.0:
            samples = scoring.waypoint_samples_from_times(times - times[0], span, forces.size)
    return TrialResult(path=path, success=success, insertion=bool(outcome.insertion),
                       forces=forces, score=score, penalties=penalties,
                       waypoint_samples=samples, duration=float(outcome.duration),
                       message=outcome.message, timing=dict(outcome.timing),
                       failure_time=(None if success and outcome.insertion
                                     else outcome.failure_time))


def start_learner(memory: RunMemory, task: Task, config: LearnerConfig, resume: bool,
                  budget: int = 0) -> Learner:
    """The learner of the run in `memory`: restored from its checkpoint and trials (resume,
    the directory holds progress, of the same task), else new from `config` (the directory
    is started). `budget` > 0 [trials] replaces the config's or the checkpoint's budget:
    the one place where the budget is decided."""
    if budget < 0:
        raise ValueError(f"budget must be >= 0 trials, got {budget}")
    if resume and memory.has_progress():
        saved = memory.task()
        if saved.to_dict() != task.to_dict():
            raise ValueError(f"run directory {memory.run_dir} learns {saved.name!r} from "
                             f"{memory.task_file}, which differs from the task {task.name!r}")

        def restored(state: Mapping[str, Any]) -> Learner:
            if budget:
                state = {**state, "config": {**state["config"], "budget": budget}}
            return from_state(state)

        fresh_config = replace(config, budget=budget) if budget else config
        return memory.resume(lambda: make_learner(task.initial_path, fresh_config), restored)
    memory.start(task)
    return make_learner(task.initial_path, replace(config, budget=budget) if budget else config)


#: First trial index the cell is given for evaluation runs: their noise seeds and bag names
#: stay apart from the learning's trials (index k of evaluation.jsonl is EVALUATION_INDEX + k).
EVALUATION_INDEX = 1_000_000


def evaluation_plan(initial: Path, result: Path | None, runs: int) -> list[tuple[str, Path]]:
    """(role, path) of the evaluation runs, initial and result alternating (so that a drift
    of the world or the sensor falls on both alike); only the initial path when learning found
    no successful path."""
    plan: list[tuple[str, Path]] = []
    for _ in range(runs):
        plan.append(("initial", initial))
        if result is not None:
            plan.append(("result", result))
    return plan


class LearningLoop:
    """Runs `learner` on `cell`, remembering every trial in `memory` (see the module
    docstring). ``on_trial(trial, clock)`` is called after each remembered trial (markers,
    log lines); ``interrupted()`` is asked before and after each trial (a trial cut short by
    it is not recorded)."""

    def __init__(self, learner: Learner, cell: Cell, memory: RunMemory, task: Task,
                 on_trial: Callable[[Trial, TrialClock], None] | None = None,
                 interrupted: Callable[[], bool] = lambda: False) -> None:
        self.learner, self.cell, self.memory, self.task = learner, cell, memory, task
        self.on_trial = on_trial
        self.interrupted = interrupted
        self.records: list[TrialResult] = [r.result for r in memory.read_trials()]
        self._saved_best: tuple[Path, float] | None = None

    @property
    def budget(self) -> int:
        """[trials] the learner's budget (decided by :func:`start_learner`)."""
        return self.learner.config.budget

    def step(self) -> Trial | None:
        """One trial of the learner's next candidate; None when interrupted during it."""
        clock = TrialClock()
        path = self.learner.ask()[0]
        generation = self.learner.generation
        clock.lap("ask")
        outcome = self.cell.perform(path, self.memory.n_trials)
        clock.absorb(outcome.timing)
        if self.interrupted():
            return None
        return self._remember(path, generation, outcome, clock)

    def step_batch(self) -> list[Trial] | None:
        """The learner's open candidates (at most the budget's rest) performed together by
        the cell's perform_batch, then remembered and told one by one in the learner's order
        — exactly the trials :meth:`step` would make one at a time. None when interrupted."""
        paths = self.learner.ask()[:max(1, self.budget - self.learner.trials)]
        generation = self.learner.generation
        cell: Any = self.cell
        outcomes = cell.perform_batch(paths, self.memory.n_trials)
        if self.interrupted():
            return None
        done = []
        for path, outcome in zip(paths, outcomes, strict=True):
            trial_clock = TrialClock()
            trial_clock.absorb(outcome.timing)
            done.append(self._remember(path, generation, outcome, trial_clock))
        return done

    def _remember(self, path: Path, generation: int, outcome: TrialOutcome,
                  clock: TrialClock) -> Trial:
        """Score, append to the run directory, tell, checkpoint, best path, on_trial."""
        score_kind = self.learner.config.score_kind
        result = trial_result(path, outcome, score_kind)
        clock.lap("score")
        result.timing = dict(clock.laps)
        index = self.memory.append_trial(result, generation, score_kind, outcome.extra)
        self.records.append(result)
        self.learner.tell([result])
        self.memory.save_checkpoint(self.learner.state())
        best = self.learner.result
        if best is not None and (best.path, best.mean_score) != self._saved_best:
            self.memory.save_best(self.task, best.path, best.mean_score)
            self._saved_best = (best.path, best.mean_score)
        done = Trial(index, generation, result, dict(outcome.extra))
        if self.on_trial is not None:
            self.on_trial(done, clock)
        return done

    def evaluate(self, runs: int) -> list[Any]:
        """Re-run the task's initial path and the learner's result `runs` times each
        (:func:`evaluation_plan`) into evaluation.jsonl; a resume performs only the runs not yet
        recorded. Returns the evaluation records (all of them; fewer when interrupted). Refuses
        a directory whose recorded runs are of other paths (e.g. learning went on since)."""
        best = self.learner.result
        plan = evaluation_plan(self.task.initial_path, None if best is None else best.path, runs)
        done = self.memory.read_evaluations()
        for k, record in enumerate(done[:len(plan)]):
            role, path = plan[k]
            if record.extra.get("role") != role or not np.array_equal(
                    record.result.path.positions, path.positions):
                raise ValueError(f"{self.memory.evaluation_file}: line {k + 1} is a run of "
                                 f"another path than the {role} path to evaluate now")
        todo = plan[len(done):]
        if not todo or self.interrupted():
            return done
        self.cell.prepare()
        score_kind = self.learner.config.score_kind
        first = EVALUATION_INDEX + len(done)
        batch = getattr(self.cell, "perform_batch", None)
        outcomes = (iter(batch([p for _, p in todo], first)) if batch is not None
                    else (self.cell.perform(p, first + k) for k, (_, p) in enumerate(todo)))
        for (role, path), outcome in zip(todo, outcomes, strict=True):
            if self.interrupted():
                break
            self.memory.append_evaluation(trial_result(path, outcome, score_kind), role,
                                          score_kind, outcome.extra)
        return self.memory.read_evaluations()

    def run(self) -> dict[str, Any]:
        """Learn until the learner stops (budget, saturation) or interrupted; returns the
        stop reasons ({"shutdown": True} when interrupted). The cell is prepared only when
        there is a trial to perform."""
        reasons = self.learner.stop()
        if reasons:
            return reasons
        if self.interrupted():
            return {"shutdown": True}
        self.cell.prepare()
        step = self.step_batch if hasattr(self.cell, "perform_batch") else self.step
        while True:
            reasons = self.learner.stop()
            if reasons:
                return reasons
            if self.interrupted() or step() is None:
                return {"shutdown": True}
