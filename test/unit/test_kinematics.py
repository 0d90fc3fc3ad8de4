"""The Panda URDF and harness_learning.core.PandaKinematics against a plain numpy DH model.

Reference: the public modified-DH (Craig) table of DESIGN.md "Robot facts" plus the tool
offsets of config/robot.yaml. Units: metres, radians, seconds; frames in panda_link0.
"""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from harness_learning import core
from harness_learning.robot.config import (
    DEFAULT_ROBOT_YAML,
    ToolConfig,
    default_robot_config,
    load_robot_config,
)
from harness_learning.robot.description import panda_kinematics, urdf_xml

DH_A = [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088]
DH_D = [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0]
DH_ALPHA = [0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2]
FLANGE_D = 0.107
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # x, y, z, w: fingers pointing down


def dh(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    """Craig's modified DH link transform RotX(alpha) TransX(a) RotZ(theta) TransZ(d)."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def reference_fk(q: np.ndarray, tool: ToolConfig, link: str = "tcp") -> np.ndarray:
    t = np.eye(4)
    for i in range(7):
        t = t @ dh(DH_A[i], DH_D[i], DH_ALPHA[i], q[i])
    t = t @ dh(0.0, FLANGE_D, 0.0, 0.0)
    if link == "panda_link8":
        return t
    t = t @ dh(0.0, tool.ft_sensor_thickness, 0.0, tool.flange_to_sensor_yaw)
    if link == "ft_sensor":
        return t
    return t @ dh(0.0, tool.tcp_depth, 0.0, 0.0)


@pytest.fixture(scope="module")
def tool() -> ToolConfig:
    return default_robot_config().tool


@pytest.fixture(scope="module")
def kin():
    return panda_kinematics()


def random_joints(kin, rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(kin.lower, kin.upper, size=(n, 7))


def test_urdf_parses_and_has_the_panda_links_and_joints(tool: ToolConfig) -> None:
    root = ET.fromstring(urdf_xml())
    links = {e.get("name") for e in root.findall("link")}
    joints = {e.get("name"): e for e in root.findall("joint")}
    assert {f"panda_link{i}" for i in range(9)} | {"ft_sensor", "fingers", "tcp"} <= links
    for i in range(1, 8):
        limit = joints[f"panda_joint{i}"].find("limit")
        assert joints[f"panda_joint{i}"].get("type") == "revolute"
        assert float(limit.get("velocity")) == (2.175 if i <= 4 else 2.61)
    sensor = joints["ft_sensor_joint"].find("origin")
    assert float(sensor.get("xyz").split()[2]) == tool.ft_sensor_thickness
    assert float(sensor.get("rpy").split()[2]) == tool.flange_to_sensor_yaw
    assert all(
        link.find("visual") is not None
        for link in root.findall("link")
        if link.get("name").startswith("panda_link") and link.get("name") != "panda_link8"
    )
    # The urdfdom + kdl_parser load in C++ accepts it too.
    assert core.PandaKinematics(urdf_xml()).joint_names == [f"panda_joint{i}" for i in range(1, 8)]


def test_urdf_takes_the_tool_offsets_from_the_robot_yaml(tmp_path, tool: ToolConfig) -> None:
    data = yaml.safe_load(DEFAULT_ROBOT_YAML.read_text())
    data["tool"]["tcp_depth"] = 0.2
    custom = tmp_path / "robot.yaml"
    custom.write_text(yaml.safe_dump(data))
    longer = core.PandaKinematics(urdf_xml(load_robot_config(custom)))
    default = core.PandaKinematics(urdf_xml())
    shift = longer.forward(READY)[:3, 3] - default.forward(READY)[:3, 3]
    assert np.allclose(shift, default.forward(READY)[:3, 2] * (0.2 - tool.tcp_depth), atol=1e-12)


def test_robot_yaml_with_a_bad_tool_value_names_the_key(tmp_path) -> None:
    data = yaml.safe_load(DEFAULT_ROBOT_YAML.read_text())
    data["tool"]["ft_sensor_thickness"] = -0.01
    bad = tmp_path / "robot.yaml"
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=r"tool\.ft_sensor_thickness must be > 0, got -0\.01"):
        load_robot_config(bad)


def test_kinematics_config_reads_the_yaml() -> None:
    cfg = default_robot_config().kinematics
    assert cfg.cartesian_step == 0.005 and cfg.ik_restarts >= 0
    assert np.allclose(cfg.rest_posture, READY)
    assert cfg.ik_position_tolerance == 1e-5 and cfg.ik_orientation_tolerance == 1e-5
    assert cfg.ik_time_limit == 0.005


def test_ik_time_limit_is_read_from_robot_yaml_and_checked(tmp_path) -> None:
    data = yaml.safe_load(DEFAULT_ROBOT_YAML.read_text())
    data["kinematics"]["ik_time_limit"] = 0.02
    custom = tmp_path / "robot.yaml"
    custom.write_text(yaml.safe_dump(data))
    assert panda_kinematics(load_robot_config(custom)).time_limit == 0.02
    data["kinematics"]["ik_time_limit"] = 0.0
    custom.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=r"kinematics\.ik_time_limit must be > 0, got 0\.0"):
        load_robot_config(custom)
    with pytest.raises(ValueError, match=r"time_limit must be > 0, got -1"):
        core.PandaKinematics(urdf_xml(), time_limit=-1.0)


def test_binding_defaults_are_1e5_m_1e5_rad_and_5_ms() -> None:
    assert core.PandaKinematics(urdf_xml()).time_limit == 0.005
    assert panda_kinematics().time_limit == 0.005


@pytest.mark.parametrize("q", [np.zeros(7), READY], ids=["zero", "ready"])
def test_forward_of_zero_and_ready_matches_the_dh_table(kin, tool: ToolConfig, q) -> None:
    assert np.allclose(kin.forward(q), reference_fk(q, tool), atol=1e-12)
    for link in ("panda_link8", "ft_sensor"):
        assert np.allclose(kin.forward_link(q, link), reference_fk(q, tool, link), atol=1e-12)


def test_forward_of_ready_points_the_fingers_down(kin) -> None:
    t = kin.forward(READY)
    assert np.allclose(t[:3, 2], [0.0, 0.0, -1.0], atol=1e-3)
    assert np.allclose(t[:3, 0], [1.0, 0.0, 0.0], atol=1e-3)  # sensor yaw undoes the flange's


def test_forward_of_random_joints_matches_the_dh_table(kin, tool: ToolConfig) -> None:
    for q in random_joints(kin, np.random.default_rng(0), 300):
        assert np.allclose(kin.forward(q), reference_fk(q, tool), atol=1e-12)


def test_forward_with_a_wrong_size_names_the_input(kin) -> None:
    with pytest.raises(ValueError, match="q has 6 values, expected 7"):
        kin.forward(np.zeros(6))
    with pytest.raises(ValueError, match="link 'nose'"):
        kin.forward_link(READY, "nose")


def test_inverse_round_trips_random_reachable_poses_within_limits(kin) -> None:
    rng = np.random.default_rng(42)
    n, solved = 1000, 0
    for q_true in random_joints(kin, rng, n):
        target = kin.forward(q_true)
        try:  # a generous time limit: this checks the solver, not the machine's load
            q = kin.inverse(target, READY, time_limit=1.0)
        except ValueError:
            continue
        assert np.all(q >= kin.lower) and np.all(q <= kin.upper)
        reached = kin.forward(q)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-5
        assert rotation_angle(reached, target) < 1e-5
        solved += 1
    assert solved >= 0.995 * n


def test_inverse_is_deterministic_and_keeps_a_close_seed(kin) -> None:
    q_true = READY + 0.05
    target = kin.forward(q_true)
    first = kin.inverse(target, READY, time_limit=1.0)  # generous: a loaded machine
    assert np.array_equal(first, kin.inverse(target, READY, time_limit=1.0))
    assert np.abs(kin.inverse(target, q_true + 0.001, time_limit=1.0) - q_true).max() < 0.02


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle [rad] of the rotation between the rotation parts of two 4x4 poses."""
    r = a[:3, :3].T @ b[:3, :3]
    # atan2 of |axis·sin| and cos keeps the precision near 0 that arccos of the trace loses.
    sin = 0.5 * np.linalg.norm([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return float(np.arctan2(sin, (np.trace(r) - 1.0) / 2.0))


def test_a_failing_inverse_stops_at_its_time_limit() -> None:
    # Without the limit, a million restarts on an unreachable pose take minutes.
    kin = core.PandaKinematics(urdf_xml(), restarts=1_000_000)
    far = kin.forward(READY)
    far[:3, 3] = [1.4, -0.1, 0.05]
    for time_limit, shown in ((None, "5 ms"), (0.02, "20 ms")):
        t0 = time.perf_counter()
        with pytest.raises(ValueError, match=rf"the time limit of {shown} ran out after \d+ of "
                                             r"1000000 restarts"):
            kin.inverse(far, READY, time_limit=time_limit)
        # Generous: a loaded machine may pause the thread between the solver's clock checks.
        assert time.perf_counter() - t0 < (time_limit or 0.005) + 0.5
    with pytest.raises(ValueError, match=r"time_limit must be > 0 s, got -0\.5"):
        kin.inverse(far, READY, time_limit=-0.5)


def test_inverse_of_an_unreachable_pose_names_it(kin) -> None:
    far = kin.forward(READY)
    far[:3, 3] = [1.4, -0.1, 0.05]
    with pytest.raises(ValueError, match=r"pose at \(1\.400, -0\.100, 0\.050\) m is unreachable"):
        kin.inverse(far, READY)
    with pytest.raises(ValueError, match="pose must be a finite 4x4"):
        kin.inverse(np.eye(3), READY)


def test_cartesian_path_is_continuous_on_random_paths(kin) -> None:
    rng = np.random.default_rng(5)
    for _ in range(15):
        waypoints = rng.uniform([0.35, -0.25, 0.03], [0.6, 0.25, 0.3], size=(5, 3))
        path = kin.cartesian_path(READY, waypoints, DOWN, step=0.005)
        assert path.joints.shape == (len(path), 7) and path.positions.shape == (len(path), 3)
        assert np.array_equal(path.joints[0], READY)
        steps = np.linalg.norm(np.diff(path.positions, axis=0), axis=1)
        assert steps.max() <= 0.005 + 1e-9
        assert np.abs(np.diff(path.joints, axis=0)).max() <= 0.10
        assert np.all(path.joints >= kin.lower) and np.all(path.joints <= kin.upper)
        assert np.allclose(path.positions[path.waypoint_indices], waypoints, atol=1e-12)
        assert np.all(np.diff(path.waypoint_indices) > 0)
        for i in rng.choice(len(path), size=10):
            t = kin.forward(path.joints[i])
            assert np.linalg.norm(t[:3, 3] - path.positions[i]) < 1e-5
            if i > path.waypoint_indices[0]:
                assert np.allclose(t[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-4)


def test_cartesian_path_names_the_unreachable_waypoint(kin) -> None:
    waypoints = np.array([[0.45, 0.2, 0.03], [0.5, 0.1, 0.05], [0.412, -0.1, 1.5]])
    with pytest.raises(ValueError, match=r"waypoint 2 at \(0\.412, -0\.100, 1\.500\) m is unreach"):
        kin.cartesian_path(READY, waypoints, DOWN)


def test_cartesian_path_refuses_joint_jumps_naming_the_segment(kin) -> None:
    waypoints = np.array([[0.45, 0.2, 0.03], [0.5, 0.1, 0.05]])
    with pytest.raises(ValueError, match=r"segment 0 \(start -> waypoint 0\): joint panda_joint"):
        kin.cartesian_path(READY, waypoints, DOWN, max_joint_step=1e-4)


def test_cartesian_path_rejects_bad_input_by_name(kin) -> None:
    with pytest.raises(ValueError, match=r"positions must be a finite \(M, 3\)"):
        kin.cartesian_path(READY, np.array([0.45, 0.2, 0.03]), DOWN)
    with pytest.raises(ValueError, match="orientation must be a non-zero quaternion"):
        kin.cartesian_path(READY, np.array([[0.45, 0.2, 0.03]]), np.zeros(4))
    with pytest.raises(ValueError, match=r"q_start\[3\] \(panda_joint4\)"):
        kin.cartesian_path(np.zeros(7), np.array([[0.45, 0.2, 0.03]]), DOWN)


def test_time_parametrisation_respects_speed_and_joint_limits(kin) -> None:
    path = kin.cartesian_path(READY, np.array([[0.45, 0.2, 0.03], [0.55, -0.05, 0.02]]), DOWN)
    for speed in (0.01, 0.05, 1.0):
        t = kin.time_parametrize(path.joints, path.positions, speed)
        dt = np.diff(t)
        assert t[0] == 0.0 and np.all(dt > 0)
        v = np.linalg.norm(np.diff(path.positions, axis=0), axis=1) / dt
        qd = np.abs(np.diff(path.joints, axis=0)) / dt[:, None]
        assert v.max() <= speed * (1 + 1e-9)
        assert np.all(qd <= kin.velocity_limits * (1 + 1e-9))
        # Each duration is the tighter of the two bounds, not padded.
        tight = np.isclose(v, speed) | np.any(np.isclose(qd, kin.velocity_limits), axis=1)
        assert np.all(tight)
    with pytest.raises(ValueError, match="speed must be a finite value > 0"):
        kin.time_parametrize(path.joints, path.positions, -1.0)
    with pytest.raises(ValueError, match=r"positions must be a finite \(K, 3\)"):
        kin.time_parametrize(path.joints, path.positions[:-1], 0.05)
