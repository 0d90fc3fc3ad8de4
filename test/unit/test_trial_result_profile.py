"""What a trial result says beyond its score: the force profile split by waypoint segment,
the failure's kind and where along the path it happened; older trial lines still load."""

import json

import numpy as np
import pytest
from test_learners import INITIAL, synthetic_result

from harness_learning import core
from harness_learning.execution.force_recording import ForceRecorder
from harness_learning.learning import scoring
from harness_learning.learning.learners import TrialResult
from harness_learning.learning.learners.base import (
    FORCE_LIMIT_TEXT,
    SegmentForces,
    failure_kind_of,
    path_fraction_at,
)
from harness_learning.learning.loop import TrialOutcome, trial_result


def fail_at(path, fraction, message=f"execute failed: {FORCE_LIMIT_TEXT}: 61 N > 60 N"):
    """A force-limit stop at `fraction` of the path's length (constant speed)."""
    return TrialResult(path, False, False, [], scoring.FAILURE_SCORE, message=message,
                       failure_time=fraction * path.length / path.speed)


def test_failure_kind_follows_success_insertion_and_the_force_recorders_words():
    recorder = ForceRecorder(0.1, 1.0, core)
    message = recorder.add(np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.0]))
    assert message is not None and FORCE_LIMIT_TEXT in message  # the words it looks for
    assert failure_kind_of(False, False, f"execute failed: {message} at t = 1.2 s") == \
        "force_limit"
    assert failure_kind_of(True, False, "not inserted in clip1") == "not_inserted"
    assert failure_kind_of(False, False, "execute failed: goal unreachable") == "other"
    assert failure_kind_of(True, True, "") == ""


def test_failure_time_gives_the_share_of_the_path_travelled():
    t = 0.25 * INITIAL.length / INITIAL.speed
    r = fail_at(INITIAL, 0.25)
    assert r.failure_kind == "force_limit"
    assert r.failure_time == pytest.approx(t)
    assert r.failure_fraction == pytest.approx(0.25)
    assert path_fraction_at(INITIAL, 10 * t) == 1.0


def test_segments_split_the_force_profile_at_the_waypoint_samples():
    forces = np.arange(10.0)
    path = INITIAL
    samples = np.array([0, 1, 2, 3, 3, 5, 6, 7, 8, 9])
    seg = SegmentForces.of(forces, samples)
    assert seg.counts.tolist() == [1, 1, 1, 0, 2, 1, 1, 1, 2]
    np.testing.assert_allclose(seg.mean, [0, 1, 2, 0, 3.5, 5, 6, 7, 8.5])
    np.testing.assert_allclose(seg.peak, [0, 1, 2, 0, 4, 5, 6, 7, 9])
    np.testing.assert_allclose(seg.rms[4], np.sqrt((9 + 16) / 2))
    r = TrialResult(path, True, True, forces, -1.0, waypoint_samples=samples)
    np.testing.assert_array_equal(r.segments.counts, seg.counts)


def test_the_loop_carries_the_cells_failure_time_into_the_result():
    stopped = trial_result(INITIAL, TrialOutcome(False, False, message="execute failed: "
                                                 f"{FORCE_LIMIT_TEXT}: 70 N > 60 N",
                                                 duration=1.5, failure_time=1.5), "squared")
    assert stopped.failure_kind == "force_limit" and stopped.failure_time == 1.5
    assert stopped.failure_fraction == pytest.approx(path_fraction_at(INITIAL, 1.5))
    ok = trial_result(INITIAL, TrialOutcome(True, True, np.ones(100), 2.0, failure_time=2.0),
                      "squared")
    assert ok.failure_kind == "" and ok.failure_time is None and ok.failure_fraction is None


def test_an_older_trial_line_without_the_new_fields_still_loads():
    ok = synthetic_result(INITIAL)
    line = ok.to_dict()
    for key in ("failure_kind", "failure_time", "failure_fraction"):
        line.pop(key)
    back = TrialResult.from_dict(line)
    assert back.failure_kind == "" and back.failure_time is None
    assert back.segments is not None and back.segments.counts.sum() == 1000
    old_failure = {**fail_at(INITIAL, 0.5).to_dict(), "failure_time": None}
    for key in ("failure_kind", "failure_fraction"):
        old_failure.pop(key)
    assert TrialResult.from_dict(old_failure).failure_kind == "force_limit"
    assert TrialResult.from_dict(json.loads(json.dumps(fail_at(INITIAL, 0.5).to_dict()))
                                 ).failure_fraction == pytest.approx(0.5)


