"""bench/learner_bench.py --resume without a world: which runs a file already holds (the run
key), the order of the jobs, the code fingerprint and the refusal of a file made with other
code, the seeds of each summary row."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("learner_bench", ROOT / "bench" / "learner_bench.py")
assert _spec is not None and _spec.loader is not None
bench = importlib.util.module_from_spec(_spec)
sys.modules["learner_bench"] = bench
_spec.loader.exec_module(bench)

TASKS = ["spc1", "spc2", "tpc1", "tpc2", "epc1", "epc2"]
LEARNERS = ["ga", "cmaes", "random", "bo"]
BASE = {"kind": "ga", "population": 8, "elite": 4, "step": 0.01,
        "score_kind": "peak_mean_variance", "saturation_epsilon": 0.01,
        "saturation_generations": 8, "budget": 240, "seed": 0, "batch": 4, "reruns": 1,
        "trust_region": 1.0}


def _jobs(seeds=(0, 1, 2, 3, 4), learners=LEARNERS, initials=("own", "perturbed"), budget=64):
    return bench.make_jobs(TASKS, list(initials), list(seeds), list(learners), BASE, budget)


def _run_of(job, reduction=0.5):
    """A run as learn() returns it and the JSON file holds it (after a round trip)."""
    run = {k: job[k] for k in (*bench.KEY_FIELDS, "config")}
    run |= {"s0": 100.0, "trials": job["budget"], "failed_share": 0.0, "wall_per_trial": 3.0,
            "learner_per_trial": 0.01, "curve": [1.0] * job["budget"], "told": [],
            "checkpoints": {str(c): {"reduction": reduction} for c in bench.CHECKPOINTS
                            if c <= job["budget"]}, "events": []}
    return json.loads(json.dumps(run))


def test_the_full_protocol_is_every_task_initial_seed_and_learner_once():
    jobs = _jobs()
    assert len(jobs) == 6 * 2 * 5 * 4
    assert len({bench.run_key(j) for j in jobs}) == len(jobs)
    # 64 trials and 3 re-runs at 16, 32 and 64 trials each: the issue's ~17 500 trials
    assert sum(j["budget"] + 3 * len(bench.CHECKPOINTS) for j in jobs) == 240 * 73


def test_a_file_s_runs_are_skipped_and_only_the_missing_ones_run():
    jobs = _jobs()
    done = [_run_of(j) for j in jobs[:37]]
    left = bench.pending(jobs, done)
    assert left == jobs[37:]
    assert bench.pending(jobs, [_run_of(j) for j in jobs]) == []
    assert bench.pending(jobs, []) == jobs


def test_a_run_with_other_settings_or_budget_is_another_run(monkeypatch):
    done = [_run_of(j) for j in _jobs()]
    assert len(bench.pending(_jobs(budget=32), done)) == len(done)
    monkeypatch.setitem(bench.LEARNERS, "bo", {**bench.LEARNERS["bo"], "trust_region": 0.5})
    left = bench.pending(_jobs(), done)
    assert {j["learner"] for j in left} == {"bo"} and len(left) == 6 * 2 * 5
    # budget and seed set with --set are fields of their own, not settings
    monkeypatch.setitem(bench.LEARNERS, "bo", {**bench.LEARNERS["bo"], "trust_region": 1.0,
                                               "budget": 64, "seed": 9})
    assert bench.pending(_jobs(), done) == []


def test_the_most_informative_jobs_come_first():
    jobs = _jobs(seeds=range(7))
    first = jobs[: 6 * 5 * 2]  # own initial paths, seeds 0..4, ga and bo, every task
    assert {(j["initial"], j["learner"]) for j in first} == {("own", "ga"), ("own", "bo")}
    assert {j["seed"] for j in first} == set(range(5)) and {j["task"] for j in first} == set(TASKS)
    # seed k of every task (ga, then bo) before seed k + 1 of any
    assert [(j["seed"], j["task"], j["learner"]) for j in first[:3]] == [
        (0, "spc1", "ga"), (0, "spc1", "bo"), (0, "spc2", "ga")]
    assert [j["seed"] for j in first] == sorted(j["seed"] for j in first)
    second = jobs[len(first): 2 * len(first)]
    assert {(j["initial"], j["learner"]) for j in second} == {("perturbed", "ga"),
                                                               ("perturbed", "bo")}
    assert {j["learner"] for j in jobs[2 * len(first): 4 * len(first)]} == {"cmaes", "random"}
    assert {j["seed"] for j in jobs[-6 * 2 * 4 * 2:]} == {5, 6}  # further seeds last


def _tree(root: Path) -> Path:
    for rel in ("src/harness_learning/sim/world.py",
                "src/harness_learning/learning/learners/bo.py",
                "src/harness_learning/learning/scoring.py", "config/board.yaml",
                "config/tasks/spc1.yaml", "src/core/force.cpp"):
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, root / rel)
    return root


def test_the_fingerprint_changes_with_the_code_not_with_comments_or_docstrings(tmp_path):
    root = _tree(tmp_path)
    before = bench.code_fingerprint(root)
    assert "src/harness_learning/sim/world.py" in before["files"]
    assert "config/tasks/spc1.yaml" in before["files"]
    world = root / "src/harness_learning/sim/world.py"
    text = world.read_text()
    world.write_text(text.replace('"""', '"""Another docstring line.\n', 1) + "\n# a comment\n")
    task = root / "config/tasks/spc1.yaml"
    task.write_text("# a comment\n" + task.read_text())
    core = root / "src/core/force.cpp"
    core.write_text("// a comment\n" + core.read_text() + "\n/* another */\n")
    (root / "src/harness_learning/sim/offline").mkdir()
    (root / "src/harness_learning/sim/offline/pool.py").write_text("X = 1\n")  # no trial's
    (root / "src/harness_learning/sim/__pycache__").mkdir()
    (root / "src/harness_learning/sim/__pycache__/world.cpython-311.pyc").write_bytes(b"\0")
    assert bench.code_fingerprint(root) == before
    world.write_text(text + "\nSETTLE = 2\n")
    after = bench.code_fingerprint(root)
    assert after["hash"] != before["hash"]
    assert [k for k in after["files"] if after["files"][k] != before["files"][k]] == [
        "src/harness_learning/sim/world.py"]


def test_resume_refuses_a_file_made_with_other_code_naming_the_files(tmp_path):
    root = _tree(tmp_path)
    code = bench.code_fingerprint(root)
    meta = {"code": code, "protocol": bench.PROTOCOL, "commit": "0123456789abcdef0123"}
    old = json.loads(json.dumps(meta))  # as the file holds it
    assert bench.check_resumable(old, code, bench.PROTOCOL, "f.json") == []  # same code
    bo = root / "src/harness_learning/learning/learners/bo.py"
    bo.write_text(bo.read_text() + "\nP_SAFE = 0.7\n")
    (root / "config/tasks/spc2.yaml").write_text("name: spc2\n")
    with pytest.raises(ValueError, match=r"f.json: made with other simulator/learner code "
                       r"\(commit 0123456789ab\): 2 file\(s\) differ: config/tasks/spc2.yaml "
                       r"\(new\), src/harness_learning/learning/learners/bo.py \(changed\)"):
        bench.check_resumable(old, bench.code_fingerprint(root), bench.PROTOCOL, "f.json")
    # --accept-code-change: a learner's code too (the caller then replays the learners' runs)
    changed = bench.check_resumable(old, bench.code_fingerprint(root), bench.PROTOCOL,
                                    "f.json", accept_change=True)
    assert bench.learner_changed(changed) and not bench.learner_changed(changed[:1])
    bo.write_text(bo.read_text().replace("\nP_SAFE = 0.7\n", ""))
    with pytest.raises(ValueError, match="--accept-code-change continues the file once"):
        bench.check_resumable(old, bench.code_fingerprint(root), bench.PROTOCOL, "f.json")
    assert bench.check_resumable(old, bench.code_fingerprint(root), bench.PROTOCOL, "f.json",
                                 accept_change=True) == ["config/tasks/spc2.yaml"]
    with pytest.raises(ValueError, match="holds no code fingerprint"):
        bench.check_resumable({"commit": "abc", "sim_dirty": ""}, code, bench.PROTOCOL, "f.json")
    with pytest.raises(ValueError, match=r"another bench protocol: reruns 3 \(now 5\)"):
        bench.check_resumable(old, code, {**bench.PROTOCOL, "reruns": 5}, "f.json")


def test_an_existing_file_is_continued_only_with_resume(tmp_path):
    code = bench.code_fingerprint()
    f = tmp_path / "bench.json"
    assert bench._earlier(str(f), True, code) == ({}, [])  # a first session with --resume
    jobs = _jobs()
    f.write_text(json.dumps({"code": code, "protocol": bench.PROTOCOL,
                             "runs": [_run_of(j) for j in jobs[:3]], "initial_paths": []}))
    with pytest.raises(SystemExit, match="holds 3 runs: pass --resume"):
        bench._earlier(str(f), False, code)
    old, changed = bench._earlier(str(f), True, code)
    assert bench.pending(jobs, old["runs"]) == jobs[3:] and changed == []
    with pytest.raises(SystemExit, match="other simulator/learner code"):
        bench._earlier(str(f), True, {"hash": "0" * 64, "files": {}})
    f.write_text("{not json")
    with pytest.raises(SystemExit, match="not a learner_bench JSON file"):
        bench._earlier(str(f), True, code)


def test_each_summary_row_says_over_how_many_seeds(capsys, monkeypatch):
    jobs = [j for j in _jobs() if j["task"] == "spc1" and j["initial"] == "own"]
    runs = [_run_of(j, reduction=0.1 * j["seed"]) for j in jobs
            if j["learner"] == "bo" or j["seed"] < 3]
    monkeypatch.setitem(bench.LEARNERS, "bo", {**bench.LEARNERS["bo"], "trust_region": 0.5})
    runs += [_run_of(j) for j in _jobs(seeds=[0]) if j["learner"] == "bo"
             and j["task"] == "spc1" and j["initial"] == "own"]
    rows = {r["learner"]: r for r in bench.summarise(runs)}
    assert set(rows) == {"ga", "cmaes", "random", "bo#1", "bo#2"}
    assert (rows["bo#1"]["seeds"], rows["bo#1"]["seed_list"]) == (5, [0, 1, 2, 3, 4])
    assert rows["bo#1"]["reduction_32"] == pytest.approx(0.2)  # median of 0, .1, .2, .3, .4
    assert (rows["ga"]["seeds"], rows["ga"]["seed_list"]) == (3, [0, 1, 2])
    assert rows["bo#2"]["seeds"] == 1 and rows["bo#2"]["settings"]["trust_region"] == 0.5
    bench.print_table(bench.summarise(runs))
    out = capsys.readouterr().out
    assert "seeds" in out.splitlines()[0] and "bo#2: budget 64" in out
    line = next(x for x in out.splitlines() if x.startswith("spc1   own       ga "))
    assert line.split()[3] == "3"


def test_an_accepted_code_change_re_runs_one_stored_initial_path_per_task():
    starts = [{"task": t, "initial": i, "seed": k, "score_kind": "peak_mean_variance",
               "path": {"p": [t, i, k]}, "tries": 0 if i == "own" else 2,
               "scores": [-100.0 - k, -101.0, -99.5]}
              for t in ("spc1", "tpc1") for i in ("perturbed", "own") for k in (3, 1)]
    jobs = bench.replay_jobs(starts)
    assert [(j["task"], j["initial"], j["seed"]) for j in jobs] == [("spc1", "own", 1),
                                                                    ("tpc1", "own", 1)]
    again = [dict(next(s for s in starts if bench.start_key(s) == bench.start_key(j)))
             for j in jobs]
    assert bench.replay_mismatch(starts, again) == ""
    again[1] = {**again[1], "scores": [-101.0, -101.5, -99.5]}  # one run changed
    assert bench.replay_mismatch(starts, again) == (
        "tpc1 own seed 1: scores [-101.0, -101.0, -99.5] stored, [-101.0, -101.5, -99.5] now")


def test_an_accepted_learner_change_re_runs_the_first_trials_of_one_run_per_learner():
    jobs = [j for j in _jobs(seeds=(1, 0)) if j["task"] == "spc1" and j["initial"] == "own"]
    runs = [_run_of(j) | {"told": [[-100.0 - k - j["seed"], True, ""] for k in range(64)]}
            for j in jobs]
    starts = [{"task": "spc1", "initial": "own", "seed": k, "score_kind": "peak_mean_variance",
               "path": {"p": k}, "tries": 0, "scores": [-100.0, -101.0, -99.5]} for k in (0, 1)]
    replays = bench.learner_replay_jobs(runs, starts)
    first = {}  # learner: the seed of its first run in file order
    for r in runs:
        first.setdefault(r["learner"], r["seed"])
    assert sorted(first) == sorted(LEARNERS)
    assert [(j["learner"], j["seed"], j["stop_after"]) for j in replays] == [
        (k, seed, bench.LEARNER_REPLAY_TRIALS) for k, seed in first.items()]
    assert replays[0]["path"] == {"p": runs[0]["seed"]}
    assert replays[0]["config"] == runs[0]["config"]
    again = [{**j, "told": next(r for r in runs if bench.run_key(r) == bench.run_key(j))
              ["told"][: j["stop_after"]]} for j in replays]
    assert bench.learner_replay_mismatch(runs, again) == ""
    random = next(j for j in again if j["learner"] == "random")
    random["told"][5] = [-106.5, True, ""]  # the random search asked another path
    assert bench.learner_replay_mismatch(runs, again) == (
        f"spc1 own seed {first['random']} random: trial 5 told "
        f"[{-105.0 - first['random']}, True, ''] stored, [-106.5, True, ''] now")


def test_replace_drops_only_the_named_learners_runs_so_that_they_run_again():
    jobs = _jobs()
    done = [_run_of(j) for j in jobs]
    kept, dropped = bench.drop_learner_runs(done, ["bo"])
    assert dropped == {"bo": 6 * 2 * 5} and {r["learner"] for r in kept} == {"ga", "cmaes",
                                                                              "random"}
    left = bench.pending(jobs, kept)
    assert {j["learner"] for j in left} == {"bo"} and len(left) == 6 * 2 * 5
    assert bench.drop_learner_runs(done, []) == (done, {})


def test_the_table_marks_a_learner_that_fails_more_trials_than_the_ga(capsys):
    jobs = [j for j in _jobs(seeds=[0, 1, 2], learners=["ga", "bo", "cmaes"], initials=["own"])
            if j["task"] in ("spc1", "tpc1")]
    shares = {("spc1", "ga"): 0.05, ("spc1", "bo"): 0.10, ("spc1", "cmaes"): 0.05,
              ("tpc1", "ga"): 0.05, ("tpc1", "bo"): 0.0, ("tpc1", "cmaes"): 0.0625}
    runs = [{**_run_of(j), "failed_share": shares[(j["task"], j["learner"])]} for j in jobs]
    bench.print_table(bench.summarise(runs))
    out = capsys.readouterr().out.splitlines()
    marked = {tuple(x.split()[:3]) for x in out if x.endswith("> ga's failed")}
    assert marked == {("spc1", "own", "bo"), ("tpc1", "own", "cmaes")}  # not: equal, fewer, ga
    line = next(x for x in out if x.startswith("spc1   own       bo "))
    assert "10.0%" in line  # the failed-trial share beside the reductions
