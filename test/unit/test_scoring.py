"""Score functions, the failure gate, improvement (5.8, 6.1), saturation, P_i of a trial."""

import numpy as np
import pytest

from harness_learning.learning import scoring
from harness_learning.tasks.path import Path, Waypoint


def test_the_three_score_functions_against_hand_values():
    f = [1.0, 2.0, 3.0]  # mean 2, population variance 2/3, peak 3
    assert scoring.force_score(f, "squared") == pytest.approx(-14 / 3)
    assert scoring.force_score(f, "variance") == pytest.approx(-2 / 3)
    assert scoring.force_score(f, "peak_mean_variance") == pytest.approx(-3 * 2 * 2 / 3)
    np.testing.assert_allclose(scoring.penalties(f, "variance"), [1.0, 0.0, 1.0])


def test_unknown_score_kind_is_named():
    with pytest.raises(ValueError, match="score kind 'sum' unknown"):
        scoring.force_score([1.0], "sum")


@pytest.mark.parametrize(("success", "inserted"), [(False, True), (True, False), (False, False)])
def test_failed_motion_or_insertion_scores_minus_a_million(success, inserted):
    score, pen = scoring.trial_score(success, inserted, [1.0, 2.0], "squared")
    assert score == scoring.FAILURE_SCORE == -1.0e6
    assert pen.size == 0


def test_successful_trial_scores_its_forces():
    score, pen = scoring.trial_score(True, True, [1.0, 2.0, 3.0], "squared")
    assert score == pytest.approx(-14 / 3)
    np.testing.assert_allclose(pen, [1.0, 4.0, 9.0])


def test_improvement_5_8_against_hand_values():
    # |1/S| = 0.25, 0.5, 0.125 → I = 0, 1, -0.5 relative to the first.
    np.testing.assert_allclose(scoring.improvement([-4.0, -2.0, -8.0]), [0.0, 1.0, -0.5])


def test_stage_improvement_6_1_against_hand_values():
    np.testing.assert_allclose(scoring.stage_improvement([-4.0, -2.0, -8.0], -4.0, 10.0),
                               [10.0, 110.0, -40.0])
    # SPC1 initial score of Table 6.1 against itself, first stage.
    assert scoring.stage_improvement([-170.5], -170.5, 0.0)[0] == 0.0


def test_improvement_refuses_zero_scores():
    with pytest.raises(ValueError, match="score 0.0 at index 1 must be finite and non-zero"):
        scoring.improvement([-1.0, 0.0])


def test_saturation_needs_g_generations_of_little_improvement():
    assert not scoring.saturated([-100.0, -100.0], 0.01, 2)  # not enough generations yet
    assert scoring.saturated([-100.0, -99.5, -99.2], 0.01, 2)  # 0.8 % < 1 %
    assert not scoring.saturated([-100.0, -99.5, -98.9], 0.01, 2)  # 1.1 %
    assert not scoring.saturated([-200.0, -100.0, -99.9, -99.8], 0.01, 3)
    assert scoring.saturated([-200.0, -100.0, -99.9, -99.8], 0.01, 2)
    assert not scoring.saturated([scoring.FAILURE_SCORE] * 5, 0.01, 2)  # nothing learned yet


def test_saturation_validates_its_parameters():
    with pytest.raises(ValueError, match="generations must be >= 1, got 0"):
        scoring.saturated([-1.0], 0.01, 0)


def straight_path(n=10):
    inner = [0 < i < n - 1 for i in range(n)]
    wps = [Waypoint((0.4 + 0.01 * i, 0.0, 0.05), mutable=m, bound=0.02 if m else 0.0)
           for i, m in enumerate(inner)]
    return Path(tuple(wps))


def test_waypoint_samples_at_constant_speed_are_the_thesis_spacing():
    samples = scoring.waypoint_samples_from_length(straight_path(), 1000)
    np.testing.assert_array_equal(samples, np.rint(np.arange(10) / 9 * 999).astype(int))
    np.testing.assert_array_equal(scoring.waypoint_samples_from_times([0.0, 5.0, 10.0], 10.0, 1000),
                                  [0, 500, 999])


def test_mutation_probabilities_follow_the_penalties_near_each_waypoint():
    path = straight_path()
    samples = np.arange(10) * 100  # waypoint i passed at sample 100·i
    pen = np.zeros(1000)
    pen[295:306] = 1.0  # all force near waypoint 3 (half-width ⌊1000/20⌋ = 50)
    pen[700] = 3.0  # and some at waypoint 7
    p = scoring.mutation_probabilities(path, pen, samples)
    assert path.mutable_indices == (1, 2, 3, 4, 5, 6, 7, 8)
    np.testing.assert_allclose(p, [0, 0, 11 / 14, 0, 0, 0, 3 / 14, 0])


def test_mutation_probabilities_without_forces_are_uniform():
    path = straight_path()
    np.testing.assert_allclose(scoring.mutation_probabilities(path, np.zeros(0)), np.full(8, 1 / 8))
