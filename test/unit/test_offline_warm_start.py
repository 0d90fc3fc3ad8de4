"""Warm start: the new run starts from the source run's best path and its search
step × factor; a source of another task or path shape is refused saying what differs. Board
overrides for the perturbed board."""

from __future__ import annotations

import base64
import pickle
from dataclasses import replace
from pathlib import Path as FsPath

import numpy as np
import pytest
import yaml

from harness_learning.learning.learners import LearnerConfig, from_state
from harness_learning.learning.learners.box import BoxSpace
from harness_learning.learning.loop import LearningLoop, TrialOutcome, start_learner
from harness_learning.learning.memory import RunMemory
from harness_learning.learning.warm_start import load_warm_start, start_warm_learner
from harness_learning.sim.offline.board_overrides import PERTURBED_BOARD, apply_overrides
from harness_learning.sim.offline.learn import CONFIG
from harness_learning.tasks.path import Path, load_task, save_task

TASK = load_task(CONFIG / "tasks" / "spc1.yaml")


class ForceByDistance:
    """A cell whose contact force grows with the distance of the free points from a target
    (a smooth landscape with an optimum inside the boxes)."""

    def __init__(self, target: np.ndarray) -> None:
        self.target = target

    def prepare(self) -> None:
        pass

    def perform(self, path: Path, trial_index: int) -> TrialOutcome:
        d = float(np.linalg.norm(path.positions - self.target))
        forces = 1.0 + 100.0 * d + 0.1 * np.sin(np.linspace(0.0, 3.0, 100))
        return TrialOutcome(success=True, insertion=True, forces=forces, duration=1.0)


def _source_run(run_dir: FsPath, kind: str, task=TASK, trials: int = 12):
    memory = RunMemory(run_dir)
    config = LearnerConfig(kind=kind, population=4, elite=2, step=0.004, budget=trials,
                           seed=1, batch=4, reruns=1)
    learner = start_learner(memory, task, config, resume=False)
    space = BoxSpace(task.initial_path)
    target = space.path(np.full(space.dim, 0.5)).positions
    LearningLoop(learner, ForceByDistance(target), memory, task).run()
    return learner


@pytest.mark.parametrize("kind", ["cmaes", "bo", "ga"])
def test_warm_start_takes_the_best_path_and_the_scaled_step(tmp_path: FsPath, kind) -> None:
    source = _source_run(tmp_path / "sim", kind)
    warm = load_warm_start(tmp_path / "sim", TASK, factor=2.0)
    assert warm.path == source.result.path
    assert warm.mean_score == pytest.approx(source.result.mean_score)
    assert warm.trials == 12 and warm.source_kind == kind
    mean_bound = float(BoxSpace(TASK.initial_path).bounds.mean())
    state = source.state()
    if kind == "cmaes":
        sigma = pickle.loads(base64.b64decode(state["es"])).sigma
        assert warm.step == pytest.approx(2.0 * sigma * mean_bound)
    elif kind == "bo":
        assert warm.step == pytest.approx(2.0 * state["length"] * mean_bound)
    else:  # the GA has no adaptive step: the config's stays
        assert warm.step is None
    config = LearnerConfig(kind=kind, population=4, elite=2, step=0.01, budget=8, seed=2)
    learner = start_warm_learner(RunMemory(tmp_path / "robot"), TASK, config, warm)
    assert learner.state()["initial_path"] == warm.path.to_dict()
    if kind != "bo":
        assert learner.config.step == pytest.approx(warm.step or 0.01)
    bo = start_warm_learner(RunMemory(tmp_path / "robot_bo"), TASK,
                            replace(config, kind="bo"), warm)
    assert bo.config.trust_region == pytest.approx(
        min(1.0, warm.step / mean_bound) if warm.step else 1.0)
    if kind == "cmaes":  # its first candidate is the warm path itself, run on the new board
        first = learner.ask()[0]
        np.testing.assert_allclose(first.positions, warm.path.positions, atol=1e-12)
        restored = from_state(learner.state())
        assert [p.to_dict() for p in restored.ask()] == [p.to_dict() for p in learner.ask()]
    if kind != "ga":  # the first candidates lie around the best path, not the task's own
        z_best = BoxSpace(TASK.initial_path).z(warm.path)
        z_first = np.mean([BoxSpace(TASK.initial_path).z(p) for p in learner.ask()], axis=0)
        z_task = BoxSpace(TASK.initial_path).z(TASK.initial_path)
        assert np.linalg.norm(z_first - z_best) < np.linalg.norm(z_first - z_task)


class FailBeyond(ForceByDistance):
    """ForceByDistance, but a path farther than `limit` [m] from the target is not inserted."""

    def __init__(self, target: np.ndarray, limit: float) -> None:
        super().__init__(target)
        self.limit = limit

    def perform(self, path: Path, trial_index: int) -> TrialOutcome:
        if float(np.linalg.norm(path.positions - self.target)) > self.limit:
            return TrialOutcome(success=True, insertion=False, message="not inserted")
        return super().perform(path, trial_index)


def test_warm_start_ranks_the_source_paths_and_seeds_the_ga_generation(tmp_path: FsPath) -> None:
    """warm.paths: the best path first, then the other paths whose runs all succeeded, by mean
    score over their runs; a GA target's first generation re-executes its `elite` best of them
    and breeds only from them; its state keeps them (a resume asks the same)."""
    memory = RunMemory(tmp_path / "sim")
    config = LearnerConfig(kind="ga", population=4, elite=2, step=0.02, budget=16, seed=3)
    learner = start_learner(memory, TASK, config, resume=False)
    space = BoxSpace(TASK.initial_path)
    target = space.path(np.full(space.dim, 0.3)).positions
    start = float(np.linalg.norm(TASK.initial_path.positions - target))
    LearningLoop(learner, FailBeyond(target, 1.05 * start), memory, TASK).run()
    trials = memory.read_trials()
    assert any(not t.result.ok for t in trials) and any(t.result.ok for t in trials)
    warm = load_warm_start(tmp_path / "sim", TASK)
    assert warm.paths[0] == learner.result.path == warm.path
    runs: dict[str, list] = {}
    for t in trials:
        runs.setdefault(str(t.result.path.to_dict()), []).append(t.result)
    means = {k: np.mean([r.score for r in rs]) for k, rs in runs.items()
             if all(r.ok for r in rs)}
    assert len(warm.paths) == len(means)  # every path that never failed, no other
    ranked = [means[str(p.to_dict())] for p in warm.paths[1:]]
    assert ranked == sorted(ranked, reverse=True)
    target_config = replace(config, population=6, elite=3, seed=5)
    ga = start_warm_learner(RunMemory(tmp_path / "robot"), TASK, target_config, warm)
    first = ga.ask()
    assert first[:3] == list(warm.paths[:3]) and len(first) == 6
    for child in first[3:]:  # each child moves one point of one of the three parents
        assert min(int(np.sum(np.any(child.positions != p.positions, axis=1)))
                   for p in warm.paths[:3]) == 1
    assert type(ga).from_state(ga.state()).ask() == first
    cold = start_learner(RunMemory(tmp_path / "cold"), TASK, target_config, resume=False)
    assert cold.ask()[0] == TASK.initial_path  # without a warm start: the task's path


def test_warm_start_refuses_another_task_or_path_shape(tmp_path: FsPath) -> None:
    _source_run(tmp_path / "sim", "cmaes", trials=4)
    other = load_task(CONFIG / "tasks" / "tpc1.yaml")
    with pytest.raises(ValueError, match="learned task 'spc1', not 'tpc1'"):
        load_warm_start(tmp_path / "sim", other)
    fewer = replace(TASK, n_points=TASK.n_points - 1,
                    waypoints=tuple(w for w in TASK.waypoints if w.index < TASK.n_points - 1))
    with pytest.raises(ValueError, match=f"{TASK.n_points} points instead of "
                                         f"{TASK.n_points - 1}"):
        load_warm_start(tmp_path / "sim", fewer)
    wider = replace(TASK, default_bound=2.0 * TASK.default_bound)
    with pytest.raises(ValueError, match="another shape.*bound"):
        load_warm_start(tmp_path / "sim", wider)
    with pytest.raises(ValueError, match="not a run directory"):
        load_warm_start(tmp_path / "nothing", TASK)
    with pytest.raises(ValueError, match="factor must be a number > 0"):
        load_warm_start(tmp_path / "sim", TASK, factor=0.0)


def test_perturbed_board_overrides_scale_the_named_entries() -> None:
    raw = yaml.safe_load((CONFIG / "board.yaml").read_text())
    out = apply_overrides(raw, PERTURBED_BOARD)
    assert out["fingers"]["pad_friction"] == pytest.approx(1.3 * raw["fingers"]["pad_friction"])
    assert out["contact"]["friction"][0] == pytest.approx(1.3 * raw["contact"]["friction"][0])
    assert out["contact"]["friction"][1:] == raw["contact"]["friction"][1:]
    for name, cable in raw["cables"].items():
        assert out["cables"][name]["bend_stiffness"] == pytest.approx(
            1.3 * cable["bend_stiffness"])
    assert raw["fingers"]["pad_friction"] != out["fingers"]["pad_friction"]  # a copy
    assert apply_overrides(raw, ["fingers.grasp=weld"])["fingers"]["grasp"] == "weld"
    for bad, message in (("fingers.pad_frictoin*=1.3", "no 'pad_frictoin'"),
                         ("fingers.grasp*=2", "not a number to scale"),
                         ("fingers.pad_friction*=x", "factor x is not a number"),
                         ("fingers", "not KEY=VALUE")):
        with pytest.raises(ValueError, match=message):
            apply_overrides(raw, [bad])


def test_save_task_round_trip_keeps_the_shape(tmp_path: FsPath) -> None:
    """The run directory's task.yaml (what warm start compares) has the task's shape."""
    save_task(TASK, tmp_path / "task.yaml")
    assert load_task(tmp_path / "task.yaml").initial_path.mutable_indices == \
        TASK.initial_path.mutable_indices


def test_supervisor_takes_the_warm_start_parameters() -> None:
    from harness_learning.ros.supervisor_params import SupervisorParams

    base = {"task_file": "t.yaml", "run_dir": "r", "learner_config": "l.yaml",
            "camera_config": "c.yaml"}
    params = SupervisorParams(**base, warm_start="/sim/run", warm_start_factor=0.5)
    assert (params.warm_start, params.warm_start_factor) == ("/sim/run", 0.5)
    with pytest.raises(ValueError, match=r"~warm_start_factor must be in \[0.001, 1000.0\]"):
        SupervisorParams(**base, warm_start_factor=0.0)
    launch = (CONFIG.parent / "launch" / "learn.launch").read_text()
    assert '<param name="warm_start" value="$(arg warm_start)"/>' in launch
