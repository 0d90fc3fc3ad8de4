"""The fingers' friction grasp in the MuJoCo world, without ROS (thesis ch. 2.4).

The bundle lies on the board; the fingers close on it near its connector block, lift it and
move along it: it slides through the pads against their friction (2 · preload · friction),
the strikers keep it between the fingers, the wrist sensor reads the drag.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from sim_probe import ProbedWorld, axis_distance, nudge, pull_held_bundle

from harness_learning.sim import load_board_config
from harness_learning.sim.config import default_board_yaml
from harness_learning.sim.runner import Runner

ALONG_Y = (0.7071068, 0.7071068, 0.0, 0.0)  # TCP x, y, z, w: fingers down, pads across y
GRASP = np.array([0.465, 0.14, 0.004])  # [m] on the SPC, 0.10 m from its connector block
UP = np.array([0.0, 0.0, 1.0])
PERTURBATIONS = (0.0, 1e-9, 1e-7, 1e-6)  # [m, rad] std of the nudge of every qpos entry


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


@pytest.mark.parametrize("scale", PERTURBATIONS)
def test_slide_force_along_the_bundle_is_preload_times_friction_times_two_pads(held, scale):
    world, runner = held
    world.restore_state("held")
    if scale:
        nudge(world, scale, seed=2)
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
    print(f"\ndrag {drag:.2f} N = {drag / expected:.3f} x 2 · preload · friction")
    assert drag == pytest.approx(expected, rel=0.2), (drag, expected)
    # It slid: the fingers are 0.12 m further along the bundle, still on its axis.
    assert axis_distance(world, "spc", world.grip_point()) < 0.003


@pytest.mark.parametrize("scale", PERTURBATIONS)
@pytest.mark.parametrize("direction", ["+pad normal", "-pad normal", "out of the fingertips"])
def test_a_20_n_pull_on_the_bundle_does_not_free_it(held, direction, scale):
    """From the held state and copies nudged by 1e-9 … 1e-6 [m, rad] (a state that a CPU's last
    bits change is not a stable one): pulled at the grip point, the bundle stays between the
    pads, squeezed by both."""
    world, _ = held
    world.restore_state("held")
    if scale:
        nudge(world, scale, seed=1)
    out = pull_held_bundle(world, 20.0, direction)
    assert out.diverged is None, out.diverged
    assert not out.freed, (out.distance, out.pad_forces)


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


def finger_contact_force(world) -> np.ndarray:
    """(3,) [N] sum of the contact forces the bundles exert on the pads and strikers, in the
    sensor frame."""
    m, d = world.model, world.data
    fingers = set(world.fingers.pad_geoms.tolist())
    total, f6 = np.zeros(3), np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        if c.geom1 in fingers or c.geom2 in fingers:
            mujoco.mj_contactForce(m, d, i, f6)
            on_geom2 = c.frame.reshape(3, 3).T @ f6[:3]  # the normal points from geom1 to 2
            total += on_geom2 if c.geom2 in fingers else -on_geom2
    return total @ d.xmat[world._fingers].reshape(3, 3)


def finger_inertial_force(world) -> np.ndarray:
    """(3,) [N] m · a of the bodies below the sensor (fingers, pads), gravity excluded (the
    sensor is tared), in the sensor frame."""
    m, d = world.model, world.data
    mujoco.mj_rnePostConstraint(m, d)  # d.cacc: com-based accelerations, gravity included
    total = np.zeros(3)
    for b in (world._fingers, *world.fingers.pad_bodies):
        a = d.cacc[b, 3:] + np.cross(d.cacc[b, :3], d.xipos[b] - d.subtree_com[0])
        total += m.body_mass[b] * (a + m.opt.gravity)
    return total @ d.xmat[world._fingers].reshape(3, 3)


def test_the_wrist_sensor_reads_the_pads_and_strikers_contact_forces_while_sliding(held):
    """The F/T sensor between hand and fingers sees the friction and the pad forces: its
    tared reading balances the contact forces on the fingers plus the fingers' own m · a."""
    world, runner = held
    world.restore_state("held")
    start = runner.tcp_position()
    world.extra = lambda: np.r_[finger_contact_force(world), finger_inertial_force(world)]
    world.start_probe()
    result = runner.execute(np.array([start, start - np.array([0.0, 0.08, 0.0])]), ALONG_Y,
                            0.05, force_limit=None)
    rows = world.stop_probe()
    world.extra = None
    assert result.success, result.message
    steady = rows[len(rows) // 3: -len(rows) // 6]
    sensor, contacts, inertia = steady[:, 1:4], steady[:, -6:-3], steady[:, -3:]
    assert np.abs(contacts[:, 0]).mean() > 3.0  # [N] sliding: the drag along the bundle
    error = np.linalg.norm(sensor + contacts - inertia, axis=1)  # [N] (it reads the reaction)
    # What is left: the jerks as the bundle's segment joints pass the pads, each within a step
    # (measured 2026-12-24: mean 0.30–0.38 N, p90 0.49–0.58 N): under a tenth of the drag on
    # average, under 15 % of it nine times in ten.
    drag = np.abs(contacts[:, 0]).mean()
    print(f"\nsensor - contacts - m·a: mean {error.mean():.3f} N, p90 "
          f"{np.percentile(error, 90):.3f} N of a {drag:.2f} N drag")
    assert error.mean() < 0.10 * drag and np.percentile(error, 90) < 0.15 * drag, (
        error.mean(), np.percentile(error, 90), drag)
