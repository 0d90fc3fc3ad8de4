"""The fingers' friction grasp in the MuJoCo world, without ROS (thesis ch. 2.4, issue 12).

The bundle lies on the board; the fingers close on it near its connector block, lift it and
move along it: it slides through the pads against their friction (2 · preload · friction),
the strikers keep it between the fingers, the wrist sensor reads the drag.
"""

from __future__ import annotations

import numpy as np
import pytest
from sim_probe import ProbedWorld

from harness_learning.sim import load_board_config
from harness_learning.sim.config import default_board_yaml
from harness_learning.sim.runner import Runner

ALONG_Y = (0.7071068, 0.7071068, 0.0, 0.0)  # TCP x, y, z, w: fingers down, pads across y
GRASP = np.array([0.465, 0.14, 0.004])  # [m] on the SPC, 0.10 m from its connector block
UP = np.array([0.0, 0.0, 1.0])


def axis_distance(world, cable: str, p: np.ndarray) -> float:
    """[m] from p to the cable's axis polyline."""
    pts = world.cable_points(cable)
    a, b = pts[:-1], pts[1:]
    t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1)))


@pytest.fixture(scope="module")
def held():
    """A world with the SPC grasped at GRASP and lifted 2 cm; saved as state "held"."""
    world = ProbedWorld(load_board_config(default_board_yaml()), noise=False)
    runner = Runner(world)
    runner.move_free(np.array([GRASP + 0.06 * UP, GRASP]), ALONG_Y)
    result = world.grasp()
    assert result, result.message
    world.step(world.joint_positions, n=100)
    runner.move_free(np.array([GRASP + 0.02 * UP]), ALONG_Y, speed=0.05)
    world.save_state("held")
    yield world, runner
    world.close()


def test_closed_pads_squeeze_the_bundle_with_the_preload(held):
    world, _ = held
    world.restore_state("held")
    world.step(world.joint_positions, n=50)
    preload = world.board.fingers.pad_preload
    np.testing.assert_allclose(world.pad_forces(), preload, rtol=0.25)
    assert world.grasped == "spc"


def test_slide_force_along_the_bundle_is_preload_times_friction_times_two_pads(held):
    world, runner = held
    world.restore_state("held")
    start = runner.tcp_position()
    world.start_probe()
    result = runner.execute(np.array([start, start - [0, 0.12, 0]]), ALONG_Y, 0.05,
                            force_limit=None)
    rows = world.stop_probe()
    assert result.success, result.message
    steady = rows[len(rows) // 3: -len(rows) // 6]  # sliding, after the start-up
    drag = np.abs(steady[:, 1]).mean()  # sensor x runs along the held bundle
    f = world.board.fingers
    expected = 2 * f.pad_preload * f.pad_friction
    assert drag == pytest.approx(expected, rel=0.2), (drag, expected)
    # It slid: the fingers are 0.12 m further along the bundle, still on its axis.
    assert axis_distance(world, "spc", world.grip_point()) < 0.003


@pytest.mark.parametrize("direction", ["across the pads", "out of the fingertips"])
def test_a_20_n_pull_on_the_bundle_does_not_free_it(held, direction):
    world, _ = held
    world.restore_state("held")
    R = world.data.xmat[world._fingers].reshape(3, 3)
    pull = 20.0 * (R[:, 1] if direction == "across the pads" else R[:, 2])
    # The pull acts on the bundle at the grip point (a force and its moment at the segment's
    # centre of mass), on the segment passing between the pads.
    p = world.grip_point()
    pts = world.cable_points("spc")
    a, b = pts[:-1], pts[1:]
    t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
    seg = int(np.argmin(np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1)))
    body = world._cables["spc"][seg]
    world.data.xfrc_applied[body, :3] = pull
    world.data.xfrc_applied[body, 3:] = np.cross(p - world.data.xipos[body], pull)
    world.step(world.joint_positions, n=300)
    between = axis_distance(world, "spc", world.grip_point())
    world.data.xfrc_applied[body] = 0.0
    world.step(world.joint_positions, n=100)
    r = 0.5 * world.board.cables["spc"].diameter
    assert between < r + world.board.fingers.pad_travel + 0.001, between
    assert np.all(world.pad_forces() > 1.0)  # still squeezed between both pads


def test_releasing_opens_the_pads_and_a_grasp_above_the_board_fails_saying_why(held):
    world, runner = held
    world.restore_state("held")
    world.release()
    world.step(world.joint_positions, n=50)
    assert world.grasped is None and np.all(world.pad_forces() == 0.0)
    runner.move_free(np.array([runner.tcp_position() + 0.05 * UP]), ALONG_Y)
    result = world.grasp()
    assert not result and world.grasped is None
    assert "no bundle between the fingers" in result.message
