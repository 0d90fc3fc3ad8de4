"""The model-based learner (kind "bo"): ask/tell round trip, exact resume, boxes and
fixed points, failures as constraints that shrink the region explored, best = mean of runs."""

import json

import numpy as np
import pytest
from test_learners import INITIAL, TARGET, differing_points, fixed_score_result, synthetic_result

from harness_learning.learning import scoring
from harness_learning.learning.learners import (
    LearnerConfig,
    TrialResult,
    TrustRegionLearner,
    from_state,
    load_learner_config,
    make_learner,
)
from harness_learning.learning.learners.bo import P_SAFE
from harness_learning.learning.learners.box import BoxSpace

SPACE = BoxSpace(INITIAL)


def bo(**kw):
    return make_learner(INITIAL, LearnerConfig(kind="bo", **{"seed": 0, **kw}))


def unsafe(path) -> bool:
    """Synthetic failure: waypoint 2 moved more than 4 mm towards −x (e.g. misses the clip)."""
    return path.waypoints[2].position[0] < INITIAL.waypoints[2].position[0] - 0.004


def trial(path, noise=None):
    return synthetic_result(path, ok=not unsafe(path), noise=noise)


def run_generation(learner, fn=trial):
    paths = learner.ask()
    for p in paths:
        learner.tell([fn(p)])
    return paths


def test_ask_tell_round_trip():
    learner = bo(batch=4, reruns=1)
    gen0 = learner.ask()
    assert len(gen0) == 4 and gen0[0] == INITIAL and learner.generation == 0
    assert all(len(differing_points(p, INITIAL)) >= 1 for p in gen0[1:])
    learner.tell([trial(gen0[2])])  # any order, partial
    assert learner.ask() == [gen0[0], gen0[1], gen0[3]] and learner.trials == 1
    with pytest.raises(ValueError, match="not an open candidate of generation 0"):
        learner.tell([trial(gen0[2])])
    learner.tell([trial(p) for p in (gen0[3], gen0[0], gen0[1])])
    assert learner.generation == 1 and learner.trials == 4 and len(learner.ask()) == 4
    assert learner.result is not None and learner.stop() == {}


def test_state_to_from_state_gives_identical_next_asks_and_future():
    a = bo(seed=5)
    for _ in range(4):
        run_generation(a)
    paths = a.ask()
    a.tell([trial(paths[0])])
    b = from_state(json.loads(json.dumps(a.state())))  # a checkpoint in mid-generation
    assert isinstance(b, TrustRegionLearner)
    assert b.ask() == a.ask() and len(b.ask()) == len(paths) - 1
    assert (b.generation, b.trials, b.length) == (a.generation, a.trials, a.length)
    for _ in range(4):
        assert run_generation(a) == run_generation(b)
    assert a.result == b.result and a.state() == b.state()


def test_candidates_stay_in_their_boxes_and_never_move_fixed_points():
    learner = bo(seed=2, trust_region=1.0, batch=6, reruns=2)  # the whole boxes
    lower = np.array([wp.lower for wp in INITIAL.waypoints])
    upper = np.array([wp.upper for wp in INITIAL.waypoints])
    fixed = [i for i in range(len(INITIAL)) if i not in SPACE.free]
    assert fixed == [0, 8, 9]
    moved_per_axis = np.zeros(3)
    for _ in range(12):
        for p in run_generation(learner):
            pos = p.positions
            np.testing.assert_array_equal(pos[fixed], INITIAL.positions[fixed])
            assert np.all(pos >= lower - 1e-12) and np.all(pos <= upper + 1e-12)
            moved_per_axis += np.abs(pos - INITIAL.positions).max(axis=0)
    assert np.all(moved_per_axis > 0.0)


def test_a_failed_generation_shrinks_the_trust_region_and_the_next_candidates_with_it():
    learner = bo(seed=3, batch=6, reruns=1)
    run_generation(learner, lambda p: synthetic_result(p))  # all succeed
    length = learner.length
    centre = SPACE.z(learner._centre().path)
    gen1 = learner.ask()
    spread1 = max(np.abs(SPACE.z(p) - centre).max() for p in gen1)
    assert spread1 > 0.5 * length
    learner.tell([fixed_score_result(p, 0.0, ok=p == gen1[0]) for p in gen1])  # new ones fail
    assert learner.length == pytest.approx(length / 2)
    assert learner.events[-1]["why"] == "5 of 6 trials failed"
    gen2 = learner.ask()
    new = [p for p in gen2 if all(p != r.path for r in learner.records)]
    assert len(new) >= 4
    assert max(np.abs(SPACE.z(p) - centre).max() for p in new) <= length / 2 + 1e-12


def test_failures_are_constraints_the_learner_then_avoids():
    """Over 64 trials on a task where a sixth of the boxes fails, the learner lowers |S| and
    fails few trials: failed trials are a constraint of its model, not only −10⁶."""
    learner = bo(seed=1, budget=64, saturation_generations=100, score_kind="squared",
                 trust_region=0.4)
    told = []
    while not learner.stop():
        for p in learner.ask():
            told.append(trial(p))
            learner.tell([told[-1]])
    failed = sum(not r.ok for r in told)
    assert learner.stop() == {"budget": 64} and len(told) == 64
    assert 0 < failed <= 6  # it did meet the constraint, and learnt to keep away from it
    assert learner.result.mean_score > 0.7 * synthetic_result(INITIAL).score
    assert not unsafe(learner.result.path)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_feasibility_model_keeps_new_candidates_away_from_where_trials_failed(seed):
    """Same history (24 trials, some of them failed), trust region widened to the whole boxes:
    of the points drawn for the next candidates, those the feasibility model admits
    (P(success) >= P_SAFE) lie in the failing half-space at most half as often as all drawn
    points do, and those it rejects more often than the admitted ones."""
    learner = bo(seed=seed, trust_region=1.0, batch=8)
    for _ in range(3):
        run_generation(learner)
    assert sum(not r.all_ok for r in learner.records) >= 2
    again = from_state(json.loads(json.dumps(learner.state())))
    again.length = 1.0
    centre = again._centre()
    points = again._trust_region_points(SPACE.z(centre.path), again._waypoint_weights(centre))
    x, ok, _ = again._observations()
    admitted = again._success_probability(x, ok, points) >= P_SAFE
    fails = np.array([unsafe(SPACE.path(z)) for z in points])
    assert 0.1 < admitted.mean() < 1.0 and fails.mean() >= 0.15
    assert fails[admitted].mean() <= 0.5 * fails.mean()
    assert fails[~admitted].mean() > fails[admitted].mean()


def _asks_with_the_worst_run_scaled(factor, generations=3):
    """The asks of generations 1..generations of a bo learner told synthetic results, the
    worst successful run of generation 0 told with its score × factor."""
    learner = bo(seed=6, batch=6, reruns=1)
    gen0 = learner.ask()
    results = [synthetic_result(p) for p in gen0]
    worst = min(range(len(results)), key=lambda k: results[k].score)
    results[worst] = fixed_score_result(gen0[worst], results[worst].score * factor)
    learner.tell(results)
    asks = []
    for _ in range(generations):
        asks.append(learner.ask())
        learner.tell([synthetic_result(p) for p in asks[-1]])
    return asks


def test_how_much_worse_the_worst_runs_were_does_not_move_the_score_model(monkeypatch):
    """Targets below their median are raised to it: a run 100× worse than the others changes
    nothing the learner asks next; with the raw −ln|S| as targets it does."""
    assert _asks_with_the_worst_run_scaled(100.0) == _asks_with_the_worst_run_scaled(1.0)
    monkeypatch.setattr("harness_learning.learning.learners.bo.score_targets", lambda y: y)
    assert _asks_with_the_worst_run_scaled(100.0) != _asks_with_the_worst_run_scaled(1.0)


def test_reported_best_is_the_mean_of_its_repeated_runs():
    learner = bo(seed=4, budget=40, saturation_generations=100)
    noise = np.random.default_rng(0)
    scores: dict[str, list[float]] = {}
    while not learner.stop():
        for p in learner.ask():
            r = trial(p, noise=noise)
            scores.setdefault(json.dumps(p.to_dict()), []).append(r.score)
            learner.tell([r])
    best = learner.result
    runs = scores[json.dumps(best.path.to_dict())]
    assert best.runs == len(runs) >= 2
    assert best.mean_score == pytest.approx(float(np.mean(runs)), rel=1e-12)
    # a path whose re-run failed is never reported, however good its other run was
    learner = bo(seed=4)
    gen0 = learner.ask()
    learner.tell([fixed_score_result(p, -1.0 if p == gen0[1] else -50.0) for p in gen0])
    assert learner.ask()[0] == gen0[1]  # the best single run is re-run first
    learner.tell([fixed_score_result(learner.ask()[0], 0.0, ok=False)])
    for p in learner.ask():
        learner.tell([fixed_score_result(p, -60.0)])
    assert learner.result.path != gen0[1] and learner.result.mean_score == -50.0


def test_a_learner_whose_trials_all_fail_keeps_searching_until_its_budget():
    learner = bo(seed=0, budget=30)
    while not learner.stop():
        run_generation(learner, lambda p: synthetic_result(p, ok=False))
    assert learner.stop() == {"budget": 30} and learner.result is None
    assert learner.length == pytest.approx(learner._length0 / 8)  # shrunk to its floor


def test_the_factory_and_the_config_file_know_the_learner(tmp_path):
    f = tmp_path / "learner.yaml"
    f.write_text("kind: bo\nbatch: 5\nreruns: 2\ntrust_region: 0.25\nbudget: 32\n")
    config = load_learner_config(f)
    learner = make_learner(INITIAL, config)
    assert isinstance(learner, TrustRegionLearner) and len(learner.ask()) == 5
    assert learner.length == 0.25


@pytest.mark.parametrize(("text", "message"), [
    ("kind: turbo\n", "learner kind 'turbo' unknown"),
    ("budget: -5\n", "learner budget must be >= 1 trial, got -5"),
    ("population: 1\nelite: 1\n", "learner population must be >= 2, got 1"),
    ("step: 0\n", "learner step must be > 0 m, got 0"),
    ("step: -0.01\n", "learner step must be > 0 m, got -0.01"),
    ("batch: 1\n", "learner batch must be >= 2, got 1"),
    ("reruns: 4\n", r"learner reruns must be in 1..batch-1 \(3\), got 4"),
    ("trust_region: 0\n", r"learner trust_region must be in \(0, 1\] \(share of a box\), got 0"),
    ("budget: ten\n", "learner budget must be an integer, got 'ten'"),
])
def test_bad_learner_config_is_refused_naming_the_key_and_the_value(tmp_path, text, message):
    f = tmp_path / "learner.yaml"
    f.write_text(text)
    with pytest.raises(ValueError, match=f"learner.yaml: {message}"):
        load_learner_config(f)


def test_a_long_bad_value_is_quoted_in_at_most_200_characters():
    with pytest.raises(ValueError) as error:
        LearnerConfig(kind="x" * 5000)
    assert len(str(error.value)) < 300 and "..." in str(error.value)


def test_the_score_model_lowers_the_synthetic_score_more_than_the_ga_at_equal_budget():
    results = {}
    for kind in ("ga", "bo"):
        learner = make_learner(INITIAL, LearnerConfig(kind=kind, budget=64, seed=0,
                                                      score_kind="squared",
                                                      saturation_generations=100))
        while not learner.stop():
            run_generation(learner, lambda p: synthetic_result(p))
        results[kind] = learner.result.mean_score
    assert results["bo"] > results["ga"]
    assert np.linalg.norm(TARGET) > 0 and scoring.FAILURE_SCORE < results["bo"]


def test_failed_result_with_a_tempting_score_counts_as_a_failure():
    learner = bo(seed=6)
    gen0 = learner.ask()
    tempting = TrialResult(gen0[1], True, False, np.full(1000, 3.0), -0.001, np.full(1000, 9.0))
    learner.tell([tempting] + [fixed_score_result(p, -50.0) for p in gen0 if p != gen0[1]])
    assert learner.result.path != gen0[1]
    assert gen0[1] not in learner.ask()


def test_the_checkpoint_stays_small_keeping_penalties_of_the_best_paths_only():
    learner = bo(seed=7, budget=64, saturation_generations=100)
    while not learner.stop():
        run_generation(learner)
    kept = [r for r in learner.records if r.penalties.size]
    assert len(learner.records) > 40 and len(kept) <= 8
    assert learner._centre() in kept
    assert len(json.dumps(learner.state())) < 400_000  # [characters]
