"""Reports from a synthetic run directory: the fig. 6.5 PNGs and the Table 6.1-style table."""

import re
import subprocess
import sys
from pathlib import Path as FsPath

import matplotlib.image as mpimg
import numpy as np
import pytest
from test_learners import synthetic_result
from test_path import TASK

from harness_learning.learning import report
from harness_learning.learning.learners import GeneticLearner, LearnerConfig
from harness_learning.learning.memory import RunMemory
from harness_learning.tasks.path import task_from_dict

ROOT = FsPath(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    task = task_from_dict(TASK)
    m = RunMemory(tmp_path_factory.mktemp("run") / "spc1")
    m.start(task)
    learner = GeneticLearner(task.initial_path, LearnerConfig(budget=48, seed=0))
    rng = np.random.default_rng(0)
    k = 0
    while not learner.stop():
        for p in learner.ask():
            ok = k % 7 != 3  # some failures
            r = synthetic_result(p, "peak_mean_variance", ok=ok, noise=rng)
            r.timing = {"trial": 20.0}
            m.append_trial(r, learner.generation, "peak_mean_variance")
            learner.tell([r])
            k += 1
        m.save_checkpoint(learner.state())
    return m.run_dir


def test_report_writes_the_panels_and_the_table(run_dir, tmp_path):
    files = report.write_report(run_dir, tmp_path)
    assert [f.name for f in files] == ["scores.png", "forces.png", "paths.png", "fig_6_5.png",
                                       "report.md"]
    for f in files[:4]:
        img = mpimg.imread(f)
        assert img.shape[0] > 400 and img.shape[1] > 600
        assert img[..., :3].std() > 0.05  # something is drawn
    text = (tmp_path / "report.md").read_text()
    assert "Trials: 48 (41 successful, 7 failed) in 6 generations" in text
    assert "| path | runs | learning time | force peak [N] | mean [N] | variance [N²] | score |" \
        in text


def test_table_rows_hold_the_initial_and_best_paths_statistics(run_dir):
    trials = RunMemory(run_dir).read_trials()
    s = report.summarise(trials)
    assert s.initial.path == trials[0].result.path
    init_ok = [t.result for t in trials if t.result.path == s.initial.path and t.result.ok]
    f = init_ok[0].forces
    row = report.table(s).splitlines()[2]
    stats = np.mean([report.force_stats(r.forces) for r in init_ok], axis=0)
    assert row.startswith(f"| initial | {len(init_ok)}/")
    assert f"| {stats[0]:.3f} | {stats[1]:.3f} | {stats[2]:.3f} |" in row
    # chapter 6 score = −peak·mean·variance of the samples (DESIGN §8)
    assert init_ok[0].score == pytest.approx(-f.max() * f.mean() * f.var())
    best_row = report.table(s).splitlines()[3]
    assert best_row.startswith("| result |")
    assert s.best.mean_ok_score >= s.initial.mean_ok_score
    # learning time: from the first trial's start (20 s before its line) to the last line
    assert s.learning_time == pytest.approx(trials[-1].wall_time - trials[0].wall_time + 20.0)


def test_stage_improvement_chains_through_the_winners(tmp_path):
    """Two stages by hand: stage 0 initial −4 (I 0) and child −2 (I 100 %, the winner);
    stage 1 the winner re-runs at −2.5 (S_PS) and a child scores −2: I = 100·(0.5−0.4)/0.4
    + 100 = 125 %; the winner's re-run: 100."""
    task = task_from_dict(TASK)
    m = RunMemory(tmp_path / "run")
    m.start(task)
    p0 = task.initial_path
    p1 = p0.moved(2, [0.48, 0.18, 0.06])
    p2 = p1.moved(3, [0.49, 0.16, 0.07])
    for path, score, gen in ((p0, -4.0, 0), (p1, -2.0, 0), (p1, -2.5, 1), (p2, -2.0, 1)):
        r = synthetic_result(path, "squared")
        r.score = score
        m.append_trial(r, gen, "squared")
    values = [v for _, v in report.stage_improvements(m.read_trials())]
    np.testing.assert_allclose(values, [0.0, 100.0, 100.0, 125.0])


def test_report_command_line(run_dir, tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "nodes" / "report"), str(run_dir),
                          "--out", str(tmp_path)], capture_output=True, text=True, check=True)
    assert str(tmp_path / "fig_6_5.png") in out.stdout
    assert (tmp_path / "report.md").exists()


def test_report_of_an_empty_run_is_an_error(tmp_path):
    m = RunMemory(tmp_path / "empty")
    m.start(task_from_dict(TASK))
    with pytest.raises(ValueError, match="no finished trial"):
        report.write_report(m.run_dir)


def run_report(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "nodes" / "report"), *args],
                          capture_output=True, text=True)


@pytest.mark.parametrize("case, expected", [
    ("started", "has no trials yet: .*trials.jsonl is empty"),
    ("no_trials_file", "has no trials: no trials.jsonl in it"),
    ("missing", "no such run directory"),
])
def test_report_command_line_without_trials_says_so(tmp_path, case, expected):
    run_dir = tmp_path / case
    if case == "started":  # a run that started and executed nothing: task.yaml, empty log
        RunMemory(run_dir).start(task_from_dict(TASK))
        (run_dir / "trials.jsonl").touch()
    elif case == "no_trials_file":
        run_dir.mkdir()
    out = run_report(str(run_dir))
    assert out.returncode == 1
    assert re.search(f"^report: .*{run_dir}.*{expected}", out.stderr), out.stderr
    assert "Traceback" not in out.stderr and out.stdout == ""
    assert not (run_dir / "report.md").exists()


def test_report_command_line_names_a_bad_trial_line(tmp_path):
    tmp_path.joinpath("trials.jsonl").write_text('{"trial": 0\n')
    out = run_report(str(tmp_path))
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert "trials.jsonl: line 1" in out.stderr, out.stderr


def test_the_table_takes_its_rows_from_the_evaluation_runs_when_there_are_some(run_dir,
                                                                             tmp_path):
    import shutil

    copy = tmp_path / "spc1"
    shutil.copytree(run_dir, copy)
    m = RunMemory(copy)
    trials = m.read_trials()
    s = report.summarise(trials)
    rng = np.random.default_rng(1)
    for role, path in (("initial", s.initial.path), ("result", s.best.path)) * 3:
        m.append_evaluation(synthetic_result(path, "peak_mean_variance", noise=rng), role,
                            "peak_mean_variance")
    evaluated = report.summarise_run(m)
    assert evaluated.evaluated and not s.evaluated
    assert [len(evaluated.initial.records), len(evaluated.best.records)] == [3, 3]
    assert evaluated.best.path == s.best.path
    rows = report.table(evaluated).splitlines()
    assert rows[2].startswith("| initial | 3/3 |") and rows[3].startswith("| result | 3/3 |")
    evaluation_scores = [e.result.score for e in m.read_evaluations()[1::2]]
    assert evaluated.best.mean_ok_score == pytest.approx(np.mean(evaluation_scores))
    report.write_report(copy)
    assert "of the evaluation after learning" in (copy / "report.md").read_text()
