"""The simulation runner's trials (harness_learning.sim.runner.Runner) are reproducible: the same
path from the same named state gives the same forces whatever ran before and whatever the clock
reads; with sensor noise, a trial's noise is fixed by its seed and is all that differs."""

from __future__ import annotations

import numpy as np
import pytest

from harness_learning.learning.scoring import force_score
from harness_learning.sim import World, load_board_config
from harness_learning.sim.runner import PACKAGE_ROOT, Runner, task_positions

TASK = "spc1"  # the first task: its start state needs no earlier task


def _world(noise: bool) -> World:
    return World(load_board_config(PACKAGE_ROOT / "config" / "board.yaml"), noise=noise)


def _other_paths(runner: Runner, count: int, seed: int = 3) -> list[np.ndarray]:
    """The task's initial path with each mutable waypoint moved to a random point of its box."""
    path = runner.task(TASK).initial_path
    rng = np.random.default_rng(seed)
    paths = []
    for _ in range(count):
        moved = path
        for i in path.mutable_indices:
            w = path.waypoints[i]
            moved = moved.moved(i, rng.uniform(w.lower, w.upper))
        paths.append(moved.positions)
    return paths


@pytest.fixture(scope="module")
def quiet() -> Runner:
    runner = Runner(_world(noise=False))
    runner.prepare(TASK)
    return runner


def test_a_trial_from_a_named_state_repeats_exactly_after_other_trials_and_clock_jumps(quiet):
    first = quiet.run_task(TASK)
    assert first.success, first.message
    for positions in _other_paths(quiet, 5):
        quiet.run_task(TASK, positions=positions)
    quiet.world.data.time += 1234.567  # the clock reads something else entirely
    again = quiet.run_task(TASK)
    assert again.success, again.message
    assert first.raw_forces.size == again.raw_forces.size > 1000
    np.testing.assert_allclose(again.raw_forces, first.raw_forces, rtol=0.0, atol=1e-9)
    kind = "peak_mean_variance"
    assert abs(force_score(again.forces, kind) - force_score(first.forces, kind)) <= 1e-9
    np.testing.assert_allclose(again.waypoint_times, first.waypoint_times, atol=1e-12)


def test_waypoint_times_are_measured_for_every_point_start_included(quiet):
    result = quiet.run_task(TASK)
    points = task_positions(quiet.task(TASK))
    times = result.waypoint_times
    assert times.shape == (len(points),)
    assert 0.0 <= times[0] < 0.05 and np.all(np.diff(times) > 0.0)
    assert times[-1] <= result.duration


def test_with_noise_a_trial_is_fixed_by_its_seed_and_only_the_sensor_noise_spreads(quiet):
    noisy = Runner(_world(noise=True))
    clean = quiet.run_task(TASK)
    seeded = noisy.run_task(TASK, noise_seed=11)
    for positions in _other_paths(noisy, 2, seed=5):
        noisy.run_task(TASK, positions=positions, noise_seed=99)
    assert np.array_equal(noisy.run_task(TASK, noise_seed=11).raw_forces, seeded.raw_forces)
    sensor = noisy.world.board.sensor
    d_sc = noisy.config.d_sc
    # contact force (DESIGN §6): F_x = tau_y / d_SC, F_y = -tau_x / d_SC, F_z = F_z
    sigma = float(np.sqrt(2 * (sensor.torque_noise / d_sc) ** 2 + sensor.force_noise ** 2))
    scores = []
    for seed in range(10):
        result = noisy.run_task(TASK, noise_seed=seed)
        assert result.success, result.message
        assert result.raw_forces.size == clean.raw_forces.size
        # the physics is the noise-free trial's: the samples differ by the sensor noise only
        delta = result.raw_forces - clean.raw_forces
        assert np.max(np.abs(delta)) < 6.0 * sigma
        assert 0.2 * sigma < np.std(delta) < 1.5 * sigma
        scores.append(force_score(result.forces, "peak_mean_variance"))
    assert len(set(scores)) == 10  # each seed its own noise


def test_a_cables_two_sub_paths_concatenated_run_as_one_goal_into_both_clips(quiet):
    whole = quiet.cable_path("spc1", "spc2")
    assert len(whole) == len(quiet.task("spc1").initial_path) + len(
        quiet.task("spc2").initial_path) - 1
    result = quiet.run_task("spc1", positions=whole.positions)
    assert result.success, result.message
    assert result.waypoint_times.shape == (len(whole),)
    quiet.world.release()
    quiet.world.step(quiet.world.joint_positions, n=300)
    assert quiet.world.cable_in_clip("spc", "clip1")
    assert quiet.world.cable_in_clip("spc", "clip2")
