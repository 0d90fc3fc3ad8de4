"""The world's divergence guard (harness_learning.sim.fault): a simulation that blows up raises
SimulationFault naming MuJoCo's warning, the physics step and the simulated time, instead of
MuJoCo's silent reset to the initial pose; a restored state steps again."""

from __future__ import annotations

import numpy as np
import pytest
from sim_probe import patient_robot

from harness_learning.sim import SimulationFault, World, load_board_config
from harness_learning.sim.config import default_board_yaml
from harness_learning.sim.runner import Runner


@pytest.fixture(scope="module")
def world():
    w = World(load_board_config(default_board_yaml()), robot=patient_robot(), noise=False)
    w.save_state("before")
    yield w
    w.close()


def blow_up(world: World) -> SimulationFault:
    """Push one segment of the SPC with 1e12 N: its acceleration is far beyond 1e10."""
    body = world._cables["spc"][5]
    world.data.xfrc_applied[body, :3] = [0.0, 0.0, 1e12]
    try:
        with pytest.raises(SimulationFault) as caught:
            world.step(world.joint_positions, n=20)
    finally:
        world.data.xfrc_applied[:] = 0.0
    return caught.value


def test_a_huge_force_on_a_cable_segment_raises_a_fault_naming_the_warning_step_and_time(world):
    world.restore_state("before")
    steps, time = world.steps, world.time
    fault = blow_up(world)
    assert isinstance(fault, RuntimeError)
    assert fault.warning == "mjWARN_BADQACC"
    assert fault.step == steps + 1  # the first step already diverges
    assert fault.time == pytest.approx(time)  # at the start of the step, as MuJoCo prints it
    text = str(fault)
    assert "mjWARN_BADQACC" in text and f"physics step {fault.step}" in text
    assert f"t = {fault.time:.4f} s" in text and "reset the world" in text
    # The world stays as MuJoCo left it (reset to the model's pose, clock near 0) and refuses
    # to step or to be saved until a state is restored.
    assert world.time < 2 * world.dt
    with pytest.raises(SimulationFault, match="was not restored since"):
        world.step(world.joint_positions)
    with pytest.raises(SimulationFault, match="was not restored since"):
        world.save_state("broken")


def test_restoring_a_saved_state_after_a_fault_gives_back_a_world_that_steps(world):
    world.restore_state("before")
    expected = world.cable_points("spc")
    blow_up(world)
    world.restore_state("before")
    np.testing.assert_array_equal(world.cable_points("spc"), expected)
    world.step(world.joint_positions, n=50)
    assert np.abs(world.cable_points("spc") - expected).max() < 1e-3
    # A second fault is noticed too (MuJoCo's reset zeroes its counters, then counts one).
    assert blow_up(world).warning == "mjWARN_BADQACC"
    world.restore_state("before")
    world.step(world.joint_positions, n=10)


def test_a_trial_that_diverges_fails_with_the_fault_s_message_and_the_next_one_runs(world):
    world.restore_state("before")
    runner = Runner(world)
    runner.prepare("spc1")
    task = runner.task("spc1")
    points = np.asarray(task.initial_path.positions)
    body = world._cables["spc"][5]
    world.data.xfrc_applied[body, :3] = [0.0, 0.0, 1e12]
    result = runner.execute(points, task.orientation, task.speed)
    world.data.xfrc_applied[:] = 0.0
    assert not result.success and "simulation fault: mjWARN_BADQACC" in result.message
    again = runner.run_task("spc1")
    assert again.success, again.message
