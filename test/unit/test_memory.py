"""Run-directory memory: durable trial lines, atomic checkpoints, crash-tolerant resume."""

import json
import os

import numpy as np
import pytest
from test_learners import synthetic_result
from test_path import TASK

from harness_learning.learning import memory as mem
from harness_learning.learning.learners import GeneticLearner, LearnerConfig, from_state
from harness_learning.tasks.path import load_task, task_from_dict

T = task_from_dict(TASK)
CONFIG = LearnerConfig(seed=7, score_kind="peak_mean_variance")


def fresh():
    return GeneticLearner(T.initial_path, CONFIG)


def result(path):
    return synthetic_result(path, kind=CONFIG.score_kind)


def started(tmp_path):
    m = mem.RunMemory(tmp_path / "run")
    m.start(T)
    return m


def test_start_writes_the_task_and_refuses_a_directory_with_progress(tmp_path):
    m = started(tmp_path)
    assert m.task() == T
    m.append_trial(result(T.initial_path), 0, CONFIG.score_kind)
    with pytest.raises(FileExistsError, match="already holds trials"):
        mem.RunMemory(tmp_path / "run").start(T)
    mem.RunMemory(tmp_path / "run").start(T, overwrite=True)
    assert mem.RunMemory(tmp_path / "run").read_trials() == []


def test_a_trial_line_is_fsynced_before_append_returns(tmp_path, monkeypatch):
    m = started(tmp_path)
    synced = []
    real_fsync = os.fsync

    def spy(fd):
        synced.append(os.readlink(f"/proc/self/fd/{fd}"))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", spy)
    r = result(T.initial_path)
    assert m.append_trial(r, 0, CONFIG.score_kind) == 0
    assert synced == [str(m.trials_file)]
    line = json.loads(m.trials_file.read_text().splitlines()[0])
    assert (line["trial"], line["generation"], line["score"]) == (0, 0, r.score)
    assert line["forces"] == r.forces.tolist() and line["success"] and line["insertion"]
    again = mem.RunMemory(m.run_dir).read_trials()[0].result
    assert again.path == r.path and again.score == r.score
    np.testing.assert_allclose(again.penalties, r.penalties)  # recomputed from the forces


def test_checkpoint_is_replaced_atomically(tmp_path, monkeypatch):
    m = started(tmp_path)
    m.save_checkpoint({"kind": "ga", "n": 1})
    assert json.loads(m.checkpoint_file.read_text())["learner"] == {"kind": "ga", "n": 1}
    calls = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append("fsync"), real_fsync(fd)))

    def crash(src, dst):
        calls.append("replace")
        raise OSError("power cut")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError, match="power cut"):
        m.save_checkpoint({"kind": "ga", "n": 2})
    assert calls == ["fsync", "replace"]  # the new file is on disk before it is swapped in
    assert json.loads(m.checkpoint_file.read_text())["learner"] == {"kind": "ga", "n": 1}
    monkeypatch.setattr(os, "replace", real_replace)
    m.save_checkpoint({"kind": "ga", "n": 3})
    assert json.loads(m.checkpoint_file.read_text())["learner"] == {"kind": "ga", "n": 3}


def test_a_truncated_last_line_is_dropped_and_cut_from_the_file(tmp_path):
    m = started(tmp_path)
    for p in fresh().ask()[:3]:
        m.append_trial(result(p), 0, CONFIG.score_kind)
    raw = m.trials_file.read_bytes()
    last = raw[: -1].rfind(b"\n") + 1
    m.trials_file.write_bytes(raw[: last + (len(raw) - last) // 2])  # crash mid-write
    m2 = mem.RunMemory(m.run_dir)
    assert [r.trial for r in m2.read_trials()] == [0, 1]
    assert m2.trials_file.read_bytes() == raw[:last]
    assert m2.append_trial(result(fresh().ask()[2]), 0, CONFIG.score_kind) == 2
    assert [r.trial for r in mem.RunMemory(m.run_dir).read_trials()] == [0, 1, 2]


def test_a_bad_line_in_the_middle_is_an_error(tmp_path):
    m = started(tmp_path)
    for p in fresh().ask()[:2]:
        m.append_trial(result(p), 0, CONFIG.score_kind)
    lines = m.trials_file.read_text().splitlines()
    m.trials_file.write_text("\n".join([lines[0][:50], lines[1]]) + "\n")
    with pytest.raises(ValueError, match="line 1 is not a trial"):
        mem.RunMemory(m.run_dir).read_trials()


def test_checkpoint_ahead_of_the_trials_is_an_error(tmp_path):
    m = started(tmp_path)
    m.append_trial(result(T.initial_path), 0, CONFIG.score_kind)
    m.save_checkpoint(fresh().state())
    m.trials_file.write_text("")
    with pytest.raises(ValueError, match="checkpoint has seen 1 trials but .* holds only 0"):
        mem.RunMemory(m.run_dir).load()


def run(m, learner, n_trials, checkpoint_every_trial):
    """The supervisor's loop, stopped after n_trials trials of this call."""
    done = 0
    while done < n_trials and not learner.stop():
        for p in learner.ask():
            r = result(p)
            m.append_trial(r, learner.generation, CONFIG.score_kind)
            learner.tell([r])
            done += 1
            if checkpoint_every_trial:
                m.save_checkpoint(learner.state())
            if done == n_trials:
                return learner
        if not checkpoint_every_trial:
            m.save_checkpoint(learner.state())  # once per generation
    return learner


@pytest.mark.parametrize("checkpoint_every_trial", [True, False])
@pytest.mark.parametrize("crash_at", [1, 5, 8, 13, 21])
def test_resume_loses_nothing_and_repeats_nothing(tmp_path, checkpoint_every_trial, crash_at):
    reference = started(tmp_path / "ref")
    run(reference, fresh(), 40, checkpoint_every_trial)
    expected = [r.result.path for r in reference.read_trials()]

    m = started(tmp_path / "crashed")
    run(m, fresh(), crash_at, checkpoint_every_trial)  # the process dies after this trial
    if crash_at == 13:  # and in the middle of writing the next line
        with m.trials_file.open("a") as f:
            f.write('{"trial": 13, "generation": 1, "pa')
    resumed = mem.RunMemory(m.run_dir)
    learner = resumed.resume(fresh, from_state)
    assert learner.trials == crash_at
    run(resumed, learner, 40 - crash_at, checkpoint_every_trial)
    trials = mem.RunMemory(m.run_dir).read_trials()
    assert [r.trial for r in trials] == list(range(40))
    assert [r.result.path for r in trials] == expected
    assert learner.state() == run(started(tmp_path / "ref2"), fresh(), 40,
                                  checkpoint_every_trial).state()


def test_best_path_is_written_as_a_task_file(tmp_path):
    m = started(tmp_path)
    moved = T.initial_path.moved(3, [0.49, 0.16, 0.07])
    m.save_best(T, moved, -42.5)
    assert m.best_file.read_text().startswith("# best path of spc1: mean score -42.5\n")
    np.testing.assert_array_equal(load_task(m.best_file).initial_path.positions, moved.positions)
