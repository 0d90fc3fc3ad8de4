"""Order of the unit tests: the longest files first.

scripts/run_tests.sh runs this directory on two pytest-xdist workers with `--dist loadfile`
(a file's tests stay on one worker, so a module fixture such as a MuJoCo world is built once).
Files are handed out in collection order; with the long ones first the short ones fill the gaps
at the end instead of one worker starting a two-minute file while the other has run out of
work. Only the order changes, never which tests run. The costs are wall seconds measured
serially at load ~5 (`pytest --durations`); a file not listed keeps its place after these.
"""

from __future__ import annotations

from pathlib import Path

import pytest

#: File name -> its tests' wall time [s], serial run at load ~5 (2 cores). A hint only.
COST = {
    "test_bench_quick.py": 300.0,  # every bench/*.py --quick, one after another (load 7)
    "test_offline_harness.py": 130.0,
    "test_readme.py": 110.0,
    "test_sim_tasks.py": 100.0,
    "test_sim_perturbed.py": 95.0,
    "test_sim_runner.py": 75.0,
    "test_executables.py": 60.0,
    "test_offline.py": 55.0,
    "test_alignment.py": 50.0,
    "test_offline_ray.py": 42.0,
    "test_learners_bo.py": 38.0,
    "test_sim_world.py": 30.0,
    "test_sim_grasp.py": 30.0,
    "test_harness.py": 21.0,
    "test_task_generation.py": 14.0,
    "test_offline_board.py": 15.0,
    "test_route_harness_board.py": 10.0,
}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Stable sort of the collected tests by their file's COST, largest first."""
    del config
    items.sort(key=lambda item: -COST.get(Path(str(item.fspath)).name, 0.0))
