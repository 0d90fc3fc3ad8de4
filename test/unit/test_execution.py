"""Goal validation, config loading, force recording and the ideal robot's pure parts."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from harness_learning import core
from harness_learning.common.rotations import matrix_to_quaternion
from harness_learning.execution.force_recording import ForceRecorder
from harness_learning.execution.planning import interpolate_joints, joint_error, plan_path
from harness_learning.execution.server_config import ServerConfig
from harness_learning.execution.validation import GoalError, PathRequest, validate_path
from harness_learning.robot.config import RobotConfig
from harness_learning.robot.ideal_model import IdealRobotConfig, SpringProfile, TrajectoryFollower

CONFIG = Path(__file__).resolve().parents[2] / "config"
ROBOT_YAML = yaml.safe_load((CONFIG / "robot.yaml").read_text())
CFG = ServerConfig.from_dict(ROBOT_YAML)
ROBOT = RobotConfig.from_dict(ROBOT_YAML)
DOWN = np.array([1.0, 0.0, 0.0, 0.0])
GOOD = np.array([[0.40, 0.00, 0.30], [0.45, 0.05, 0.30], [0.50, 0.00, 0.25]])


def request(positions=GOOD, orientation=DOWN, speed=0.1, frame="panda_link0") -> PathRequest:
    return PathRequest(frame=frame, positions=np.asarray(positions, dtype=float),
                       orientation=np.asarray(orientation, dtype=float), speed=speed)


def test_config_loads_robot_yaml_with_units_of_the_file() -> None:
    assert CFG.base_frame == "panda_link0" and CFG.tip_frame == "tcp"
    assert CFG.n_r == 1000 and CFG.force_limit == 60.0 and CFG.d_sc == 0.09
    assert len(CFG.joint_names) == 7 and CFG.hold_time > 0


def test_config_names_a_missing_or_bad_key() -> None:
    broken = yaml.safe_load((CONFIG / "robot.yaml").read_text())
    del broken["server"]["force_limit"]
    with pytest.raises(ValueError, match="server.force_limit is missing"):
        ServerConfig.from_dict(broken)
    broken["server"]["force_limit"] = -1.0
    with pytest.raises(ValueError, match="server.force_limit must be a finite number > 0"):
        ServerConfig.from_dict(broken)
    broken["server"]["force_limit"] = 60.0
    broken["server"]["workspace"]["min"] = [0.9, 0.0, 0.0]
    with pytest.raises(ValueError, match="server.workspace needs min < max"):
        ServerConfig.from_dict(broken)


def test_a_good_goal_in_the_base_frame_passes_unchanged() -> None:
    checked = validate_path(request(), CFG)
    np.testing.assert_array_equal(checked.positions, GOOD)
    np.testing.assert_array_equal(checked.orientation, DOWN)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"positions": np.zeros((0, 3))}, r"path.waypoints has 0 point\(s\); at least 2"),
    ({"positions": GOOD[:1]}, r"path.waypoints has 1 point\(s\)"),
    ({"positions": [[0.4, 0, 0.3], [0.5, np.nan, 0.3]]}, r"path.waypoints\[1\].position.y is nan"),
    ({"positions": [[0.4, 0, np.inf], [0.5, 0, 0.3]]}, r"path.waypoints\[0\].position.z is inf"),
    ({"orientation": [np.nan, 0, 0, 1]}, r"path.orientation.x is nan"),
    ({"speed": 0.0}, r"path.speed is 0.0 m/s; it must be > 0 and <= max_speed 0.25"),
    ({"speed": -0.1}, r"path.speed is -0.1 m/s"),
    ({"speed": 0.3}, r"path.speed is 0.3 m/s"),
    ({"speed": float("nan")}, r"path.speed is nan m/s"),
    ({"orientation": [1.0, 0.1, 0, 0]}, r"path.orientation .* has norm 1.004988; a unit quat"),
    ({"frame": ""}, r"path.header.frame_id is empty"),
    ({"frame": "nowhere"}, r"path.header.frame_id 'nowhere' is unknown: no transform to panda"),
    ({"positions": [[0.4, 0, 0.3], [0.9, 0, 0.3]]},
     r"path.waypoints\[1\].position.x = 0.9000 m \(in panda_link0\) is outside the workspace "
     r"\[0.2, 0.85\] m"),
    ({"positions": [[0.4, 0, -0.01], [0.5, 0, 0.3]]}, r"path.waypoints\[0\].position.z = -0.0100"),
])
def test_a_bad_goal_is_rejected_with_the_field_index_and_value(kwargs, message) -> None:
    with pytest.raises(GoalError, match=message):
        validate_path(request(**kwargs), CFG)


def test_a_slightly_off_unit_quaternion_is_normalised() -> None:
    checked = validate_path(request(orientation=[1.0005, 0, 0, 0]), CFG)
    np.testing.assert_allclose(checked.orientation, DOWN)


def test_a_known_frame_is_transformed_to_the_base_positions_and_orientation() -> None:
    yaw = np.pi / 2
    transform = np.eye(4)
    transform[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
    transform[:3, 3] = [0.45, 0.0, 0.1]
    lookups = []

    def lookup(frame: str) -> np.ndarray:
        lookups.append(frame)
        return transform

    local = np.array([[0.0, 0.0, 0.1], [0.1, 0.0, 0.1]])
    checked = validate_path(request(positions=local, orientation=[0, 0, 0, 1], frame="board"),
                            CFG, lookup)
    assert lookups == ["board"] and checked.frame == "panda_link0"
    np.testing.assert_allclose(checked.positions, [[0.45, 0.0, 0.2], [0.45, 0.1, 0.2]])
    np.testing.assert_allclose(checked.orientation, matrix_to_quaternion(transform[:3, :3]))


def test_a_frame_the_lookup_does_not_know_carries_the_lookup_reason() -> None:
    def lookup(frame: str) -> np.ndarray:
        raise LookupError(f'"{frame}" passed to lookupTransform does not exist')

    with pytest.raises(GoalError, match="'board' is unknown: .*does not exist"):
        validate_path(request(frame="board"), CFG, lookup)


def test_matrix_to_quaternion_handles_every_branch() -> None:
    for quat in ([0, 0, 0, 1.0], [1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0],
                 [0.5, -0.5, 0.5, 0.5]):
        q = np.asarray(quat) / np.linalg.norm(quat)
        x, y, z, w = q
        matrix = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        got = matrix_to_quaternion(matrix)
        assert min(np.abs(got - q).max(), np.abs(got + q).max()) < 1e-12


def test_interpolation_is_linear_between_points_and_clamped_outside() -> None:
    times = np.array([0.0, 1.0, 3.0])
    joints = np.array([np.zeros(7), np.ones(7), 3 * np.ones(7)])
    np.testing.assert_allclose(interpolate_joints(times, joints, 0.5), 0.5 * np.ones(7))
    np.testing.assert_allclose(interpolate_joints(times, joints, 2.0), 2.0 * np.ones(7))
    np.testing.assert_allclose(interpolate_joints(times, joints, -1.0), np.zeros(7))
    np.testing.assert_allclose(interpolate_joints(times, joints, 9.0), 3.0 * np.ones(7))
    assert joint_error(np.zeros(7), np.array([0, 0, -0.2, 0.1, 0, 0, 0])) == pytest.approx(0.2)


def test_recorder_computes_contact_force_and_reports_the_limit_crossing() -> None:
    recorder = ForceRecorder(d_sc=0.09, force_limit=60.0, core=core)
    assert recorder.add(np.array([0, 0, 3.0, -0.09 * 4.0, 0.0, 0])) is None
    assert recorder.latest == pytest.approx(5.0)
    assert recorder.add(np.array([0, 0, 63.2, 0, 0, 0])) == \
        "force limit exceeded: 63.2 N > 60.0 N"
    forces = recorder.resampled(10)
    assert forces.shape == (10,) and forces[0] == pytest.approx(5.0)
    assert forces[-1] == pytest.approx(63.2)


def test_recorder_without_samples_fails_with_a_message() -> None:
    with pytest.raises(GoalError, match="no wrench sample"):
        ForceRecorder(0.09, 60.0, core).resampled(1000)


def _ramp_recorder(stamps: np.ndarray) -> ForceRecorder:
    """A recorder of F = 10 t [N] (along sensor z) sampled at stamps [s]."""
    recorder = ForceRecorder(d_sc=0.09, force_limit=1e6, core=core)
    for t in stamps:
        recorder.add(np.array([0.0, 0.0, 10.0 * t, 0.0, 0.0, 0.0]), stamp=float(t))
    return recorder


def test_a_stream_stalled_at_the_motions_start_keeps_the_motions_time_axis() -> None:
    # The motion runs 0..1 s, sampled at 500 Hz; the stream stalls for its first 0.2 s.
    stamps = np.arange(0.0, 1.0005, 0.002)
    stalled = _ramp_recorder(stamps[stamps > 0.2]).resampled(100, 0.0, 1.0)
    # The last 80 bins are the ramp at its times, not the 0.2..1 s ramp stretched over 0..1 s.
    bins = (np.arange(100) + 0.5) / 100
    np.testing.assert_allclose(stalled[25:], 10.0 * bins[25:], atol=0.06)
    np.testing.assert_allclose(stalled[:15], 2.0, atol=0.02)  # held at the first sample's 2 N
    # A stall at the end, with the first sample after it (the server waits for one) outside
    # the window: the gap is bridged to that sample, so every bin is the ramp's.
    late = _ramp_recorder(np.append(stamps[stamps < 0.8], 1.1)).resampled(100, 0.0, 1.0)
    np.testing.assert_allclose(late, 10.0 * bins, atol=0.06)


def test_a_first_sample_within_the_sampling_resolution_of_the_start_is_the_start() -> None:
    # Samples on a 2 ms grid offset by 1.3 ms from the window: the grid runs sample to sample,
    # so a stream without stalls is resampled exactly as before the stall rule.
    stamps = np.arange(0.0013, 1.0, 0.002)
    recorder = _ramp_recorder(stamps)
    expected = core.resample_forces(
        np.interp(np.linspace(stamps[0], stamps[-1], stamps.size), stamps, 10.0 * stamps), 100)
    np.testing.assert_array_equal(recorder.resampled(100, 0.0, 1.0), expected)


def test_spring_wrench_gives_back_the_spring_force_through_design_section_6() -> None:
    rng = np.random.default_rng(3)
    profile = SpringProfile(anchor=np.array([0.45, 0.0, 0.3]), stiffness=40.0, d_sc=0.09,
                            noise_std=0.0)
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(-np.pi, np.pi)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        pose = np.eye(4)
        pose[:3, :3] = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
        p = rng.uniform([0.3, -0.3, 0.0], [0.7, 0.3, 0.6])
        wrench = profile.wrench(pose, p)
        expected = pose[:3, :3].T @ (40.0 * (p - profile.anchor))
        np.testing.assert_allclose(core.contact_force_vector(wrench, 0.09), expected, atol=1e-12)
        assert core.contact_force(wrench, 0.09) == pytest.approx(np.linalg.norm(expected))


def test_ideal_robot_config_loads_and_rejects_an_unknown_fault() -> None:
    ideal = yaml.safe_load((CONFIG / "ideal_robot.yaml").read_text())
    config = IdealRobotConfig.from_config(ROBOT, ideal)
    assert config.wrench_rate > 0 and not any(config.faults.values())
    assert config.command_topic == CFG.command_topic and config.profile.d_sc == CFG.d_sc
    ideal["faults"]["melt"] = True
    with pytest.raises(ValueError, match=r"unknown keys \['melt'\]"):
        IdealRobotConfig.from_config(ROBOT, ideal)


def test_follower_follows_in_time_and_starts_from_where_it_was() -> None:
    follower = TrajectoryFollower(np.zeros(7))
    follower.command(10.0, np.array([1.0, 2.0]), np.array([np.ones(7), 2 * np.ones(7)]), 9.5)
    np.testing.assert_allclose(follower.position(9.9), np.zeros(7))
    np.testing.assert_allclose(follower.position(10.5), 0.5 * np.ones(7))
    np.testing.assert_allclose(follower.position(11.5), 1.5 * np.ones(7))
    np.testing.assert_allclose(follower.position(20.0), 2 * np.ones(7))
    follower.command(20.0, np.array([0.05]), np.array([np.ones(7)]), 20.0)  # a hold-like point
    np.testing.assert_allclose(follower.position(20.025), 1.5 * np.ones(7))
    with pytest.raises(ValueError, match="must not decrease"):
        follower.command(0.0, np.array([1.0, 0.5]), np.zeros((2, 7)), 0.0)


@pytest.fixture(scope="module")
def kinematics():
    from harness_learning.robot.description import urdf_xml

    return core.PandaKinematics(urdf_xml(), CFG.base_frame, CFG.tip_frame)


READY = np.array(ROBOT_YAML["robot"]["ready_pose"])


def test_plan_path_starts_at_the_current_joints_and_ends_on_the_last_waypoint(kinematics):
    plan = plan_path(kinematics, READY, validate_path(request(), CFG), CFG.cartesian_step)
    np.testing.assert_allclose(plan.joints[0], READY, atol=1e-9)
    assert plan.times[0] == 0.0 and np.all(np.diff(plan.times) > 0.0)
    assert len(plan.waypoint_indices) == len(GOOD)
    assert np.all(np.diff(plan.waypoint_times) > 0.0) and plan.waypoint_times[-1] == plan.duration
    end = kinematics.forward(plan.joints[-1])[:3, 3]
    assert np.linalg.norm(end - GOOD[-1]) < 1e-4


def test_plan_path_turns_an_unreachable_waypoint_into_a_goal_error(kinematics):
    far = request(positions=[[0.4, 0.0, 0.3], [0.85, 0.6, 0.0]])
    with pytest.raises(GoalError, match=r"planning failed: waypoint 1 at \(0.850, 0.600, 0.000\)"):
        plan_path(kinematics, READY, validate_path(far, CFG), CFG.cartesian_step)
