"""Contact behaviours that do not hinge on a CPU's last bits (friction grasp, the packaged board).

MuJoCo's results differ in the last bits between CPUs; a state that a perturbation of 1e-9
changes is not a stable state. So every check here runs from each task's start state as the
chain leaves it and from copies of it with every qpos entry nudged by 1e-9 and 1e-6 [m, rad]
(test_sim_grasp adds 1e-7 on its held state): pulls of 5–40 N on the held bundle in six
directions never make the world diverge, pulls up to 20 N across the pads or out of the
fingertips (or into the fingers) never free it, and each task's initial path still inserts
its bundle, pushing the clip's lips aside, which close again.
The worst margins are printed (pytest -s) for docs/sim_parameters.md.
"""

from __future__ import annotations

import numpy as np
import pytest
from sim_probe import ACROSS, PULLS, ProbedWorld, nudge, pull_held_bundle

from harness_learning.sim import load_board_config
from harness_learning.sim.config import default_board_yaml
from harness_learning.sim.runner import TASK_ORDER, Runner, task_positions

PERTURBATIONS = (0.0, 1e-9, 1e-6)  # [m, rad] std of the nudge of every qpos entry
PULL_FORCES = (5.0, 20.0, 40.0)  # [N] all below the 60 N force limit
HOLD_UP_TO = 20.0  # [N] pulls across the pads / out of the fingertips that must not free it
LIPS_PUSHED = 0.004  # [m] a lip deflection that shows the bundle went past the lips
LIPS_CLOSED = 0.0005  # [m] a lip this close to rest has closed over the bundle


@pytest.fixture(scope="module")
def chain():
    """A world with every task's start state saved (the chain spc1 → … → epc2 of initial
    paths) and a Runner on it."""
    world = ProbedWorld(load_board_config(default_board_yaml()), noise=False)
    runner = Runner(world)
    for name in TASK_ORDER:
        runner.prepare(name)
    yield world, runner
    world.close()


def start_perturbed(world, runner: Runner, name: str, scale: float, seed: int) -> None:
    runner.prepare(name)
    if scale > 0.0:
        nudge(world, scale, seed)


@pytest.mark.parametrize("name", TASK_ORDER)
def test_pulls_up_to_40_n_never_diverge_and_20_n_across_never_free_the_bundle(chain, name):
    world, runner = chain
    worst: dict[str, float] = {}
    problems = []
    for k, scale in enumerate(PERTURBATIONS):
        for force in PULL_FORCES:
            for direction in PULLS:
                start_perturbed(world, runner, name, scale, seed=k)
                out = pull_held_bundle(world, force, direction)
                case = f"{force:g} N {direction} from a {scale:g} nudge"
                if out.diverged is not None:
                    problems.append(f"{case}: diverged ({out.diverged})")
                elif direction in ACROSS and force <= HOLD_UP_TO:
                    worst[direction] = min(worst.get(direction, np.inf), out.margin)
                    if out.freed:
                        problems.append(f"{case}: freed ({out.distance * 1e3:.1f} mm, pads "
                                        f"{np.round(out.pad_forces, 2).tolist()} N)")
    print(f"\n{name} worst margin to freed [mm]: "
          + ", ".join(f"{d} {m * 1e3:.2f}" for d, m in worst.items()))
    assert not problems, problems


@pytest.mark.parametrize("name", TASK_ORDER)
def test_each_initial_path_inserts_past_the_lips_from_perturbed_starts(chain, name):
    world, runner = chain
    task = runner.task(name)
    clip = list(world.board.clips).index(task.clip)
    column = 1 + 6 + 1 + clip  # time, wrench, penetration, then each clip's lip deflection
    pushed, closed = [], []
    for k, scale in enumerate((1e-9, 1e-6)):
        start_perturbed(world, runner, name, scale, seed=10 + k)
        world.start_probe()
        result = runner.execute(task_positions(task), task.orientation, task.speed,
                                force_limit=None)
        rows = world.stop_probe()
        assert result.success, (scale, result.message)
        assert world.cable_in_clip(task.cable, task.clip), scale
        pushed.append(rows[:, column].max())
        closed.append(world.clip_deflection(task.clip))
    print(f"\n{name} lip deflection [mm]: pushed {min(pushed) * 1e3:.2f} at least, "
          f"after {max(closed) * 1e3:.3f} at most")
    assert min(pushed) > LIPS_PUSHED, pushed
    assert max(closed) < LIPS_CLOSED, closed
