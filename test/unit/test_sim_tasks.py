"""The six hand-made initial paths (config/tasks) executed in the MuJoCo world by the runner.

The friction grasp of the thesis (ch. 2.4, 6): each bundle's sub-path 1 starts with the fingers
closed on it near its connector block and presses it into clip1; sub-path 2 goes on from there
(no re-grasp), the bundle sliding through the pads, and presses it into clip2. One world runs
the chain spc1 → spc2 → tpc1 → tpc2 → epc1 → epc2 once (module fixture), recording along each
path what the checks need; the checks then restore the saved ``<task>_start`` / ``_done``.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest
from sim_probe import ProbedWorld

from harness_learning import core
from harness_learning.sim import load_board_config
from harness_learning.sim.runner import PACKAGE_ROOT, TASK_ORDER, Runner, task_positions
from harness_learning.sim.tasks import TaskBoardError, check_task
from harness_learning.tasks import path as hl_path
from harness_learning.vision import clip_check

sys.path.insert(0, str(PACKAGE_ROOT / "bench"))
import sim_spread  # bench/sim_spread.py: the random box paths

BOARD = PACKAGE_ROOT / "config" / "board.yaml"
SETTLE_STEPS = 300  # [steps of 1 ms] after release, before the cable is checked
SCORE = "peak_mean_variance"


def make_runner(seed: int = 0, noise: bool = True) -> Runner:
    return Runner(ProbedWorld(load_board_config(BOARD), seed=seed, noise=noise))


def picture(runner: Runner, task) -> np.ndarray:
    """Top frame with the fingers moved up and out of view (released first if holding)."""
    world = runner.world
    if world.grasped is not None:
        world.release()
    up = runner.tcp_position() + np.array([0.0, 0.0, 0.06])
    runner.move_free(np.array([up, task.picture_position]), task.orientation)
    return world.render_top()


def inserted_on_camera(static: np.ndarray, dynamic: np.ndarray, clip: str, world) -> bool:
    cfg = clip_check.load_camera_config()
    mask = clip_check.binarize(static, dynamic, cfg.threshold, cfg.blur_kernel, cfg.blur_sigma)
    return clip_check.insertion_detected(mask, world.clip_region_px(clip, margin=0.025),
                                     cfg.opening_kernel, cfg.min_blob_area).inserted


@pytest.fixture(scope="module")
def chain():
    runner = make_runner(noise=False)
    results, statics, probes = {}, {}, {}
    for name in TASK_ORDER:
        runner.prepare(name)
        statics[name] = runner.world.render_top()
        runner.world.start_probe()
        results[name] = runner.run_task(name)
        probes[name] = runner.world.stop_probe()
        if not results[name].success:
            break  # the later tasks start from this one's _done state
    return runner, results, statics, probes


def executed(chain, name: str):
    results = chain[1]
    assert name in results, f"{name} not reached: {list(results)[-1]} failed first"
    assert results[name].success, f"{name}: {results[name].message}"
    return results[name]


@pytest.mark.parametrize("name", TASK_ORDER)
def test_initial_path_inserts_its_cable_which_stays_after_release_and_the_camera_sees_it(
        chain, name):
    runner, _, statics, _ = chain
    executed(chain, name)
    task = runner.task(name)
    runner.restore(f"{name}_done")
    assert runner.world.cable_in_clip(task.cable, task.clip)
    runner.world.release()
    runner.world.step(runner.world.joint_positions, n=SETTLE_STEPS)
    assert runner.world.cable_in_clip(task.cable, task.clip)
    if task.clip == "clip2":
        assert runner.world.cable_in_clip(task.cable, "clip1"), "pulled out of clip1"
    assert inserted_on_camera(statics[name], picture(runner, task), task.clip, runner.world)


@pytest.mark.parametrize("name", TASK_ORDER)
def test_initial_path_forces_are_of_the_thesis_order(chain, name):
    """Table 6.1's initial paths: mean 2.3–7.3 N, peaks 8.7–28.5 N (the board's bounds)."""
    forces = executed(chain, name).forces
    limit = chain[0].config.force_limit
    stats = (float(np.median(forces)), float(forces.mean()), float(forces.max()))
    assert stats[0] >= 1.0 and 1.5 <= stats[1] <= 10.0 and 5.0 <= stats[2] <= 45.0, stats
    assert stats[2] < limit


@pytest.mark.parametrize("name", TASK_ORDER)
def test_contacts_penetrate_under_a_millimetre_and_the_lips_deflect_and_close(chain, name):
    runner = chain[0]
    executed(chain, name)
    rows = chain[3][name]
    clips = list(runner.world.board.clips)
    task = runner.task(name)
    assert rows[:, 7].max() <= 0.001, rows[:, 7].max()  # [m] during the whole path
    assert rows[:, 8 + clips.index(task.clip)].max() > 0.004  # [m] the bundle opened the lips
    runner.restore(f"{name}_done")
    runner.world.release()
    runner.world.step(runner.world.joint_positions, n=SETTLE_STEPS)
    for clip in clips:
        assert runner.world.clip_deflection(clip) < 0.0005, clip  # closed over the bundles


def test_second_sub_paths_start_where_the_first_ended_holding_the_bundle(chain):
    runner = chain[0]
    for first, second in (("spc1", "spc2"), ("tpc1", "tpc2"), ("epc1", "epc2")):
        assert runner.task(second).start == runner.task(first).end
        runner.prepare(second)
        assert runner.world.grasped == runner.task(second).cable
        assert np.all(runner.world.pad_forces() > 1.0), second  # still squeezed: no re-grasp


def test_a_cable_s_two_sub_paths_concatenated_route_it_into_both_clips(chain):
    runner = chain[0]
    whole = runner.cable_path("spc1", "spc2")
    result = runner.run_task("spc1", positions=whole.positions)
    assert result.success, result.message
    runner.world.release()
    runner.world.step(runner.world.joint_positions, n=SETTLE_STEPS)
    assert runner.world.cable_in_clip("spc", "clip1")
    assert runner.world.cable_in_clip("spc", "clip2")


def test_path_moved_3_cm_beside_the_clip_does_not_insert_and_the_camera_agrees(chain):
    runner, _, statics, _ = chain
    task = runner.task("spc1")
    points = task_positions(task)
    points[1:, 0] -= 0.03  # away from clip1 across its channel (the channel runs along y)
    result = runner.run_task("spc1", positions=points)
    assert result.success, result.message
    assert not runner.world.cable_in_clip("spc", "clip1")
    assert not inserted_on_camera(statics["spc1"], picture(runner, task), "clip1", runner.world)


def test_reset_restores_the_cable_positions_within_a_millimetre(chain):
    runner = chain[0]
    runner.prepare("spc1")
    before = {c: runner.world.cable_points(c) for c in ("spc", "tpc", "epc")}
    runner.run_task("spc1")
    runner.prepare("spc1")
    for cable, points in before.items():
        error = np.linalg.norm(runner.world.cable_points(cable) - points, axis=1).max()
        assert error <= 1e-3, (cable, error)


def test_random_points_of_the_mutation_boxes_change_the_score(chain):
    """A problem worth learning, small version: 6 random box paths of tpc2 (seed 0) spread
    their |score| at least 2× (bench/sim_spread.py runs 20 per task, with failures)."""
    result = sim_spread.spread(chain[0], "tpc2", 6, seed=0)
    assert result["successful"] >= 2 and result["spread"] >= 2.0, result


# ---- tasks refused at load ----------------------------------------------------------------
def test_a_first_sub_path_starting_off_its_cable_is_refused_naming_start(chain):
    runner = chain[0]
    task = dataclasses.replace(runner.task("spc1"), start=(0.40, 0.14, 0.004))
    with pytest.raises(TaskBoardError, match=r"task 'spc1': start = \[0.4, 0.14, 0.004\]"):
        check_task(task, runner.world.board, runner.task)


def test_a_second_sub_path_not_starting_at_the_first_s_end_is_refused(chain):
    runner = chain[0]
    task = dataclasses.replace(runner.task("tpc2"), start=(0.50, 0.02, 0.03))
    with pytest.raises(TaskBoardError, match=r"start = \[0.5, 0.02, 0.03\] is not where "
                                             r"sub-path 'tpc1' ends"):
        check_task(task, runner.world.board, runner.task)
    for name in TASK_ORDER:  # the packaged ones fit
        check_task(runner.task(name), runner.world.board, runner.task)
    assert hl_path.concatenate([runner.task("tpc1").initial_path,
                                runner.task("tpc2").initial_path]).waypoints


def score(seed: int, noise: bool) -> tuple[float, np.ndarray]:
    runner = make_runner(seed, noise)
    result = runner.run_task("spc1")
    assert result.success, result.message
    return core.score(result.forces, SCORE), result.forces


def test_noise_seeds_give_different_but_close_scores_and_no_noise_identical_ones():
    (s1, _), (s2, _) = score(1, True), score(2, True)
    assert s1 != s2 and abs(s1 - s2) <= 0.25 * max(abs(s1), abs(s2)), (s1, s2)
    (_, f1), (_, f2) = score(1, False), score(2, False)
    np.testing.assert_array_equal(f1, f2)
