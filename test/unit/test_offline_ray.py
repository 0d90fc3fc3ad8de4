"""learn_offline --backend ray: the same trials as the process workers, on a local Ray with
2 CPUs started by the test; a killed Ray actor costs its trial only."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path as FsPath

import numpy as np
import pytest

from harness_learning.sim.offline.learn import CONFIG, main
from harness_learning.sim.offline.world_cell import (
    TrialJob,
    WorldSpec,
    setup_worker,
    trial_noise_seed,
    world_trial,
)
from harness_learning.tasks.path import load_task

ray = pytest.importorskip("ray")

ARGS = ["--task", "spc1", "--seed", "4", "--population", "2", "--elite", "1", "--learner", "ga",
        "--budget", "2", "--no-report", "--workers", "2"]
SAME = ("trial", "generation", "path", "success", "insertion", "forces", "score", "noise_seed")


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             object_store_memory=100 * 1024 * 1024)
    yield
    ray.shutdown()


def _trials(run_dir: FsPath) -> list[dict]:
    return [{k: json.loads(line)[k] for k in SAME}
            for line in (run_dir / "trials.jsonl").read_text().splitlines()]


def test_ray_backend_makes_the_process_workers_trials(tmp_path: FsPath, local_ray) -> None:
    assert main([*ARGS, "--backend", "ray", "--run-dir", str(tmp_path / "ray")]) == 0
    assert ray.is_initialized()  # the test's Ray, used and left running
    assert main([*ARGS, "--backend", "process", "--run-dir", str(tmp_path / "proc")]) == 0
    a, b = _trials(tmp_path / "ray"), _trials(tmp_path / "proc")
    assert len(a) == 2 and a == b


def test_a_killed_ray_actor_costs_its_trial_only(local_ray) -> None:
    from harness_learning.sim.offline.ray_pool import RayPool

    spec = WorldSpec(board_file=str(CONFIG / "board.yaml"), task="spc1")
    positions = load_task(CONFIG / "tasks" / "spc1.yaml").initial_path.positions
    jobs = [TrialJob(spec, positions, trial_noise_seed(6, k)) for k in range(2)]
    with RayPool(2, setup_worker, (spec,)) as pool:
        reference = pool.map(world_trial, jobs)
        os.kill(pool.pids()[0], signal.SIGKILL)  # dead before its next job: that job fails
        again = pool.map(world_trial, jobs)
        assert pool.deaths == 1
    for r, g in zip(reference, again, strict=True):
        assert r.success == g.success and r.extra["noise_seed"] == g.extra["noise_seed"]
        np.testing.assert_array_equal(r.forces, g.forces)
