"""The learning loop's cell on the simulated world, without ROS: trials in worker processes.

Each worker process builds its own :class:`~harness_learning.sim.World` from the board config
(with the run's overrides) and a :class:`~harness_learning.sim.runner.Runner`, and puts it in
the task's start state once (:func:`setup_worker`). A trial (:func:`world_trial`) is what
SimCell does through sim_node, done on the world directly: the runner executes the path with
the learning server's code (tare, force-limit stop, resampling, measured waypoint times) and
the trial's noise seed, the bundle is released and left to settle, the insertion is the
world's ground truth ``cable_in_clip`` (the simulated camera's mask is not rendered), and the
start state is restored.

A diverging simulation (sim.fault.SimulationFault) is never the path's result: the start state
is restored and the trial run once more with the same noise seed; a second fault ends it as a
failed trial whose line in trials.jsonl says ``"failure": "simulation fault"`` (and
``"simulation_faults"``: how many of its runs faulted, also when the re-run went through).

Worker-count independence: trial k of a run gets the noise seed
:func:`trial_noise_seed` (run seed, k), whichever worker performs it, and every worker's
start state is built the same way from a fresh world; :class:`WorldCell.perform_batch`
returns the outcomes in the candidates' order. So 1 and N workers make the same trials.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path as FsPath
from typing import Any

import numpy as np
import yaml

from harness_learning.learning.loop import TrialOutcome
from harness_learning.learning.memory import SIMULATION_FAULT
from harness_learning.sim.offline.board_overrides import apply_overrides
from harness_learning.tasks.path import Path

SETTLE_TIME = 0.3  # [s] of simulated time after the release, before the clip is checked
FAULT_RUNS = 2  # runs of a trial whose simulation faults: the first and one re-run
NOISE_SEED_STRIDE = 1_000_000  # trial noise seeds of run seed s: s·stride + k


def trial_noise_seed(run_seed: int, trial_index: int) -> int:
    """The sensor-noise seed of trial `trial_index` (0-based) of a run with `run_seed`."""
    return int(run_seed) * NOISE_SEED_STRIDE + int(trial_index)


#: done_paths of a WorldSpec: ((task, ((x, y, z), ...)), ...) [m] in panda_link0, hashable.
DonePaths = tuple[tuple[str, tuple[tuple[float, float, float], ...]], ...]


def done_paths_spec(paths: Mapping[str, Any]) -> DonePaths:
    """{task: positions (M, 3) [m]} as WorldSpec.done_paths (plain floats, sorted by task)."""
    return tuple((str(name), tuple((float(x), float(y), float(z))
                                   for x, y, z in np.asarray(points, dtype=float).reshape(-1, 3)))
                 for name, points in sorted(paths.items()))


@dataclass(frozen=True)
class WorldSpec:
    """What every worker builds: board_file (board.yaml) changed by board_overrides (see
    harness_learning.sim.offline.board_overrides), the task (a name in tasks_dir or a .yaml
    path), the sensor noise on or off, world_seed (the world's own noise stream while the start
    states are built), done_paths (:func:`done_paths_spec`: the path of each named earlier task
    whose run builds its ``<task>_done`` state, e.g. the learned paths of the sub-paths learned
    before in a harness; tasks not named: their initial paths; see
    harness_learning.sim.runner.Runner), task_order (the tasks of tasks_dir in harness order,
    the chain of their initial_state; empty: the thesis' six, Runner.TASK_ORDER). Picklable,
    hashable; two specs are equal only with the same done paths, so a worker rebuilds its start
    state when they change."""

    board_file: str
    task: str
    tasks_dir: str | None = None
    board_overrides: tuple[str, ...] = ()
    noise: bool = True
    world_seed: int = 0
    done_paths: DonePaths = ()
    task_order: tuple[str, ...] = ()

    def board(self) -> Any:
        """The BoardConfig (overrides applied); raises naming the bad key or value."""
        from harness_learning.sim.config import board_config_from_dict

        raw = yaml.safe_load(FsPath(self.board_file).read_text())
        return board_config_from_dict(apply_overrides(raw, self.board_overrides))

    def done_positions(self) -> dict[str, np.ndarray]:
        """{task: positions (M, 3) [m]} of done_paths (Runner's done_paths)."""
        return {name: np.array(points, dtype=float) for name, points in self.done_paths}

    def same_world(self, other: WorldSpec | None) -> bool:
        """True when `other` builds the same world (board, overrides, tasks, noise, seed):
        only its task and done paths may differ, so a worker keeps its world and its states
        that the changed done paths do not touch (Runner.set_done_paths)."""
        return other is not None and replace(other, task=self.task,
                                             done_paths=self.done_paths) == self


@dataclass(frozen=True)
class TrialJob:
    """One trial for a worker: positions (N_p, 3) [m] in the task frame, its noise seed."""

    spec: WorldSpec
    positions: np.ndarray
    noise_seed: int


class _Worker:
    """This process' world and runner, in the task's start state."""

    spec: WorldSpec | None = None
    runner: Any = None


def setup_worker(spec: WorldSpec) -> None:
    """Build this process' world and its task's start state (a worker's initializer). A
    worker whose world is spec's (:meth:`WorldSpec.same_world`: only the task or the done
    paths changed, as from one sub-path of a harness to the next) keeps it and the named
    states that stay valid; the rest is built again (Runner.set_done_paths). Either way the
    start state is the same: states are built from restored states, and the sensor noise,
    the only part of a world's history they could see, moves no body (a force-limit stop
    while a state is built fails it with an error, it does not change it)."""
    from harness_learning.sim import World
    from harness_learning.sim.runner import TASK_ORDER, Runner

    if spec.same_world(_Worker.spec):
        runner = _Worker.runner
        runner.set_done_paths(spec.done_positions())
    else:
        world = World(spec.board(), seed=spec.world_seed, noise=spec.noise)
        runner = Runner(world, tasks_dir=spec.tasks_dir, done_paths=spec.done_positions(),
                        task_order=spec.task_order or TASK_ORDER)
    _Worker.spec = None  # a failure below leaves no half-built world behind as spec's
    runner.prepare(spec.task)
    _Worker.spec, _Worker.runner = spec, runner


@dataclass(frozen=True)
class _Run:
    """One run of a trial from the start state: the runner's result, the insertion, why it
    failed, its laps [s] (execute, picture), and the simulation fault's text if one ended it."""

    result: Any
    inserted: bool
    message: str
    laps: dict[str, float]
    fault: str = ""


def _run_once(job: TrialJob) -> _Run:
    """One run of the job's path from the world's current (start) state."""
    from harness_learning.sim.fault import SimulationFault

    runner = _Worker.runner
    world = runner.world
    task = runner.task(job.spec.task)
    t0 = time.monotonic()
    try:
        result = runner.run_task(job.spec.task, np.asarray(job.positions, dtype=float),
                                 noise_seed=job.noise_seed)
    except SimulationFault as error:  # outside the motion (the tare's rest, a transit)
        return _Run(None, False, str(error), {"execute": time.monotonic() - t0}, str(error))
    t1 = time.monotonic()
    if not result.success:
        fault = result.message if result.message.startswith(SIMULATION_FAULT) else ""
        return _Run(result, False, f"execute failed: {result.message}", {"execute": t1 - t0},
                    fault)
    try:
        if world.grasped is not None:
            world.release()
        world.step(world.joint_positions, n=max(1, round(SETTLE_TIME / world.dt)))
    except SimulationFault as error:
        return _Run(result, False, str(error), {"execute": t1 - t0}, str(error))
    inserted = bool(world.cable_in_clip(task.cable, task.clip))
    return _Run(result, inserted, "" if inserted else f"not inserted in {task.clip}",
                {"execute": t1 - t0, "picture": time.monotonic() - t1})


def world_trial(job: TrialJob) -> TrialOutcome:
    """One trial in this process' world (see the module docstring)."""
    if _Worker.spec != job.spec:
        setup_worker(job.spec)
    runner = _Worker.runner
    cpu0 = time.process_time()
    faults = 0
    for _ in range(FAULT_RUNS):
        run = _run_once(job)
        t2 = time.monotonic()
        runner.prepare(job.spec.task)  # back to the start state: no half-reset world stays
        if not run.fault:
            break
        faults += 1
    laps = {**run.laps, "restore": time.monotonic() - t2}
    extra: dict[str, Any] = {"noise_seed": job.noise_seed, "worker": os.getpid(),
                             "worker_cpu": time.process_time() - cpu0}
    if faults:
        extra["simulation_faults"] = faults
    if run.fault:  # every run faulted: a failed trial of its own category
        extra["failure"] = SIMULATION_FAULT
        return TrialOutcome(success=False, insertion=False, message=run.fault, timing=laps,
                            extra=extra)
    result = run.result
    times = np.asarray(result.waypoint_times, dtype=float)
    bias = np.asarray(result.bias, dtype=float)
    extra["bias"] = {"force": bias[:3].tolist(), "torque": bias[3:].tolist()}
    return TrialOutcome(
        success=bool(result.success), insertion=run.inserted,
        forces=np.asarray(result.forces if result.success else [], dtype=float),
        duration=float(result.duration),
        waypoint_times=times if times.size == len(job.positions) and result.success else None,
        message=run.message,
        # the runner's duration: the stop's sample time after a force-limit or other stop,
        # the motion's end when it ran to the end (then not inserted)
        failure_time=None if result.success and run.inserted else float(result.duration),
        timing=laps, extra=extra)


class WorldCell:
    """The cell of the offline loop: trials in `pool` (a WorkerPool or RayPool set up with
    :func:`setup_worker` and `spec`), noise seeds from `run_seed`."""

    def __init__(self, spec: WorldSpec, pool: Any, run_seed: int) -> None:
        self.spec, self.pool, self.run_seed = spec, pool, int(run_seed)

    def prepare(self) -> None:
        """The workers build their worlds when the pool starts; nothing more to do."""

    def perform(self, path: Path, trial_index: int) -> TrialOutcome:
        return self.perform_batch([path], trial_index)[0]

    def perform_batch(self, paths: Sequence[Path], first_index: int) -> list[TrialOutcome]:
        """The outcomes of `paths` in their order; trial first_index + k for the k-th."""
        jobs = [TrialJob(self.spec, p.positions, trial_noise_seed(self.run_seed, first_index + k))
                for k, p in enumerate(paths)]
        return self.pool.map(world_trial, jobs)
