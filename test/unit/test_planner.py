"""The transit planner through Python: the board scene, planning around obstacles, failures
with their messages, reproducibility, goal resolution and the transit time-parametrisation."""

from __future__ import annotations

import itertools
import math
import time

import mujoco
import numpy as np
import pytest

from harness_learning import core
from harness_learning.board import scene
from harness_learning.execution.validation import GoalError
from harness_learning.robot.config import default_robot_config
from harness_learning.robot.description import panda_kinematics, urdf_xml
from harness_learning.robot.transit import (
    TransitConfig,
    TransitGoal,
    make_planner,
    plan_transit,
    pose_matrix,
    resolve_goal,
    time_parametrize,
)
from harness_learning.sim.config import load_board_config
from harness_learning.sim.model import build_mjcf

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def ready(q1: float = 0.0) -> np.ndarray:
    q = READY.copy()
    q[0] = q1
    return q


@pytest.fixture(scope="module")
def urdf() -> str:
    return urdf_xml()


@pytest.fixture(scope="module")
def board():
    return load_board_config(scene.default_board_yaml())


@pytest.fixture(scope="module")
def config() -> TransitConfig:
    return default_robot_config().planner


@pytest.fixture(scope="module")
def kin():
    return panda_kinematics()


def post_scene(urdf: str):
    """Table plus a 1.2 m post where the hand passes when joint 1 swings the ready pose."""
    boxes = [scene.SceneBox("table", (0.3, 0.0, -0.05), (1.0, 1.0, 0.05)),
             scene.SceneBox("post", (0.33, 0.0, 0.6), (0.03, 0.03, 0.6))]
    return scene.collision_model(urdf, boxes)


def dense_clearance(model, path: np.ndarray, step: float = 0.002) -> float:
    best = model.clearance(path[0])
    for a, b in itertools.pairwise(path):
        n = max(1, math.ceil(np.linalg.norm(b - a) / step))
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            best = min(best, model.clearance(a + s * (b - a)))
    return best


def test_scene_has_the_table_every_connector_block_and_every_clip(board):
    names = {b.name for b in scene.scene_boxes(board)}
    assert names == {"table"} | {f"connector_{c}" for c in board.cables} | set(board.clips)


def test_scene_boxes_enclose_the_simulated_clips_and_connectors(board):
    """Every corner of every clip and connector geom of the MuJoCo model lies in its box."""
    xml, assets = build_mjcf(board, default_robot_config().tool)
    model = mujoco.MjModel.from_xml_string(xml, assets)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    boxes = {b.name: b for b in scene.scene_boxes(board)}
    checked = 0
    for g in range(model.ngeom):
        body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g])
        owner = next((n for n in boxes if n != "table" and body.startswith(n)), None)
        if owner is None or model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
            continue
        half = model.geom_size[g]
        rot = data.geom_xmat[g].reshape(3, 3)
        for corner in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
            point = data.geom_xpos[g] + rot @ (corner * half)
            assert boxes[owner].contains(point, margin=1e-6), (owner, g, point)
        checked += 1
    assert checked >= len(board.cables) + 4 * len(board.clips)


def test_scene_follows_a_board_shift(board):
    moved = {b.name: b for b in scene.scene_boxes(board, board_pose=(0.02, -0.01, 0.0))}
    still = {b.name: b for b in scene.scene_boxes(board)}
    np.testing.assert_allclose(np.subtract(moved["clip1"].centre, still["clip1"].centre),
                               [0.02, -0.01, 0.0], atol=1e-12)
    assert moved["table"] == still["table"]


def test_the_named_poses_are_collision_free_in_the_board_scene(urdf, board, config, kin):
    planner = make_planner(scene.collision_model(urdf, scene.scene_boxes(board)), config)
    for name in config.poses:
        q = resolve_goal(TransitGoal(named=name), config, kin, planner, READY)
        assert planner.why_invalid(q, name) == ""


def test_plans_around_a_tall_box_and_the_dense_check_finds_no_collision(urdf):
    model = post_scene(urdf)
    planner = core.MotionPlanner(model, margin=0.005)
    start, goal = ready(0.9), ready(-0.9)
    assert not planner.motion_valid(start, goal)
    result = planner.plan(start, goal)
    path = np.asarray(result.path)
    assert not result.direct and len(path) >= 3
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[-1], goal)
    assert planner.first_invalid_segment(path) == -1
    assert dense_clearance(model, path) >= 0.005


def test_goal_inside_an_obstacle_fails_fast_with_its_message(urdf):
    planner = core.MotionPlanner(post_scene(urdf), time_limit=1.0)
    goal = ready(0.0)
    goal[1], goal[3] = 0.35, -1.9  # reaching into the post
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"goal is in collision: link '.*' is .* from 'post'"):
        planner.plan(ready(0.9), goal)
    assert time.perf_counter() - t0 < 1.0


def test_goal_outside_the_joint_limits_fails_fast_with_its_message(urdf):
    planner = core.MotionPlanner(post_scene(urdf), time_limit=1.0)
    goal = ready(0.9)
    goal[5] = 4.0  # panda_joint6 upper limit 3.7525
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"goal\[5\] \(panda_joint6\) = 4.0000 rad is outside"):
        planner.plan(ready(-0.9), goal)
    assert time.perf_counter() - t0 < 1.0


def test_a_fixed_seed_reproduces_the_plan_and_another_seed_may_differ(urdf):
    planner = core.MotionPlanner(post_scene(urdf))
    a = np.asarray(planner.plan(ready(0.9), ready(-0.9), seed=7).path)
    b = np.asarray(planner.plan(ready(0.9), ready(-0.9), seed=7).path)
    np.testing.assert_array_equal(a, b)


def test_resolve_goal_names_bad_fields(urdf, board, config, kin):
    planner = make_planner(scene.collision_model(urdf, scene.scene_boxes(board)), config)
    with pytest.raises(GoalError, match="move_to.named = 'nowhere' is not a pose"):
        resolve_goal(TransitGoal(named="nowhere"), config, kin, planner, READY)
    with pytest.raises(GoalError, match="exactly one of named, joints, pose"):
        resolve_goal(TransitGoal(named="ready", joints=READY), config, kin, planner, READY)
    with pytest.raises(GoalError, match="move_to.joints"):
        resolve_goal(TransitGoal(joints=np.zeros(6)), config, kin, planner, READY)
    with pytest.raises(GoalError, match="move_to.lift"):
        resolve_goal(TransitGoal(named="ready", lift=1.0), config, kin, planner, READY)
    inside_clip = pose_matrix(np.array([0.5, 0.02, 0.02]), np.array([1.0, 0.0, 0.0, 0.0]))
    with pytest.raises(GoalError, match="no collision-free IK solution.*in collision"):
        resolve_goal(TransitGoal(pose=inside_clip), config, kin, planner, READY)


def test_a_pose_out_of_reach_fails_fast_naming_it(urdf, board, config, kin):
    planner = make_planner(scene.collision_model(urdf, scene.scene_boxes(board)), config)
    far = pose_matrix(np.array([1.5, 0.0, 0.5]), np.array([1.0, 0.0, 0.0, 0.0]))
    t0 = time.perf_counter()
    with pytest.raises(GoalError, match=r"goal pose at \(1.500, 0.000, 0.500\) m is out of reach"):
        resolve_goal(TransitGoal(pose=far), config, kin, planner, READY)
    assert time.perf_counter() - t0 < config.time_limit


def test_tcp_pose_goal_reaches_the_pose(urdf, board, config, kin):
    planner = make_planner(scene.collision_model(urdf, scene.scene_boxes(board)), config)
    target = pose_matrix(np.array([0.45, 0.2, 0.08]), np.array([1.0, 0.0, 0.0, 0.0]))
    q = resolve_goal(TransitGoal(pose=target), config, kin, planner, READY)
    np.testing.assert_allclose(np.asarray(kin.forward(q)), target, atol=1e-4)


def test_transit_timing_keeps_the_joint_speed_limits_and_ramps(urdf, board, config, kin):
    planner = make_planner(scene.collision_model(urdf, scene.scene_boxes(board)), config)
    transit = plan_transit(kin, planner, READY, TransitGoal(named="picture"), config)
    times, joints = transit.plan.times, transit.plan.joints
    assert np.all(np.diff(times) > 0)
    speeds = np.abs(np.diff(joints, axis=0)) / np.diff(times)[:, None]
    limit = config.velocity_scale * np.asarray(kin.velocity_limits)
    assert np.all(speeds <= limit * (1 + 1e-9))
    assert np.max(speeds[0] / limit) < 0.5 and np.max(speeds[-1] / limit) < 0.5
    np.testing.assert_allclose(joints[-1], config.poses["picture"].joints)
    assert np.max(np.abs(np.diff(joints, axis=0))) <= config.joint_step + 1e-12


def test_time_parametrize_of_a_short_move_is_a_triangle(kin, config):
    joints = np.linspace(READY, READY + 0.01, 3)
    times, _ = time_parametrize(kin, joints, config)
    assert times[0] == 0.0 and times[-1] > 0.0
    assert times[-1] < config.ramp_time


def test_lift_rises_straight_up_before_planning(urdf, board, config, kin):
    planner = make_planner(scene.collision_model(urdf, scene.scene_boxes(board)), config)
    start_pose = pose_matrix(np.array([0.5, 0.02, 0.04]), np.array([1.0, 0.0, 0.0, 0.0]))
    q_low = np.asarray(kin.inverse(start_pose, READY))
    assert planner.why_invalid(q_low, "start").startswith("start is in collision")
    transit = plan_transit(kin, planner, q_low, TransitGoal(named="ready", lift=0.06), config)
    lifted = transit.plan.positions[: transit.lift_points]
    np.testing.assert_allclose(lifted[:, :2], np.tile([0.5, 0.02], (len(lifted), 1)), atol=1e-3)
    assert lifted[-1, 2] == pytest.approx(0.10, abs=1e-3)
