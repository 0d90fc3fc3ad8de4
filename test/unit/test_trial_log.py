"""The supervisor's per-trial log lines, improvement and wall-clock laps."""

import time

import pytest

from harness_learning.learning.learners.base import LearnerResult, TrialResult
from harness_learning.learning.trial_log import (
    TrialClock,
    best_score,
    improvement_percent,
    progress_line,
    stop_line,
    trial_line,
)
from harness_learning.tasks.path import Path, Waypoint


def test_trial_line_reports_best_against_initial_as_improvement_5_8():
    line = trial_line(17, 120, 3, -171.0, -48.2, -171.0)
    # (|1/-48.2| - |1/-171|) / |1/-171| = 171/48.2 - 1 = 2.5477 -> 254.8 %
    assert line == "trial 17/120 gen 3 score -171.0 best -48.2 improvement 254.8 %"


def test_improvement_is_undefined_before_a_score_or_after_a_failed_initial_path():
    assert improvement_percent(None, -3.0) is None
    assert improvement_percent(-3.0, None) is None
    assert improvement_percent(-1.0e6, -3.0) is None
    assert trial_line(1, 8, 0, -1.0e6, None, -1.0e6).endswith("best n/a improvement n/a %")


def test_improvement_is_zero_for_the_initial_score_and_negative_when_worse():
    assert improvement_percent(-10.0, -10.0) == pytest.approx(0.0)
    assert improvement_percent(-10.0, -20.0) == pytest.approx(-50.0)


def test_progress_line_has_elapsed_rate_eta_and_overhead_share():
    clock = TrialClock()
    time.sleep(0.02)
    clock.lap("execute", own=False)
    line = progress_line(4, 10, 2, 30.0, clock)
    assert line.startswith("progress 4/10 (40 %): elapsed 0m30s, 15.0 s/trial, ETA 1m30s")
    assert "supervisor overhead" in line


def test_clock_separates_own_time_from_waiting():
    clock = TrialClock()
    time.sleep(0.03)
    clock.lap("execute", own=False)
    time.sleep(0.01)
    clock.lap("score")
    assert set(clock.laps) == {"execute", "score"}
    assert clock.laps["execute"] >= 0.03
    assert clock.own == pytest.approx(clock.laps["score"])
    assert clock.own < clock.total


def _result(score, ok=True):
    path = Path((Waypoint((0.4, 0.0, 0.1)), Waypoint((0.5, 0.0, 0.1))))
    return TrialResult(path=path, success=ok, insertion=ok, forces=[1.0] if ok else [],
                       score=score)


def test_best_is_the_learners_mean_else_the_best_successful_trial():
    results = [_result(-20.0), _result(-1.0e6, ok=False), _result(-12.0)]
    assert best_score(None, []) is None
    assert best_score(None, [results[1]]) is None
    assert best_score(None, results) == -12.0
    learned = LearnerResult(results[0].path, -15.0, 2, 1, 3)
    assert best_score(learned, results) == -15.0


def test_stop_line_says_why_learning_stopped_in_words():
    reasons = {"budget": 120,
               "saturation": {"epsilon": 0.01, "generations": 8, "best": -91.42205375730524}}
    assert stop_line(reasons) == ("budget of 120 trials used; saturated: the best score -91.42 "
                                  "changed by less than 1 % of |S| over 8 generations")
    assert stop_line({"shutdown": True}) == "shut down"
    assert stop_line({"restarts": 3}) == "restarts=3"
    assert stop_line({}) == "no reason given"
