"""The six hand-made initial paths (config/tasks) executed in the MuJoCo world by the runner.

One world runs the chain spc1 → spc2 → tpc1 → tpc2 → epc1 → epc2 once (module fixture); the
checks then restore the saved ``<task>_start`` / ``<task>_done`` states.
"""

from __future__ import annotations

import numpy as np
import pytest

from harness_learning import core, vision
from harness_learning.sim import World, load_board_config
from harness_learning.sim.runner import PACKAGE_ROOT, TASK_ORDER, Runner, task_positions

BOARD = PACKAGE_ROOT / "config" / "board.yaml"
SETTLE_STEPS = 300  # [steps of 1 ms] after release, before the cable is checked


def make_runner(seed: int = 0, noise: bool = True) -> Runner:
    return Runner(World(load_board_config(BOARD), seed=seed, noise=noise))


def picture(runner: Runner, task) -> np.ndarray:
    """Top frame with the fingers moved up and out of view (released first if holding)."""
    world = runner.world
    if world.grasped is not None:
        world.release()
    up = runner.tcp_position() + np.array([0.0, 0.0, 0.06])
    runner.move_free(np.array([up, task.picture_position]), task.orientation)
    return world.render_top()


def inserted_on_camera(static: np.ndarray, dynamic: np.ndarray, clip: str,
                       world: World) -> bool:
    cfg = vision.load_camera_config()
    mask = vision.binarize(static, dynamic, cfg.threshold, cfg.blur_kernel, cfg.blur_sigma)
    return vision.insertion_detected(mask, world.clip_region_px(clip, margin=0.025),
                                     cfg.opening_kernel, cfg.min_blob_area).inserted


@pytest.fixture(scope="module")
def chain():
    runner = make_runner()
    results, statics = {}, {}
    for name in TASK_ORDER:
        runner.prepare(name)
        statics[name] = runner.world.render_top()
        results[name] = runner.run_task(name)
        if not results[name].success:
            break  # the later tasks start from this one's _done state
    return runner, results, statics


def executed(chain, name: str):
    results = chain[1]
    assert name in results, f"{name} not reached: {list(results)[-1]} failed first"
    assert results[name].success, f"{name}: {results[name].message}"
    return results[name]


@pytest.mark.parametrize("name", TASK_ORDER)
def test_initial_path_inserts_its_cable_which_stays_after_release_and_the_camera_sees_it(
        chain, name):
    runner, _, statics = chain
    executed(chain, name)
    task = runner.task(name)
    runner.restore(f"{name}_done")
    assert runner.world.cable_in_clip(task.cable, task.clip)
    runner.world.release()
    runner.world.step(runner.world.joint_positions, n=SETTLE_STEPS)
    assert runner.world.cable_in_clip(task.cable, task.clip)
    if task.initial_state is not None and task.name.endswith("2"):
        assert runner.world.cable_in_clip(task.cable, "clip1"), "pulled out of clip1"
    assert inserted_on_camera(statics[name], picture(runner, task), task.clip, runner.world)


@pytest.mark.parametrize("name", TASK_ORDER)
def test_contact_force_along_each_initial_path_stays_between_half_a_newton_and_40_n(
        chain, name):
    forces = executed(chain, name).raw_forces
    assert 0.5 <= forces.mean() and forces.max() <= 40.0, (forces.mean(), forces.max())


def test_path_moved_3_cm_beside_the_clip_does_not_insert_and_the_camera_agrees(chain):
    runner, _, statics = chain
    task = runner.task("spc1")
    points = task_positions(task)
    points[1:, 0] -= 0.03  # away from clip1 across its channel (the channel runs along y)
    result = runner.run_task("spc1", positions=points)
    assert result.success, result.message
    assert not runner.world.cable_in_clip("spc", "clip1")
    assert not inserted_on_camera(statics["spc1"], picture(runner, task), "clip1", runner.world)


def test_pulling_past_the_cable_length_gives_a_force_peak_three_times_the_initial_one(chain):
    runner, results, _ = chain
    task = runner.task("spc1")
    points = np.vstack([task_positions(task), [[0.50, -0.15, 0.03]]])  # 0.39 m from its block
    pulled = runner.run_task("spc1", positions=points, force_limit=None)  # no safety stop
    assert pulled.raw_forces.max() >= 3.0 * results["spc1"].raw_forces.max()


def test_reset_restores_the_cable_positions_within_a_millimetre(chain):
    runner = chain[0]
    runner.prepare("spc1")
    before = {c: runner.world.cable_points(c) for c in ("spc", "tpc", "epc")}
    runner.run_task("spc1")
    runner.prepare("spc1")
    for cable, points in before.items():
        error = np.linalg.norm(runner.world.cable_points(cable) - points, axis=1).max()
        assert error <= 1e-3, (cable, error)


def score(seed: int, noise: bool) -> tuple[float, np.ndarray]:
    runner = make_runner(seed, noise)
    result = runner.run_task("spc1")
    assert result.success, result.message
    return core.score(result.forces, "peak_mean_variance"), result.forces


def test_noise_seeds_give_different_but_close_scores_and_no_noise_identical_ones():
    (s1, _), (s2, _) = score(1, True), score(2, True)
    assert s1 != s2 and abs(s1 - s2) <= 0.25 * max(abs(s1), abs(s2)), (s1, s2)
    (_, f1), (_, f2) = score(1, False), score(2, False)
    np.testing.assert_array_equal(f1, f2)
