"""The ROS-free learning loop with a fake cell (it stands in for the robot; the learner, the
scoring, the memory and the loop are the real ones)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_learners import TARGET
from test_path import TASK

from harness_learning.learning import scoring
from harness_learning.learning.learners import LearnerConfig, from_state
from harness_learning.learning.loop import (
    EVALUATION_INDEX,
    LearningLoop,
    TrialOutcome,
    start_learner,
    trial_result,
)
from harness_learning.learning.memory import RunMemory
from harness_learning.tasks.path import task_from_dict

T = task_from_dict(TASK)
CONFIG = LearnerConfig(population=4, elite=2, seed=3, budget=12)
N_R = 1000


class FakeCell:
    """Forces grow with each point's distance from TARGET; the arm is slow on the first
    segment (half the duration) and passes the later points evenly. Can fail a trial index
    (the motion), raise at one (a node lost for good) or be interrupted at one."""

    def __init__(self, fail=(), raise_at=None, duration=4.0):
        self.prepared = 0
        self.performed: list[tuple[int, object]] = []
        self.fail, self.raise_at, self.duration = set(fail), raise_at, duration

    def prepare(self):
        self.prepared += 1

    def times(self, n_points):
        return np.concatenate([[0.0], np.linspace(0.5, 1.0, n_points - 1)]) * self.duration

    def perform(self, path, trial_index):
        if trial_index == self.raise_at:
            raise RuntimeError("learning_server lost")
        self.performed.append((trial_index, path))
        if trial_index in self.fail:
            return TrialOutcome(False, False, message="force limit exceeded",
                                timing={"execute": 0.001})
        d = np.linalg.norm(path.positions - TARGET, axis=1)
        times = self.times(len(path))
        t = np.linspace(0.0, self.duration, N_R)
        forces = 2.0 + 300.0 * np.interp(t, times, d)
        return TrialOutcome(True, True, forces, self.duration, times,
                            timing={"execute": 0.002, "picture": 0.001, "restore": 0.001},
                            extra={"bias": {"force": [0.1, 0.0, -0.2], "torque": [0.0] * 3},
                                   "bag": f"bags/trial_{trial_index:04d}.bag"})


def lines(run_dir):
    return [json.loads(x) for x in (run_dir / "trials.jsonl").read_text().splitlines()]


def test_the_loop_runs_the_budget_and_remembers_every_trial_before_telling(tmp_path):
    memory = RunMemory(tmp_path / "run")
    learner = start_learner(memory, T, CONFIG, resume=False)
    cell = FakeCell(fail={5})
    seen = []
    loop = LearningLoop(learner, cell, memory, T, on_trial=lambda t, c: seen.append(t.index))
    reasons = loop.run()
    assert reasons == {"budget": 12}
    assert cell.prepared == 1
    assert [k for k, _ in cell.performed] == list(range(12)) == seen
    got = lines(tmp_path / "run")
    assert [x["trial"] for x in got] == list(range(12))
    assert [x["generation"] for x in got] == [k // 4 for k in range(12)]
    for (k, path), line in zip(cell.performed, got, strict=True):
        assert line["path"] == path.to_dict()
        assert line.get("bag") == (None if k == 5 else f"bags/trial_{k:04d}.bag")
        assert set(line["timing"]) >= {"ask", "execute", "score"}
    assert got[5]["score"] == scoring.FAILURE_SCORE and got[5]["message"]
    assert "bias" not in got[5] and got[4]["bias"]["force"] == [0.1, 0.0, -0.2]
    checkpoint = json.loads((tmp_path / "run" / "checkpoint.json").read_text())
    assert checkpoint["trials"] == 12
    assert from_state(checkpoint["learner"]).trials == 12
    assert (tmp_path / "run" / "best_path.yaml").exists()
    assert memory.read_trials()[4].extra["bag"] == "bags/trial_0004.bag"


def test_measured_waypoint_times_become_the_samples_the_mutation_uses():
    cell = FakeCell()
    outcome = cell.perform(T.initial_path, 0)
    result = trial_result(T.initial_path, outcome, "peak_mean_variance")
    # The samples of the measured times over the result's duration and its N_r forces: the
    # slow first segment puts waypoint 1 at half the samples.
    expected = scoring.waypoint_samples_from_times(cell.times(len(T.initial_path)),
                                                   cell.duration, N_R)
    np.testing.assert_array_equal(result.waypoint_samples, expected)
    assert expected[0] == 0 and abs(expected[1] - N_R // 2) <= 1 and expected[-1] == N_R - 1
    half = trial_result(T.initial_path, TrialOutcome(True, True, outcome.forces[::2],
                                                     outcome.duration, outcome.waypoint_times),
                        "squared")
    assert half.waypoint_samples[-1] == N_R // 2 - 1
    by_length = scoring.waypoint_samples_from_length(T.initial_path, N_R)
    assert not np.array_equal(result.waypoint_samples, by_length)
    measured = scoring.mutation_probabilities(T.initial_path, result.penalties,
                                              result.waypoint_samples)
    estimated = scoring.mutation_probabilities(T.initial_path, result.penalties)
    assert not np.allclose(measured, estimated)


def test_waypoint_samples_count_from_the_departure_to_the_arrival_the_forces_cover():
    # The server and the runner record the forces from the arm leaving the start to its
    # arrival at the last waypoint: a late departure and a settle after the arrival must not
    # shift the samples.
    cell = FakeCell()
    outcome = cell.perform(T.initial_path, 0)
    late = TrialOutcome(True, True, outcome.forces, cell.duration + 0.7,
                        outcome.waypoint_times + 0.3)
    result = trial_result(T.initial_path, late, "peak_mean_variance")
    on_time = trial_result(T.initial_path, outcome, "peak_mean_variance")
    np.testing.assert_array_equal(result.waypoint_samples, on_time.waypoint_samples)
    assert result.waypoint_samples[0] == 0 and result.waypoint_samples[-1] == N_R - 1


def test_a_failed_trial_scores_the_failure_value():
    times = np.linspace(0, 2, len(T.initial_path))
    missed = trial_result(T.initial_path, TrialOutcome(True, False, np.ones(N_R), 2.0, times,
                                                       message="not inserted"), "squared")
    assert missed.score == scoring.FAILURE_SCORE and missed.forces.size == N_R
    stopped = trial_result(T.initial_path, TrialOutcome(False, False, np.ones(N_R), 1.0, times,
                                                        message="force limit"), "squared")
    assert stopped.score == scoring.FAILURE_SCORE and stopped.forces.size == 0
    assert stopped.waypoint_samples is None


def test_waypoint_times_that_do_not_match_the_path_are_refused():
    outcome = TrialOutcome(True, True, np.ones(N_R), 2.0, np.array([0.0, 2.0]))
    with pytest.raises(ValueError, match="waypoint_times has 2 entries"):
        trial_result(T.initial_path, outcome, "squared")


def test_a_cell_that_cannot_go_on_loses_nothing_and_the_resumed_run_finishes(tmp_path):
    memory = RunMemory(tmp_path / "run")
    learner = start_learner(memory, T, CONFIG, resume=False)
    with pytest.raises(RuntimeError, match="learning_server lost"):
        LearningLoop(learner, FakeCell(raise_at=6), memory, T).run()
    assert len(lines(tmp_path / "run")) == 6
    asked_next = from_state(json.loads((tmp_path / "run" / "checkpoint.json")
                                       .read_text())["learner"]).ask()[0]

    memory = RunMemory(tmp_path / "run")
    learner = start_learner(memory, T, CONFIG, resume=True)
    cell = FakeCell()
    assert LearningLoop(learner, cell, memory, T).run() == {"budget": 12}
    assert cell.performed[0] == (6, asked_next)
    assert [x["trial"] for x in lines(tmp_path / "run")] == list(range(12))


def test_the_budget_is_decided_once_when_the_learner_is_built_or_restored(tmp_path):
    memory = RunMemory(tmp_path / "run")
    learner = start_learner(memory, T, CONFIG, resume=False, budget=4)
    loop = LearningLoop(learner, FakeCell(), memory, T)
    assert loop.budget == 4 and loop.run() == {"budget": 4}
    # Resumed without a budget: the run's own (4), nothing to do and nothing prepared.
    cell = FakeCell()
    again = LearningLoop(start_learner(RunMemory(tmp_path / "run"), T, CONFIG, resume=True),
                         cell, RunMemory(tmp_path / "run"), T)
    assert again.run() == {"budget": 4} and cell.prepared == 0
    # Resumed with a larger budget: four more trials.
    memory = RunMemory(tmp_path / "run")
    more = LearningLoop(start_learner(memory, T, CONFIG, resume=True, budget=8), cell, memory, T)
    assert more.run() == {"budget": 8} and len(lines(tmp_path / "run")) == 8
    with pytest.raises(ValueError, match="budget must be >= 0"):
        start_learner(memory, T, CONFIG, resume=True, budget=-1)


def test_resume_of_another_task_is_refused(tmp_path):
    memory = RunMemory(tmp_path / "run")
    LearningLoop(start_learner(memory, T, CONFIG, resume=False, budget=2), FakeCell(), memory,
                 T).run()
    other = task_from_dict({**TASK, "name": "other"})
    with pytest.raises(ValueError, match="differs from the task 'other'"):
        start_learner(RunMemory(tmp_path / "run"), other, CONFIG, resume=True)


def test_a_trial_cut_short_by_an_interruption_is_not_recorded(tmp_path):
    memory = RunMemory(tmp_path / "run")
    learner = start_learner(memory, T, CONFIG, resume=False)
    cell = FakeCell()
    stop = {"now": False}

    def on_trial(trial, clock):
        stop["now"] = trial.index == 2

    loop = LearningLoop(learner, cell, memory, T, on_trial=on_trial,
                        interrupted=lambda: stop["now"] or len(cell.performed) == 5)
    assert loop.run() == {"shutdown": True}
    assert len(lines(tmp_path / "run")) == 3 and learner.trials == 3
    stop["now"] = False
    assert loop.run() == {"shutdown": True}  # the fifth perform is interrupted
    assert len(cell.performed) == 5 and len(lines(tmp_path / "run")) == 4


def test_evaluation_reruns_the_initial_and_the_learned_path_outside_the_budget(tmp_path):
    memory = RunMemory(tmp_path / "run")
    learner = start_learner(memory, T, CONFIG, resume=False, budget=8)
    cell = FakeCell()
    loop = LearningLoop(learner, cell, memory, T)
    loop.run()
    told, best = learner.trials, learner.result.path
    records = loop.evaluate(2)
    assert [r.extra["role"] for r in records] == ["initial", "result"] * 2
    assert [k for k, _ in cell.performed[8:]] == [EVALUATION_INDEX + k for k in range(4)]
    assert all(np.array_equal(r.result.path.positions,
                              (T.initial_path if r.extra["role"] == "initial" else best).positions)
               for r in records)
    assert learner.trials == told and len(lines(tmp_path / "run")) == 8
    # Done already: nothing is performed again; a larger count performs only the rest.
    assert len(loop.evaluate(2)) == 4 and len(cell.performed) == 12
    assert len(loop.evaluate(3)) == 6 and len(cell.performed) == 14


def test_an_interrupted_evaluation_resumes_where_it_stopped(tmp_path):
    memory = RunMemory(tmp_path / "run")
    learner = start_learner(memory, T, CONFIG, resume=False, budget=4)
    cell = FakeCell()
    LearningLoop(learner, cell, memory, T).run()
    loop = LearningLoop(learner, cell, memory, T,
                        interrupted=lambda: len(cell.performed) == 7)
    assert len(loop.evaluate(2)) == 2  # the third run is cut short and not recorded
    memory = RunMemory(tmp_path / "run")
    learner = start_learner(memory, T, CONFIG, resume=True)
    again = LearningLoop(learner, cell, memory, T)
    records = again.evaluate(2)
    assert [r.trial for r in records] == [0, 1, 2, 3]
    assert [k for k, _ in cell.performed[-2:]] == [EVALUATION_INDEX + 2, EVALUATION_INDEX + 3]


def test_evaluation_runs_of_another_path_are_refused(tmp_path):
    memory = RunMemory(tmp_path / "run")
    learner = start_learner(memory, T, CONFIG, resume=False, budget=4)
    cell = FakeCell()
    loop = LearningLoop(learner, cell, memory, T)
    loop.run()
    first = loop.evaluate(1)[0]
    memory.evaluation_file.write_bytes(memory.evaluation_file.read_bytes().splitlines(True)[0])
    k = T.initial_path.mutable_indices[0]
    moved = T.initial_path.moved(k, T.initial_path.positions[k] + 0.001)
    other = trial_result(moved, cell.perform(moved, 9), "peak_mean_variance")
    memory.append_evaluation(other, "result", first.score_kind)
    with pytest.raises(ValueError, match="line 2 is a run of another path than the result"):
        loop.evaluate(1)
