"""CMA-ES starts at the given path and keeps searching after a generation that failed
entirely."""

import json
import logging

import numpy as np
from test_learners import INITIAL, fixed_score_result, synthetic_result

from harness_learning.learning.learners import LearnerConfig, from_state, make_learner
from harness_learning.learning.learners.box import BoxSpace

FREE = [i for i in INITIAL.mutable_indices if INITIAL.waypoints[i].bound > 0.0]
assert FREE == list(BoxSpace(INITIAL).free)


def moved_initial(seed: int = 7, share: float = 0.6):
    """INITIAL with every mutable point moved by a random offset within share·bound of its box
    centre (the box stays where it was)."""
    rng = np.random.default_rng(seed)
    path = INITIAL
    for i in FREE:
        wp = INITIAL.waypoints[i]
        path = path.moved(i, np.asarray(wp.centre) + rng.uniform(-share, share, 3) * wp.bound)
    return path


def box_coordinates(path):
    return np.concatenate([(np.asarray(path.waypoints[i].position)
                            - np.asarray(path.waypoints[i].centre)) / path.waypoints[i].bound
                           for i in FREE])


def test_first_generation_is_centred_on_the_initial_path_not_on_the_box_centres():
    start = moved_initial()
    assert np.abs(box_coordinates(start)).max() > 0.3  # far from the centres
    learner = make_learner(start, LearnerConfig(kind="cmaes", population=400, elite=1,
                                                step=0.002, seed=3))
    np.testing.assert_allclose(learner._es.mean, box_coordinates(start), atol=1e-12)
    asked = np.array([p.positions for p in learner.ask()])  # (400, N_p, 3)
    mean = asked.mean(axis=0)
    sigma = 0.002  # [m] per coordinate
    np.testing.assert_allclose(mean, start.positions, atol=5 * sigma / np.sqrt(400))
    np.testing.assert_array_equal(asked[:, [0, len(start) - 1]],
                                  np.broadcast_to(start.positions[[0, -1]], (400, 2, 3)))


def test_an_all_failed_generation_restarts_around_the_initial_path_with_a_smaller_step(caplog):
    start = moved_initial(seed=2)
    learner = make_learner(start, LearnerConfig(kind="cmaes", seed=1, budget=200))
    sigma0 = learner._sigma
    with caplog.at_level(logging.WARNING, logger="harness_learning.learning.learners.cmaes"):
        for p in learner.ask():
            result = fixed_score_result(p, 0.0, ok=False)
            result.message = "force limit exceeded"
            learner.tell([result])
    assert learner.stop() == {}
    assert len(learner.ask()) == 8 and learner.generation == 1
    (restart,) = learner.restarts
    assert restart["generation"] == 0 and restart["trials"] == 8
    assert "all 8 candidates failed (force limit exceeded)" in restart["reason"]
    assert restart["from"] == "initial" and restart["sigma"] == sigma0 / 2
    assert "all 8 candidates failed" in caplog.text
    np.testing.assert_allclose(learner._es.mean, box_coordinates(start), atol=1e-12)
    assert learner._es.sigma == sigma0 / 2
    # the restart survives a checkpoint
    restored = from_state(json.loads(json.dumps(learner.state())))
    assert restored.restarts == learner.restarts and restored.ask() == learner.ask()


def test_an_all_failed_generation_after_a_success_restarts_from_the_best_path():
    learner = make_learner(INITIAL, LearnerConfig(kind="cmaes", seed=4, budget=200))
    gen0 = learner.ask()
    learner.tell([fixed_score_result(p, -10.0 - k) for k, p in enumerate(gen0)])
    best = gen0[0]
    assert learner.result.path == best
    for p in learner.ask():
        learner.tell([fixed_score_result(p, 0.0, ok=False)])
    assert learner.restarts[-1]["from"] == "best" and learner.stop() == {}
    np.testing.assert_allclose(learner._es.mean, box_coordinates(best), atol=1e-12)


def test_a_learner_whose_trials_all_fail_uses_its_whole_budget():
    learner = make_learner(INITIAL, LearnerConfig(kind="cmaes", seed=0, budget=50))
    while not learner.stop():
        for p in learner.ask():
            learner.tell([synthetic_result(p, ok=False)])
    assert learner.stop() == {"budget": 50} and learner.trials >= 50
    sigmas = [r["sigma"] for r in learner.restarts]
    assert len(sigmas) == 7 and sigmas == sorted(sigmas, reverse=True)
    assert min(sigmas) >= learner._sigma0 / 16
