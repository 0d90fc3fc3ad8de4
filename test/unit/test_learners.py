"""The thesis GA (and CMA-ES) behind ask/tell: mutation, P_i, elitism, failures, state."""

import json

import numpy as np
import pytest
from test_path import TASK

from harness_learning.learning import scoring
from harness_learning.learning.learners import (
    GeneticLearner,
    LearnerConfig,
    TrialResult,
    from_state,
    load_learner_config,
    make_learner,
)
from harness_learning.learning.learners.ga import Record
from harness_learning.tasks.path import task_from_dict

INITIAL = task_from_dict(TASK).initial_path
# the forces' optimum: the mutable points moved by (0, -10, +12) mm, the fixed ones in place
TARGET = INITIAL.positions + np.outer([wp.mutable for wp in INITIAL.waypoints], [0.0, -0.01, 0.012])


def synthetic_result(path, kind="squared", ok=True, noise=None):
    """Forces grow with each point's distance from TARGET, interpolated along 1000 samples."""
    d = np.linalg.norm(path.positions - TARGET, axis=1)
    forces = 2.0 + 300.0 * np.interp(np.linspace(0, len(path) - 1, 1000), np.arange(len(path)), d)
    if noise is not None:
        forces = forces + noise.normal(0.0, 0.2, forces.size)
    score, pen = scoring.trial_score(ok, ok, forces, kind)
    return TrialResult(path, ok, ok, forces if ok else [], score, pen, duration=2.0)


def run_generation(learner, **kw):
    paths = learner.ask()
    for p in paths:
        learner.tell([synthetic_result(p, **kw)])
    return paths


def differing_points(a, b):
    return [i for i in range(len(a)) if a.waypoints[i].position != b.waypoints[i].position]


def test_mutation_moves_only_mutable_points_and_stays_in_their_boxes():
    learner = GeneticLearner(INITIAL, LearnerConfig(step=0.02, seed=3))
    lower = np.array([wp.lower for wp in INITIAL.waypoints])
    upper = np.array([wp.upper for wp in INITIAL.waypoints])
    fixed = [i for i in range(len(INITIAL)) if i not in INITIAL.mutable_indices]
    for _ in range(30):
        elites = [r.path for r in learner.elites] or [INITIAL]
        paths = run_generation(learner)
        for child in paths:
            pos = child.positions
            np.testing.assert_array_equal(pos[fixed], INITIAL.positions[fixed])
            assert np.all(pos >= lower - 1e-12) and np.all(pos <= upper + 1e-12)
        for child in paths[len(elites):]:  # each child: one point moved from one parent
            assert any(len(differing_points(child, e)) == 1 for e in elites)


def test_waypoint_choice_follows_p_i():
    """Chi-square test of 7000 draws against P_i from the parent's penalties (fixed seed)."""
    learner = GeneticLearner(INITIAL, LearnerConfig(seed=11))
    samples = np.rint(np.arange(10) / 9 * 999).astype(int)
    pen = np.zeros(1000)
    weights = {1: 1.0, 2: 2.0, 3: 0.5, 4: 4.0, 5: 0.0, 6: 1.5, 7: 3.0}
    for i, w in weights.items():
        pen[samples[i]] = w
    parent = Record(INITIAL, [-1.0], True, pen, samples)
    expected = np.array([weights[i] for i in INITIAL.mutable_indices])
    expected = expected / expected.sum()
    np.testing.assert_allclose(scoring.mutation_probabilities(INITIAL, pen, samples), expected)
    n = 7000
    counts = np.zeros(len(INITIAL), dtype=int)
    for _ in range(n):
        (moved,) = differing_points(learner.make_child(parent), INITIAL)
        counts[moved] += 1
    observed = counts[list(INITIAL.mutable_indices)]
    assert observed[4] == 0  # P = 0 is never drawn
    nz = expected > 0
    chi2 = float(np.sum((observed[nz] - n * expected[nz]) ** 2 / (n * expected[nz])))
    assert chi2 < 22.46  # chi-square 0.999 quantile, 6 degrees of freedom
    # and the test has power: the uniform distribution is rejected
    uniform = np.full(nz.sum(), n / nz.sum())
    assert float(np.sum((observed[nz] - uniform) ** 2 / uniform)) > 100.0


def fixed_score_result(path, score, ok=True):
    forces = np.full(1000, 3.0)
    return TrialResult(path, ok, ok, forces if ok else [], score if ok else scoring.FAILURE_SCORE,
                       np.full(1000, 9.0) if ok else [])


def test_elitism_keeps_the_four_best_by_mean_score():
    learner = GeneticLearner(INITIAL, LearnerConfig(seed=1))
    gen0 = learner.ask()
    scores0 = [-50.0, -10.0, -30.0, -20.0, -60.0, -15.0, -40.0, -70.0]
    learner.tell([fixed_score_result(p, s) for p, s in zip(gen0, scores0, strict=True)])
    gen1 = learner.ask()
    assert gen1[:4] == [gen0[1], gen0[5], gen0[3], gen0[2]]  # -10, -15, -20, -30
    assert [r.mean_score for r in learner.elites] == [-10.0, -15.0, -20.0, -30.0]
    # re-executed: gen0[1] now averages (-10 - 50)/2 = -30, gen0[5] (-15 - 15)/2 = -15;
    # the children score -25, -100, -100, -12.
    scores1 = [-50.0, -15.0, -20.0, -30.0, -25.0, -100.0, -100.0, -12.0]
    learner.tell([fixed_score_result(p, s) for p, s in zip(gen1, scores1, strict=True)])
    assert [round(r.mean_score, 6) for r in learner.elites] == [-12.0, -15.0, -20.0, -25.0]
    assert learner.ask()[:4] == [gen1[7], gen0[5], gen0[3], gen1[4]]
    assert learner.result.path == gen1[7] and learner.result.runs == 1
    assert learner.best_history == [-10.0, -12.0]


def test_a_failed_path_never_becomes_a_parent():
    learner = GeneticLearner(INITIAL, LearnerConfig(seed=2))
    gen0 = learner.ask()
    ok = [False, True, False, False, True, False, False, False]
    # failed paths carry a tempting score; they must still not breed
    learner.tell([TrialResult(p, o, o, np.full(1000, 3.0), -1.0 if not o else -100.0 - k,
                              np.full(1000, 9.0)) for k, (p, o) in enumerate(zip(gen0, ok,
                                                                                 strict=True))])
    parents = [gen0[1], gen0[4]]
    assert [r.path for r in learner.elites] == parents
    gen1 = learner.ask()
    assert gen1[:2] == parents
    failed = [p for p, o in zip(gen0, ok, strict=True) if not o]
    for child in gen1[2:]:
        assert any(len(differing_points(child, p)) == 1 for p in parents)
        assert all(len(differing_points(child, f)) > 1 for f in failed)
    # an elite whose re-run fails is dropped even though its first run was the best
    learner.tell([fixed_score_result(gen1[0], 0, ok=False)])
    learner.tell([fixed_score_result(p, -500.0) for p in gen1[1:]])
    assert gen0[1] not in [r.path for r in learner.elites]


def test_nothing_succeeds_then_children_of_the_initial_path():
    learner = GeneticLearner(INITIAL, LearnerConfig(seed=4))
    run_generation(learner, ok=False)
    assert learner.elites == [] and learner.result is None
    gen1 = learner.ask()
    assert gen1[0] == INITIAL
    assert all(len(differing_points(c, INITIAL)) == 1 for c in gen1[1:])


@pytest.mark.parametrize("kind", ["ga", "cmaes", "bo", "random"])
def test_save_and_restore_reproduces_the_next_ask_exactly(kind):
    config = LearnerConfig(kind=kind, seed=5, score_kind="variance")
    a = make_learner(INITIAL, config)
    for _ in range(3):
        run_generation(a, kind="variance")
    paths = a.ask()
    a.tell([synthetic_result(paths[0], "variance"), synthetic_result(paths[1], "variance")])
    b = from_state(json.loads(json.dumps(a.state())))  # mid-generation
    assert b.ask() == a.ask() and len(b.ask()) == len(paths) - 2
    assert (b.generation, b.trials) == (a.generation, a.trials)
    for _ in range(4):  # and the future stays identical
        pa, pb = run_generation(a, kind="variance"), run_generation(b, kind="variance")
        assert pa == pb
    assert a.result == b.result
    assert a.state() == b.state() or kind == "cmaes"  # pycma's pickle holds timings


def test_random_search_draws_in_the_boxes_independently_of_the_results():
    a = make_learner(INITIAL, LearnerConfig(kind="random", seed=9))
    b = make_learner(INITIAL, LearnerConfig(kind="random", seed=9))
    lower = np.array([wp.lower for wp in INITIAL.waypoints])
    upper = np.array([wp.upper for wp in INITIAL.waypoints])
    for _ in range(3):
        pa = run_generation(a)
        pb = run_generation(b, ok=False)
        assert pa == pb
        for p in pa:
            assert np.all(p.positions >= lower - 1e-12) and np.all(p.positions <= upper + 1e-12)
    assert a.result.runs == 1 and b.result is None


@pytest.mark.parametrize(("kind", "reduction"), [("ga", 0.3), ("cmaes", 0.5)])
def test_learners_lower_the_synthetic_score_and_stop_on_budget(kind, reduction):
    learner = make_learner(INITIAL, LearnerConfig(kind=kind, budget=160, seed=0,
                                                  score_kind="squared",
                                                  saturation_generations=100))
    initial = synthetic_result(INITIAL).score
    while not learner.stop():
        run_generation(learner)
    assert learner.stop() == {"budget": 160}
    assert learner.trials == 160
    assert learner.result.mean_score > (1.0 - reduction) * initial  # |S| lowered enough


def test_tell_refuses_a_path_that_was_not_asked():
    learner = GeneticLearner(INITIAL, LearnerConfig())
    stranger = INITIAL.moved(2, np.asarray(INITIAL.waypoints[2].position) + 0.001)
    with pytest.raises(ValueError, match="not an open candidate of generation 0"):
        learner.tell([synthetic_result(stranger)])


def test_saturation_stops_the_learner():
    learner = GeneticLearner(INITIAL, LearnerConfig(saturation_generations=2,
                                                    saturation_epsilon=0.5, budget=1000))
    while not learner.stop():
        run_generation(learner)
    assert "saturation" in learner.stop() and learner.generation < 20


def test_config_file_and_validation(tmp_path):
    config = load_learner_config("config/learner.yaml", budget=40, seed=None)
    assert (config.kind, config.population, config.elite, config.budget) == ("bo", 8, 4, 40)
    (tmp_path / "bad.yaml").write_text("kind: ga\nelitism: 4\n")
    with pytest.raises(ValueError, match="bad.yaml: unknown key 'elitism'"):
        load_learner_config(tmp_path / "bad.yaml")
    with pytest.raises(ValueError, match="elite must be in 1..population-1 \\(7\\), got 8"):
        LearnerConfig(elite=8)
    with pytest.raises(ValueError, match="learner kind 'pso' unknown"):
        LearnerConfig(kind="pso")
    with pytest.raises(ValueError, match="score kind 'sum' unknown"):
        LearnerConfig(score_kind="sum")


def test_mutation_probabilities_follow_the_measured_waypoint_samples_when_speed_is_uneven():
    """A stalled stream: the arm is slow over the first half of the path (measured samples far from
    the constant-speed estimate); the GA's P_i must sum the penalties around the measured
    samples (DESIGN §9, computed here directly), not around the path-length estimate."""
    n_r = 1000
    measured = np.array([0, 160, 330, 500, 640, 760, 860, 930, 970, 999])
    estimate = scoring.waypoint_samples_from_length(INITIAL, n_r)
    assert np.abs(measured - estimate)[1:-1].max() > 200  # uneven speed
    weights = {1: 1.0, 2: 6.0, 3: 0.5, 4: 2.0, 5: 0.25, 6: 3.0, 7: 4.0}
    pen = np.full(n_r, 1e-3)
    for i, w in weights.items():
        pen[measured[i]] += w
    half = n_r // (2 * len(INITIAL))
    direct = np.array([pen[max(c - half, 0): c + half + 1].sum()
                       for c in measured[list(INITIAL.mutable_indices)]])
    direct /= direct.sum()
    # the initial path is told with the measured samples and is the best of its generation
    learner = GeneticLearner(INITIAL, LearnerConfig(seed=8))
    for p in learner.ask():
        if p == INITIAL:
            learner.tell([TrialResult(p, True, True, np.full(n_r, 3.0), -1.0, pen, measured)])
        else:
            learner.tell([fixed_score_result(p, -100.0)])
    elite = learner.elites[0]
    assert elite.path == INITIAL
    np.testing.assert_array_equal(elite.waypoint_samples, measured)
    p_measured = scoring.mutation_probabilities(INITIAL, elite.penalties, elite.waypoint_samples)
    np.testing.assert_allclose(p_measured, direct, rtol=1e-9)
    p_estimated = scoring.mutation_probabilities(INITIAL, elite.penalties, None)
    assert np.abs(p_estimated - direct).max() > 0.2
    # and the children the GA makes from that elite follow it
    n = 4000
    counts = np.zeros(len(INITIAL), dtype=int)
    for _ in range(n):
        (moved,) = differing_points(learner.make_child(elite), INITIAL)
        counts[moved] += 1
    observed = counts[list(INITIAL.mutable_indices)]
    chi2 = float(np.sum((observed - n * direct) ** 2 / (n * direct)))
    assert chi2 < 22.46  # chi-square 0.999 quantile, 6 degrees of freedom
    assert float(np.sum((observed - n * p_estimated) ** 2 / (n * p_estimated))) > 100.0
