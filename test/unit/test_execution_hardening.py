"""The learning server's guards (derived bounds, start distance, holds, tare, quoting) and the
measured waypoint passes, without ROS."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from harness_learning import core
from harness_learning.common.quoting import quote
from harness_learning.execution.force_recording import ForceRecorder, tare_bias
from harness_learning.execution.planning import (
    MIN_JOINT_MOTION,
    Plan,
    check_motion,
    check_plan,
    check_start,
    plan_path,
    usable_joints,
)
from harness_learning.execution.server_config import ServerConfig
from harness_learning.execution.validation import (
    GoalError,
    PathRequest,
    nonfinite_component,
    tf2_frame,
    validate_path,
)
from harness_learning.execution.waypoint_timing import measured_waypoint_times
from harness_learning.robot.config import RobotConfig
from harness_learning.robot.ideal_model import BiasDrift, IdealRobotConfig

CONFIG = Path(__file__).resolve().parents[2] / "config"
ROBOT_YAML = yaml.safe_load((CONFIG / "robot.yaml").read_text())
CFG = ServerConfig.from_dict(ROBOT_YAML)
DOWN = np.array([1.0, 0.0, 0.0, 0.0])
GOOD = np.array([[0.40, 0.00, 0.30], [0.45, 0.05, 0.30], [0.50, 0.00, 0.25]])
READY = np.array(ROBOT_YAML["robot"]["ready_pose"])


def request(positions=GOOD, speed=0.1, frame="panda_link0") -> PathRequest:
    return PathRequest(frame=frame, positions=np.asarray(positions, dtype=float),
                       orientation=DOWN, speed=speed)


@pytest.fixture(scope="module")
def kinematics():
    from harness_learning.robot.description import urdf_xml

    return core.PandaKinematics(urdf_xml(), CFG.base_frame, CFG.tip_frame)


def test_config_reads_the_new_server_bounds_and_the_tare() -> None:
    assert CFG.max_duration == 600.0 and CFG.max_waypoints == 1000
    assert CFG.max_start_distance == 0.02 and CFG.tare and CFG.tare_window == 0.2
    broken = yaml.safe_load((CONFIG / "robot.yaml").read_text())
    broken["server"]["tare"]["window"] = 0.0
    with pytest.raises(ValueError, match="server.tare.window must be a finite number > 0"):
        ServerConfig.from_dict(broken)


@pytest.mark.parametrize("speed", [1e-300, 1e-320, 1e-5])
def test_a_tiny_speed_is_refused_naming_the_speed_and_the_duration(speed) -> None:
    with pytest.raises(GoalError, match=rf"path.speed is {speed:g} m/s: the path's 0.1573 m "
                                        r"take at least .* s > max_duration 600 s"):
        validate_path(request(speed=speed), CFG)


def test_a_plan_over_max_duration_or_not_finite_is_refused(kinematics) -> None:
    checked = validate_path(request(speed=0.001), CFG)  # 347 s from the ready pose: within 600 s
    plan = plan_path(kinematics, READY, checked, CFG.cartesian_step, max_duration=600.0)
    with pytest.raises(GoalError, match=r"path.speed 0.001 m/s gives a planned duration of "
                                        r"\d+.\d s > max_duration 100 s"):
        plan_path(kinematics, READY, checked, CFG.cartesian_step, max_duration=100.0)
    broken = Plan(times=np.array([0.0, np.inf]), joints=plan.joints[:2],
                  positions=plan.positions[:2], waypoint_indices=np.array([0, 1]))
    with pytest.raises(GoalError, match="planned duration of inf s; a finite plan"):
        check_plan(broken, 600.0, "the transit")


def tcp_pose(kinematics, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3,) [m] TCP position and (4,) x, y, z, w orientation in panda_link0 at q (7,) [rad]."""
    from harness_learning.common.rotations import matrix_to_quaternion

    pose = np.asarray(kinematics.forward(q))
    return pose[:3, 3].copy(), np.asarray(matrix_to_quaternion(pose[:3, :3]))


def at_tcp(kinematics, q, offsets, speed=0.01, orientation=None) -> PathRequest:
    """A validated request through the TCP at q plus each offset (M, 3) [m]."""
    here, quat = tcp_pose(kinematics, q)
    return validate_path(PathRequest("panda_link0", here + np.asarray(offsets, dtype=float),
                                     quat if orientation is None else orientation, speed), CFG)


@pytest.mark.parametrize(("offsets", "extent"), [
    ([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], "0.000"),  # a plan of one point, duration 0
    ([[0.0, 0.0, 0.0], [1e-6, 0.0, 0.0]], "0.001"),  # 0.1 ms long, the joints do not move
    ([[0.0, 0.0, 0.0], [0.0, 1e-4, 0.0], [0.0, 0.0, 0.0]], "0.100"),  # there and back
])
def test_a_path_that_would_not_move_the_arm_is_refused_naming_its_extent(
        kinematics, offsets, extent) -> None:
    here, _ = tcp_pose(kinematics, READY)
    checked = at_tcp(kinematics, READY, offsets)
    with pytest.raises(GoalError) as error:
        plan_path(kinematics, READY, checked, CFG.cartesian_step, CFG.max_duration)
    text = str(error.value)
    assert text.startswith(f"path.waypoints lie within {extent} mm of the start (the TCP at "
                           f"({here[0]:.4f}, {here[1]:.4f}, {here[2]:.4f}) m in panda_link0)")
    assert f"rad < {MIN_JOINT_MOTION:g} rad, nothing to execute" in text


def test_a_path_at_a_task_start_with_a_two_point_plan_of_duration_0_is_refused(kinematics):
    # Away from the rest posture the planner gives two points 0 s apart, which check_plan
    # alone (times not falling) let through: the monitor then called it done at once.
    start = np.array([0.45, 0.1, 0.12])
    down = validate_path(request(positions=[start + np.array([0.0, 0.0, 0.05]), start]), CFG)
    q = plan_path(kinematics, READY, down, CFG.cartesian_step).joints[-1]
    checked = at_tcp(kinematics, q, [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    with pytest.raises(GoalError, match=r"within 0.000 mm of the start .* moves the joints 0 rad"):
        plan_path(kinematics, q, checked, CFG.cartesian_step)


@pytest.mark.parametrize("offset", [[1e-3, 0.0, 0.0], [0.0, -1e-3, 0.0], [0.0, 0.0, 1e-3]])
def test_a_one_millimetre_move_and_a_turn_in_place_are_planned(kinematics, offset) -> None:
    # 1 mm: the harness supervisor's shortest carry (MIN_CARRY).
    plan = plan_path(kinematics, READY, at_tcp(kinematics, READY, [[0.0, 0.0, 0.0], offset]),
                     CFG.cartesian_step, CFG.max_duration)
    motion = float(np.max(np.linalg.norm(plan.joints - plan.joints[0], axis=1)))
    assert motion > 2.0 * MIN_JOINT_MOTION and plan.duration == pytest.approx(0.1)
    from harness_learning.common.rotations import quaternion_from_axis_angle, quaternion_multiply

    _, quat = tcp_pose(kinematics, READY)
    turned = quaternion_multiply(quaternion_from_axis_angle((0.0, 0.0, 1.0), 0.05), quat)
    turn = plan_path(kinematics, READY, at_tcp(kinematics, READY, [[0.0, 0.0, 0.0]] * 2,
                                               orientation=turned), CFG.cartesian_step)
    assert turn.duration > 0.0
    assert np.max(np.linalg.norm(turn.joints - turn.joints[0], axis=1)) > 0.04


def test_a_plan_of_duration_0_is_refused_and_non_finite_joints_left_to_check_plan() -> None:
    joints = np.tile(READY, (2, 1))
    joints[1, 0] += 0.1  # moves, but in no time
    instant = Plan(times=np.zeros(2), joints=joints, positions=np.zeros((2, 3)),
                   waypoint_indices=np.array([0, 1]))
    check_motion(instant, np.zeros((2, 3)))
    with pytest.raises(GoalError, match=r"the transit gives a planned duration of 0 s \(2 "
                                        r"point\(s\)\): nothing to execute"):
        check_plan(instant, 600.0, "the transit")
    joints[1, 0] = np.nan
    broken = Plan(times=np.array([0.0, 1.0]), joints=joints, positions=np.zeros((2, 3)),
                  waypoint_indices=np.array([0, 1]))
    check_motion(broken, np.zeros((2, 3)))
    with pytest.raises(GoalError, match="planned duration of 1.0 s; a finite plan"):
        check_plan(broken, 600.0, "the transit")


def test_too_many_waypoints_are_refused() -> None:
    many = np.tile(GOOD[0], (CFG.max_waypoints + 1, 1))
    with pytest.raises(GoalError, match=r"path.waypoints has 1001 points; at most max_waypoints"):
        validate_path(request(positions=many), CFG)


def test_a_tf1_frame_is_the_base_and_long_names_are_quoted_short() -> None:
    checked = validate_path(request(frame="/panda_link0"), CFG)
    np.testing.assert_array_equal(checked.positions, GOOD)
    assert tf2_frame("/board") == "board"
    name = "x" * 100_000
    with pytest.raises(GoalError) as error:
        validate_path(request(frame=name), CFG, lambda f: (_ for _ in ()).throw(LookupError(f)))
    assert len(str(error.value)) < 700 and "(100000 characters)" in str(error.value)
    assert quote("\udcff") == "\\udcff"  # a lone surrogate cannot break serialisation


def test_the_start_check_names_both_joint_vectors() -> None:
    check_start(READY, READY + 0.01, CFG.joint_names, 0.02)
    far = READY.copy()
    far[2] += 0.3
    with pytest.raises(GoalError, match=r"first point \(0.0000, -0.7850, 0.3000.*\) rad is "
                                        r"0.3000 rad \(panda_joint3\) from the current joints "
                                        r"\(0.0000, -0.7850, 0.0000.*max_start_distance 0.02"):
        check_start(far, READY, CFG.joint_names, 0.02)


def test_usable_joints_are_finite_and_within_the_limits(kinematics) -> None:
    lower, upper = np.asarray(kinematics.lower), np.asarray(kinematics.upper)
    assert usable_joints(READY, lower, upper)
    assert not usable_joints(None, lower, upper)
    bad = READY.copy()
    bad[3] = np.nan
    assert not usable_joints(bad, lower, upper)
    bad[3] = 0.5  # panda_joint4 must stay below -0.0698 rad
    assert not usable_joints(bad, lower, upper)


def test_the_tare_is_the_mean_and_refuses_a_non_finite_sample() -> None:
    samples = np.array([[1.0, 2.0, 3.0, 0.1, 0.2, 0.3], [3.0, 2.0, 1.0, 0.3, 0.2, 0.1]])
    np.testing.assert_allclose(tare_bias(samples), [2.0, 2.0, 2.0, 0.2, 0.2, 0.2])
    samples[1, 4] = np.inf
    with pytest.raises(GoalError, match=r"tare: non-finite wrench torque.y = inf"):
        tare_bias(samples)
    with pytest.raises(GoalError, match="no wrench sample came"):
        tare_bias(np.zeros((0, 6)))
    assert nonfinite_component(np.array([0.0, np.nan]), ["a", "b"]) == "b = nan"


def test_the_recorder_subtracts_the_bias_and_refuses_a_non_finite_wrench() -> None:
    bias = np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    recorder = ForceRecorder(0.09, 60.0, core, bias=bias)
    assert recorder.add(np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.0])) is None
    assert recorder.latest == pytest.approx(3.0)
    assert recorder.add(np.array([np.nan, 0, 0, 0, 0, 0])) == "non-finite wrench: force.x = nan"
    assert len(recorder) == 1
    np.testing.assert_array_equal(ForceRecorder(0.09, 60.0, core).bias, np.zeros(6))


def uneven_motion(waypoints: np.ndarray, durations: list[float], rate: float = 200.0):
    """Samples (times, joints) of a piecewise-linear joint motion through waypoints (M, 7)
    with the given segment durations [s], resting 0.3 s at the end."""
    knots = np.concatenate([[0.0], np.cumsum(durations)])
    times = np.arange(0.0, knots[-1] + 0.3, 1.0 / rate)
    joints = np.array([[np.interp(t, knots, waypoints[:, j]) for j in range(7)] for t in times])
    return times, joints, knots


def test_measured_passes_follow_uneven_speed_and_return_to_a_waypoint_in_order() -> None:
    rng = np.random.default_rng(4)
    waypoints = READY + rng.normal(0.0, 0.2, (5, 7))
    waypoints[3] = waypoints[1] + 1e-3  # the path comes back near waypoint 1
    durations = [0.2, 1.7, 0.35, 0.9]  # uneven speed along the path
    times, joints, knots = uneven_motion(waypoints, durations)
    passes = measured_waypoint_times(times, joints, waypoints)
    assert passes.shape == (5,)
    np.testing.assert_allclose(passes, knots, atol=1e-6)
    # samples late by 0.1 s and noisy: the passes move with them
    noisy = joints + rng.normal(0.0, 2e-5, joints.shape)  # encoder noise
    late = measured_waypoint_times(times + 0.1, noisy, waypoints)
    np.testing.assert_allclose(late, knots + 0.1, atol=0.006)


def test_measured_passes_are_the_departure_from_the_start_and_the_arrival_at_the_end() -> None:
    waypoints = np.array([READY, READY + 0.1])
    times, joints, _ = uneven_motion(waypoints, [1.0])
    passes = measured_waypoint_times(times, joints, waypoints)
    np.testing.assert_allclose(passes, [0.0, 1.0], atol=1e-9)
    resting = np.vstack([np.tile(READY, (40, 1)), joints])  # 0.2 s at the start first
    passes = measured_waypoint_times(np.arange(len(resting)) / 200.0, resting, waypoints)
    np.testing.assert_allclose(passes, [0.2, 1.2], atol=1e-9)
    with pytest.raises(ValueError, match="at least one joint sample"):
        measured_waypoint_times(np.zeros(0), np.zeros((0, 7)), waypoints)


def test_a_first_waypoint_at_the_start_does_not_end_the_rest_there() -> None:
    # The server's targets: the trajectory's start, then the path's waypoints, the first at
    # the start. Joint states from 0.13 s before the command came late, all at rest: the
    # departure is where the arm left, not the first of them.
    waypoints = np.array([READY, READY + 0.1])
    _, joints, _ = uneven_motion(waypoints, [1.0])
    resting = np.vstack([np.tile(READY, (26, 1)), joints])
    stamps = np.arange(len(resting)) / 200.0 - 0.13
    targets = np.vstack([READY, waypoints])
    passes = measured_waypoint_times(stamps, resting, targets)
    np.testing.assert_allclose(passes, [0.0, 0.0, 1.0], atol=1e-9)


def test_ideal_robot_config_reads_the_drift_and_the_fault_components() -> None:
    ideal = yaml.safe_load((CONFIG / "ideal_robot.yaml").read_text())
    config = IdealRobotConfig.from_config(RobotConfig.from_dict(ROBOT_YAML), ideal)
    assert not config.faults["bias_drift"] and config.drift.rate == 2.0
    assert config.nan_joint == 3 and config.nan_wrench_component == 0
    drift = BiasDrift(direction=np.array([0.0, 0.0, 1.0]), offset=1.0, rate=2.0)
    np.testing.assert_allclose(drift.force(30.0), [0.0, 0.0, 2.0])
    ideal["nan_wrench_component"] = 6
    with pytest.raises(ValueError, match=r"nan_wrench_component must be in 0..5, got 6"):
        IdealRobotConfig.from_config(RobotConfig.from_dict(ROBOT_YAML), ideal)


def test_measured_departure_and_arrival_fall_between_samples_at_the_arm_speed() -> None:
    waypoints = np.array([READY, READY + 0.1])
    times = np.arange(0.0, 1.6, 0.004)  # 250 Hz joint states
    knots = [0.2013, 1.2013]  # the arm leaves and arrives between two samples
    joints = np.array([[np.interp(t, knots, waypoints[:, j]) for j in range(7)] for t in times])
    passes = measured_waypoint_times(times, joints, waypoints)
    np.testing.assert_allclose(passes, knots, atol=1e-9)
