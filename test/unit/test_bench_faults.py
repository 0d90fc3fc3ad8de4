"""The benchmarks count the simulation faults they meet instead of averaging a diverged world.

learner_bench's trial function on a real world made to diverge (a 1e12 N push on one segment
of the SPC, in the motion or while the bundle settles after the release) fails the trial with
the fault's message and counts it (evaluate, the summary's "faults" column); sim_bench reads
the same message off the runner's result; offline_bench and sim_spread count the cell's
``simulation_faults`` / ``failure`` fields of trials.jsonl and of its path measurements.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path as FsPath
from types import ModuleType

import numpy as np
import pytest

from harness_learning.learning.learners import TrialResult
from harness_learning.learning.memory import SIMULATION_FAULT, FaultCount, RunMemory, fault_count

ROOT = FsPath(__file__).resolve().parents[2]
PUSH = 1e12  # [N] far beyond what a stable step can take: MuJoCo's qacc check fires
KIND = "peak_mean_variance"


def _bench(name: str) -> ModuleType:
    """bench/<name>.py as a module (the benchmarks are scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(f"{name}_under_test",
                                                  ROOT / "bench" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


learner_bench = _bench("learner_bench")
offline_bench = _bench("offline_bench")
sim_bench = _bench("sim_bench")


class Push:
    """Wraps the real World.step: in the first `runs` runs (a run starts at Runner.prepare),
    the `at_call`-th call of step pushes one segment of the SPC with PUSH for that call."""

    def __init__(self, runner, runs: int, at_call: int) -> None:
        self.world, self.left, self.at_call = runner.world, runs, at_call
        self.step, self.prepare = runner.world.step, runner.prepare
        self.calls = 0

    def __call__(self, q, n: int = 1) -> None:
        self.calls += 1
        if not (self.left and self.calls == self.at_call):
            self.step(q, n)
            return
        self.left -= 1
        self.world.data.xfrc_applied[self.world._cables["spc"][6], :3] = [0.0, 0.0, PUSH]
        try:
            self.step(q, n)
        finally:
            self.world.data.xfrc_applied[:] = 0.0

    def prepared(self, task: str) -> None:
        self.calls = 0
        self.prepare(task)


@pytest.fixture(scope="module")
def runner():
    """learner_bench's world, its spc1 start state built (later runs only restore it)."""
    r = learner_bench.runner()
    r.prepare("spc1")
    return r


@pytest.fixture
def push(runner, monkeypatch):
    """push(runs, at_call): the learner bench's world diverges in the next `runs` runs."""
    def install(runs: int, at_call: int) -> Push:
        p = Push(runner, runs, at_call)
        monkeypatch.setattr(runner.world, "step", p)
        monkeypatch.setattr(runner, "prepare", p.prepared)
        return p
    return install


def _path(runner):
    return runner.task("spc1").initial_path


def test_a_fault_in_the_motion_is_a_counted_failed_trial(runner, push) -> None:
    push(runs=1, at_call=50)
    faulted = learner_bench.run_trial("spc1", _path(runner), KIND, 7)
    assert learner_bench.is_fault(faulted.message) and not faulted.ok
    assert faulted.message.startswith("simulation fault: mjWARN_BADQACC")
    assert sim_bench.runner_faults(runner.run_task("spc1")) == 0  # the world re-armed
    push(runs=1, at_call=50)
    scores, faults = learner_bench.evaluate("spc1", _path(runner), KIND, 7)
    assert faults == 1 and scores[0] == min(scores) and len(scores) == learner_bench.RERUNS
    assert all(s > learner_bench.scoring.FAILURE_SCORE for s in scores[1:])


def test_a_fault_while_the_bundle_settles_fails_the_trial_not_the_bench(runner, push) -> None:
    counter = push(runs=0, at_call=0)
    clean = learner_bench.run_trial("spc1", _path(runner), KIND, 7)
    assert clean.ok
    settle_call = counter.calls  # the last call of a trial: _inserted's settling steps
    push(runs=1, at_call=settle_call)
    faulted = learner_bench.run_trial("spc1", _path(runner), KIND, 7)
    assert learner_bench.is_fault(faulted.message) and not faulted.ok and not faulted.insertion


def test_the_learner_summary_sums_faults_and_marks_uncounted_runs() -> None:
    def run(seed: int, **faults: int) -> dict:
        return {"task": "spc1", "initial": "own", "seed": seed, "learner": "ga",
                "settings": {}, "budget": 2, "score_kind": KIND, "failed_share": 0.5,
                "wall_per_trial": 1.0, "learner_per_trial": 0.01,
                "checkpoints": {"2": {"reduction": 0.1}}, **faults}
    counted = learner_bench.summarise([run(0, simulation_faults=2), run(1, simulation_faults=1)],
                                      [2])
    assert counted[0]["simulation_faults"] == 3
    mixed = learner_bench.summarise([run(0, simulation_faults=2), run(1)], [2])
    assert mixed[0]["simulation_faults"] is None and learner_bench.faults_cell(None) == "?"


def _result(ok: bool, message: str = "") -> TrialResult:
    forces = np.ones(4) if ok else np.zeros(0)
    return TrialResult(_path(learner_bench.runner()), ok, ok, forces, -1.0 if ok else -1e3,
                       np.zeros(0), None, 1.0, message, {})


def test_offline_bench_counts_the_cell_fields_of_runs_and_path_measurements(
        tmp_path: FsPath) -> None:
    extras = [{"simulation_faults": 2, "failure": SIMULATION_FAULT},
              {"simulation_faults": 1}, {}]
    assert fault_count(extras) == FaultCount(runs=3, trials=2, ended=1)
    memory = RunMemory(tmp_path / "run")
    memory.start(learner_bench.runner().task("spc1"))
    for extra in extras:
        ok = extra.get("failure") != SIMULATION_FAULT
        memory.append_trial(_result(ok, "" if ok else "simulation fault: x"), 0, KIND, extra)
    assert offline_bench.run_faults(tmp_path / "run") == FaultCount(3, 2, 1)
    assert offline_bench.run_faults(tmp_path / "none") == FaultCount()
    cache = tmp_path / "path_scores.json"
    cache.write_text(json.dumps([{"simulation_faults": vars(FaultCount(1, 1, 0))},
                                 {"simulation_faults": vars(FaultCount(2, 1, 1))}]))
    assert offline_bench.cache_faults(cache) == FaultCount(3, 2, 1)
    cache.write_text(json.dumps([{"simulation_faults": vars(FaultCount(1, 1, 0))}, {}]))
    assert offline_bench.cache_faults(cache) is None  # an entry measured before the count
