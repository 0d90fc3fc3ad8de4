"""A trial the simulation ruins is never scored as the path's: the offline cell restores the
trial's start state and runs it once more; a second fault ends it as a failed trial of its own
category ("simulation fault" in trials.jsonl, counted by the report and by learn_offline),
never a force limit, an insertion failure or a success, and the next trial runs normally.

The fault is real: a fault injector around the real world pushes one segment of the bundle
with 1e12 N during the first physics steps of a run, and MuJoCo diverges.
"""

from __future__ import annotations

from pathlib import Path as FsPath

import numpy as np
import pytest

from harness_learning.learning import report
from harness_learning.learning.loop import trial_result
from harness_learning.learning.memory import SIMULATION_FAULT, RunMemory
from harness_learning.sim.offline import world_cell
from harness_learning.sim.offline.learn import CONFIG, fault_line
from harness_learning.sim.offline.world_cell import TrialJob, WorldSpec, setup_worker, world_trial
from harness_learning.tasks.path import load_task

SPEC = WorldSpec(board_file=str(CONFIG / "board.yaml"), task="spc1")
TASK = load_task(CONFIG / "tasks" / "spc1.yaml")
PUSH = 1e12  # [N] far beyond what a stable step can take: MuJoCo's qacc check fires


class FaultInjector:
    """Wraps the worker's real World.step: the first `runs` runs that reach step number
    `at_step` get a 1e12 N push on one segment of the SPC for that step."""

    def __init__(self, world, runs: int, at_step: int = 50) -> None:
        self.world, self.left, self.at_step = world, runs, at_step
        self.step = world.step
        self.calls = 0

    def __call__(self, q, n: int = 1) -> None:
        self.calls += 1
        if self.left and self.calls == self.at_step:
            self.left -= 1
            body = self.world._cables["spc"][6]
            self.world.data.xfrc_applied[body, :3] = [0.0, 0.0, PUSH]
            try:
                self.step(q, n)
            finally:
                self.world.data.xfrc_applied[:] = 0.0
            return
        self.step(q, n)

    def next_run(self) -> None:
        self.calls = 0


@pytest.fixture(scope="module")
def worker():
    setup_worker(SPEC)
    return world_cell._Worker.runner


def _job() -> TrialJob:
    return TrialJob(SPEC, TASK.initial_path.positions, noise_seed=7)


def _trial_with(worker, monkeypatch, runs: int):
    injector = FaultInjector(worker.world, runs)
    monkeypatch.setattr(worker.world, "step", injector)
    real_prepare = worker.prepare

    def prepare(task):  # each run starts counting its steps anew
        injector.next_run()
        return real_prepare(task)

    monkeypatch.setattr(worker, "prepare", prepare)
    try:
        return world_trial(_job())
    finally:
        monkeypatch.undo()


def test_a_fault_in_the_first_run_reruns_the_trial_from_its_start_state(worker, monkeypatch):
    clean = world_trial(_job())
    assert clean.success and clean.insertion
    once = _trial_with(worker, monkeypatch, runs=1)
    assert once.extra["simulation_faults"] == 1 and "failure" not in once.extra
    # The re-run is the same trial as one that never faulted: the same start state and seed.
    assert once.success and once.insertion
    np.testing.assert_array_equal(once.forces, clean.forces)


def test_a_second_fault_ends_the_trial_as_a_simulation_fault(worker, monkeypatch,
                                                               tmp_path: FsPath):
    twice = _trial_with(worker, monkeypatch, runs=2)
    assert not twice.success and not twice.insertion and twice.forces.size == 0
    assert twice.extra["failure"] == SIMULATION_FAULT and twice.extra["simulation_faults"] == 2
    assert twice.message.startswith("simulation fault: mjWARN_BADQACC at physics step")
    assert "force limit" not in twice.message and "not inserted" not in twice.message
    # The world was left in the start state: the next trial is a normal one.
    after = world_trial(_job())
    assert after.success and after.insertion and "simulation_faults" not in after.extra
    # Its line in trials.jsonl carries the category; the report and learn_offline count it.
    memory = RunMemory(tmp_path)
    memory.start(TASK)
    for outcome in (twice, after):
        result = trial_result(TASK.initial_path, outcome, "peak_mean_variance")
        memory.append_trial(result, 0, "peak_mean_variance", outcome.extra)
    lines = memory.read_trials()
    assert lines[0].extra["failure"] == SIMULATION_FAULT and not lines[0].result.ok
    assert report.summarise_run(memory).simulation_faults == (1, 1)
    assert fault_line(str(tmp_path)) == ("simulation faults: 1 trials re-run after one, "
                                         "1 ended by one")
