"""The force-profile learner (kind "profile") and what a trial result says beyond its score:
the force profile by segment, the failure's kind and where along the path it happened."""

import json

import numpy as np
import pytest
from test_learners import (
    INITIAL,
    TARGET,
    differing_points,
    fixed_score_result,
    synthetic_result,
)

from harness_learning.learning import scoring
from harness_learning.learning.learners import (
    LearnerConfig,
    ProfileLearner,
    TrialResult,
    from_state,
    make_learner,
)
from harness_learning.learning.learners.base import (
    FORCE_LIMIT_TEXT,
    SegmentForces,
)
from harness_learning.learning.learners.box import BoxSpace
from harness_learning.learning.learners.profile import (
    LEAD_SIGMAS,
    NOISE_FLOOR,
    composed_magnitude,
)

SPACE = BoxSpace(INITIAL)
FREE = SPACE.free  # path indices of the free waypoints (1..7 here)


def profile(**kw):
    return make_learner(INITIAL, LearnerConfig(kind="profile", **{"seed": 0, **kw}))


def fail_at(path, fraction, message=f"execute failed: {FORCE_LIMIT_TEXT}: 61 N > 60 N"):
    """A force-limit stop at `fraction` of the path's length (constant speed)."""
    return TrialResult(path, False, False, [], scoring.FAILURE_SCORE, message=message,
                       failure_time=fraction * path.length / path.speed)


def fraction_in_segment(path, k):
    """The length share of the middle of segment k of `path`."""
    seg = np.linalg.norm(np.diff(path.positions, axis=0), axis=1)
    ends = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    return 0.5 * (ends[k] + ends[k + 1])


def tell_all(learner, fn):
    paths = learner.ask()
    for p in paths:
        learner.tell([fn(p)])
    return paths


# --- the learner ------------------------------------------------------------------------

@pytest.mark.parametrize("kind", scoring.SCORE_KINDS)
def test_the_segment_statistics_compose_to_the_score(kind):
    rng = np.random.default_rng(4)
    forces = rng.uniform(0.0, 20.0, 1000)
    samples = np.sort(rng.integers(0, 1000, len(INITIAL)))
    samples[0] = 0
    seg = SegmentForces.of(forces, samples)
    got = composed_magnitude(kind, seg.counts / seg.counts.sum(), seg.mean, seg.rms ** 2,
                             seg.peak)
    assert got == pytest.approx(-scoring.force_score(forces, kind), rel=1e-9)


def test_generation_0_is_the_initial_path_alone_and_the_budget_is_used_exactly():
    learner = profile(budget=16, batch=4, reruns=1)
    assert learner.ask() == [INITIAL]
    sizes = []
    while not learner.stop():
        sizes.append(len(tell_all(learner, synthetic_result)))
    assert sizes[0] == 1 and all(s <= 4 for s in sizes) and learner.trials == 16


def test_a_failure_at_time_t_shrinks_only_the_regions_of_the_waypoints_before_t():
    learner = profile(trust_region=0.5, batch=4, reruns=1)
    tell_all(learner, synthetic_result)  # generation 0: the initial path
    k = 3  # fail in segment 3 (points 3 -> 4): waypoints 1..4 may be blamed, 5..7 not
    before = learner.lengths.copy()
    tell_all(learner, lambda p: fail_at(p, fraction_in_segment(p, k)))
    after = learner.lengths
    later = [m for m, i in enumerate(FREE) if i > k + 1]
    earlier = [m for m, i in enumerate(FREE) if i <= k + 1]
    np.testing.assert_array_equal(after[later], before[later])
    assert np.all(after[earlier] <= before[earlier]) and np.any(after[earlier] < before[earlier])
    assert learner.events[-1]["why"] == f"a trial failed in segment {k}"
    assert all(i <= k + 1 for i in learner.events[-1]["waypoints"])


def test_a_failure_is_blamed_on_the_waypoints_moved_before_it():
    learner = profile()
    assert learner.blamed(2, moved=[0, 5]) == [0]  # waypoint 1 moved before; 6 after
    assert learner.blamed(2, moved=[5, 6]) == [0, 1, 2]  # none moved before: all up to 3
    r = fail_at(INITIAL, fraction_in_segment(INITIAL, 5))
    assert learner.failed_segment(r) == 5
    not_inserted = TrialResult(INITIAL, True, False, [], scoring.FAILURE_SCORE,
                               message="not inserted in clip1", failure_time=2.0)
    assert learner.failed_segment(not_inserted) == len(INITIAL) - 2  # the last one


def test_the_success_model_keeps_away_from_what_failed_before_the_failure_only():
    learner = profile(trust_region=0.5)
    tell_all(learner, synthetic_result)  # generation 0: the initial path
    candidates = learner.ask()
    failed = candidates[0]
    for p in candidates:
        learner.tell([fail_at(p, fraction_in_segment(p, 1)) if p == failed
                      else synthetic_result(p)])
    z0, zf = SPACE.z(INITIAL), SPACE.z(failed)
    early = slice(0, 6)  # waypoints 1 and 2: the inputs of segment 1 (points 1 -> 2)
    assert not np.allclose(zf[early], z0[early])  # it moved something before the failure
    failed_early = z0.copy()
    failed_early[early] = zf[early]  # the failed path up to the stop, the centre after it
    failed_late = zf.copy()
    failed_late[early] = z0[early]  # the centre up to the stop, the failed path after it
    p = learner.success_probability(np.array([zf, failed_early, failed_late, z0]))
    assert p[0] < 0.5 and p[1] < 0.5  # what failed, whatever comes after it
    assert p[2] > 0.8 and p[3] > 0.8  # the waypoints after the failure are not to blame


def test_segment_weights_follow_the_force_profile():
    learner = profile()
    samples = np.rint(np.arange(len(INITIAL)) / (len(INITIAL) - 1) * 999).astype(int)
    forces = np.full(1000, 2.0)
    forces[samples[5]: samples[6]] = 40.0  # segment 5 (points 5 -> 6) carries the force
    score, pen = scoring.trial_score(True, True, forces, "peak_mean_variance")
    learner.tell([TrialResult(INITIAL, True, True, forces, score, pen,
                              waypoint_samples=samples)])
    centre = learner.records[0]
    w = learner.waypoint_weights(centre)
    masses = learner.segment_masses(centre)
    share = [masses[i - 1] + masses[i] for i in FREE]
    expected = 0.75 * np.array(share) / np.sum(share) + 0.25 / len(FREE)
    np.testing.assert_allclose(w, expected)
    assert {FREE[m] for m in np.argsort(w)[-2:]} == {5, 6}  # the ends of the loud segment
    counts = np.zeros(len(FREE))
    for p in learner.ask():
        for i in differing_points(p, INITIAL):
            counts[FREE.index(i)] += 1
    _, moved = learner._trust_region_points(SPACE.z(INITIAL), w)
    for which in moved:
        counts[which] += 1
    assert counts[FREE.index(5)] > counts[FREE.index(2)]
    assert counts[FREE.index(6)] > counts[FREE.index(1)]


def test_state_to_from_state_gives_identical_next_asks_and_future():
    rng = np.random.default_rng(2)

    def trial(p):
        if abs(SPACE.z(p)[3]) > 0.5:  # waypoint 2 far along x: a stop in segment 1
            return fail_at(p, fraction_in_segment(p, 1))
        return synthetic_result(p, kind="peak_mean_variance", noise=rng)

    a = profile(seed=5, trust_region=1.0, budget=24)
    while a.trials < 10:
        a.tell([trial(a.ask()[0])])
        b = from_state(json.loads(json.dumps(a.state())))
        assert isinstance(b, ProfileLearner)
        assert b.ask() == a.ask() and b.state() == a.state()
    tail_a, tail_b = [], []
    for learner, tail in ((a, tail_a), (b, tail_b)):
        results = np.random.default_rng(9)
        while not learner.stop():
            p = learner.ask()[0]
            tail.append(p)
            noisy = synthetic_result(p, kind="peak_mean_variance", noise=results)
            learner.tell([trial(p) if abs(SPACE.z(p)[3]) > 0.5 else noisy])
    assert tail_a == tail_b and a.state() == b.state()
    assert any(not run.ok for rec in a.records for run in rec.runs)  # resumed past failures


def test_candidates_stay_in_their_boxes_and_fixed_points_never_move():
    learner = profile(trust_region=1.0, budget=30, seed=7)
    lower = np.array([wp.lower for wp in INITIAL.waypoints])
    upper = np.array([wp.upper for wp in INITIAL.waypoints])
    fixed = [i for i in range(len(INITIAL)) if i not in FREE]
    assert 8 in fixed  # the imposed, non-mutable point
    while not learner.stop():
        for p in tell_all(learner, synthetic_result):
            pos = p.positions
            np.testing.assert_array_equal(pos[fixed], INITIAL.positions[fixed])
            assert np.all(pos >= lower - 1e-12) and np.all(pos <= upper + 1e-12)


def test_the_learner_lowers_the_synthetic_score_within_its_budget():
    learner = profile(budget=16, trust_region=0.5, seed=1)
    while not learner.stop():
        tell_all(learner, lambda p: synthetic_result(p, kind="peak_mean_variance"))
    first = synthetic_result(INITIAL, kind="peak_mean_variance").score
    assert learner.result.mean_score > first  # |S| lower than the initial path's
    assert np.linalg.norm(learner.result.path.positions - TARGET) < \
        np.linalg.norm(INITIAL.positions - TARGET)


def test_a_single_run_is_reported_only_when_the_noise_cannot_explain_its_lead():
    learner = profile(batch=4, reruns=1)
    learner.tell([fixed_score_result(INITIAL, -100.0)])  # generation 0
    gen1 = learner.ask()
    assert len(gen1) == 4  # no re-run: the initial path is the only path run
    for p, s in zip(gen1, (-99.5, -120.0, -130.0, -140.0), strict=True):
        learner.tell([fixed_score_result(p, s)])
    # nothing run twice yet: the noise is unknown, the best single run is re-run
    assert learner.noise() == np.inf and learner.ask()[0] == gen1[0]
    gen2 = learner.ask()
    learner.tell([fixed_score_result(gen2[0], -99.7)])  # σ of ln|S| ~0.14 % -> NOISE_FLOOR
    assert learner.noise() == pytest.approx(NOISE_FLOOR)
    small, big = gen2[1], gen2[2]
    learner.tell([fixed_score_result(small, -99.6 * (1 - LEAD_SIGMAS * NOISE_FLOOR / 2)),
                  fixed_score_result(big, -99.6 * (1 - 2 * LEAD_SIGMAS * NOISE_FLOOR)),
                  fixed_score_result(gen2[3], -150.0)])
    by_path = {r.path: r for r in learner.records}
    assert not learner.confirmed(by_path[small]) and learner.confirmed(by_path[big])
    assert learner.result.path == big and learner.result.runs == 1
    assert small not in learner.ask() and big not in learner.ask()  # big: confirmed; small:
    # it does not beat the reported best


def test_the_loop_checkpoints_it_after_every_tell_and_a_resume_asks_what_it_would(tmp_path):
    from test_learning_loop import FakeCell, T

    from harness_learning.learning.loop import LearningLoop, start_learner
    from harness_learning.learning.memory import RunMemory

    config = LearnerConfig(kind="profile", batch=4, reruns=1, trust_region=0.5, seed=3,
                           budget=14)
    checkpoint = tmp_path / "run" / "checkpoint.json"
    seen = []

    def on_trial(trial, clock):
        saved = json.loads(checkpoint.read_text())
        seen.append((trial.index, saved["trials"], saved["learner"]["trials"]))

    memory = RunMemory(tmp_path / "run")
    loop = LearningLoop(start_learner(memory, T, config, resume=False),
                        FakeCell(fail=(3,), raise_at=9), memory, T)
    loop.on_trial = on_trial
    with pytest.raises(RuntimeError, match="learning_server lost"):
        loop.run()
    assert seen == [(i, i + 1, i + 1) for i in range(9)]  # saved before the next trial
    saved = from_state(json.loads(checkpoint.read_text())["learner"])
    assert isinstance(saved, ProfileLearner)
    assert any(not run.ok for rec in saved.records for run in rec.runs)
    asked_next = saved.ask()[0]

    memory = RunMemory(tmp_path / "run")
    cell = FakeCell()
    assert LearningLoop(start_learner(memory, T, config, resume=True), cell, memory,
                        T).run() == {"budget": 14}
    assert cell.performed[0] == (9, asked_next)
