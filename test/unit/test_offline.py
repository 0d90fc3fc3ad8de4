"""learn_offline on the real simulated world: worker-count independence, the run directory's
format (report and resume read it), a worker killed mid-trial costs only that trial."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path as FsPath

import numpy as np
import pytest

from harness_learning.learning import report
from harness_learning.learning.memory import RunMemory
from harness_learning.sim.offline import learn
from harness_learning.sim.offline.learn import CONFIG, main, make_pool
from harness_learning.sim.offline.pool import WorkerPool
from harness_learning.sim.offline.world_cell import (
    TrialJob,
    WorldSpec,
    setup_worker,
    trial_noise_seed,
    world_trial,
)
from harness_learning.tasks.path import load_task

# The shortest task, a generation of two candidates: four trials are two generations.
ARGS = ["--task", "spc1", "--seed", "3", "--population", "2", "--elite", "1", "--learner", "ga",
        "--no-report"]
SAME = ("trial", "generation", "score_kind", "path", "success", "insertion", "forces", "score",
        "waypoint_samples", "duration", "message", "noise_seed", "bias")


def _trials(run_dir: FsPath) -> list[dict]:
    lines = (run_dir / "trials.jsonl").read_text().splitlines()
    return [{k: json.loads(line)[k] for k in SAME} for line in lines]


def test_one_and_two_workers_make_the_same_trials_and_resume_continues(tmp_path: FsPath,
                                                                        capsys,
                                                                        monkeypatch) -> None:
    # The pool hands a job to whichever worker is ready; on a loaded machine one worker can
    # finish a trial before the other has built its world. Waiting for both makes the
    # two-process check below deterministic without changing what the loop does.
    def ready_pool(*args, **kwargs):
        pool = make_pool(*args, **kwargs)
        pool.wait_ready()
        return pool

    monkeypatch.setattr(learn, "make_pool", ready_pool)
    one, two = tmp_path / "one", tmp_path / "two"
    assert main([*ARGS, "--workers", "1", "--budget", "4", "--run-dir", str(one)]) == 0
    # Two workers, stopped after the first generation, then resumed to the same budget.
    assert main([*ARGS, "--workers", "2", "--budget", "2", "--run-dir", str(two)]) == 0
    assert main([*ARGS, "--workers", "2", "--budget", "4", "--run-dir", str(two),
                 "--resume"]) == 0
    a, b = _trials(one), _trials(two)
    assert len(a) == len(b) == 4
    assert [t["noise_seed"] for t in a] == [trial_noise_seed(3, k) for k in range(4)]
    assert [t["generation"] for t in a] == [0, 0, 1, 1]
    assert a == b  # same candidate paths, same scores, forces, noise, in the same order
    assert any(t["success"] for t in a)
    workers = {json.loads(line)["worker"] for line in
               (two / "trials.jsonl").read_text().splitlines()[:2]}
    assert len(workers) == 2  # the first generation really ran in two processes
    for run_dir in (one, two):  # the supervisor's format: task, checkpoint, best path
        memory = RunMemory(run_dir)
        assert memory.task().name == "spc1"
        assert memory.load().checkpoint_trials == 4
        assert load_task(run_dir / "best_path.yaml").name == "spc1"
    written = report.write_report(two)
    assert (two / "report.md") in written and "Trials: 4" in (two / "report.md").read_text()
    out = capsys.readouterr().out
    assert "progress 4/4 (100 %)" in out and "ETA" in out


def test_a_worker_killed_mid_trial_costs_that_trial_only() -> None:
    spec = WorldSpec(board_file=str(CONFIG / "board.yaml"), task="spc1")
    task = load_task(CONFIG / "tasks" / "spc1.yaml")
    positions = task.initial_path.positions
    jobs = [TrialJob(spec, positions, trial_noise_seed(5, k)) for k in range(3)]
    with WorkerPool(2, setup_worker, (spec,)) as pool:
        reference = pool.map(world_trial, jobs)
        killed: list[int] = []

        def kill_one() -> None:
            deadline = time.monotonic() + 300.0
            while not pool.busy_pids() and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(0.5)  # inside the trial (one takes seconds)
            busy = pool.busy_pids()
            if busy:
                os.kill(busy[0], signal.SIGKILL)
                killed.append(busy[0])

        killer = threading.Thread(target=kill_one)
        killer.start()
        again = pool.map(world_trial, jobs)
        killer.join()
        assert len(killed) == 1 and killed[0] not in pool.pids
        assert pool.deaths == 1
    for r, g in zip(reference, again, strict=True):  # the re-run trial is the same trial
        assert (r.success, r.insertion, r.extra["noise_seed"]) == (
            g.success, g.insertion, g.extra["noise_seed"])
        np.testing.assert_array_equal(r.forces, g.forces)
    assert reference[0].success


@pytest.mark.parametrize("argv, message", [
    (["--workers", "0"], "--workers must be >= 1"),
    (["--stop-after", "2"], "--stop-after is for --harness"),
    (["--board-override", "fingers.pad_frictoin*=1.3"], "pad_frictoin"),
])
def test_bad_arguments_are_refused_naming_them(tmp_path: FsPath, capsys, argv, message) -> None:
    code = main([*ARGS, "--budget", "2", "--run-dir", str(tmp_path / "r"), *argv])
    assert code == 1
    assert message in capsys.readouterr().err
    assert not (tmp_path / "r" / "trials.jsonl").exists() or not (
        tmp_path / "r" / "trials.jsonl").read_text()
