"""learn_offline --harness: the whole harness learned in the simulated world, without ROS.

    rosrun harness_learning learn_offline --harness [--harness-config config/harness.yaml | \\
        --board BOARD.yaml] --run-dir DIR --workers N --budget B --seed S [--resume] \\
        [--stop-after K]

The harness: --harness-config's (default config/harness.yaml, the hand-made tasks of the
thesis' board); with --board and no --harness-config, the board file's own, generated as
plan_board does (harness_learning.harness.generation) into DIR/board_plan (harness.yaml,
tasks/), the world built from that board. A board it refuses ends the command with exit 2
naming the field and the value, nothing written; a resume generates it again and refuses a
DIR/board_plan that differs (the board changed since the run began), leaving it as it is.

What harness.launch (harness_learning.ros.harness_supervisor) does, with the offline loop
(:class:`~harness_learning.sim.offline.learn.OfflineLearning`, its worker processes) and the
same bookkeeping (:class:`harness_learning.harness.directory.HarnessDir`): DIR has harness.launch's
layout (harness.yaml, harness_state.json, DIR/<task>/ in learn.launch's format,
final/final.jsonl, report.md), so ``rosrun harness_learning report DIR`` and a resume (either
command's) work on it.

Learning: the sub-paths of the harness config in order (a resume skips the finished ones; the
one in progress continues from its checkpoint: no finished trial is lost or repeated). Each
learns from the state the earlier sub-paths' *learned* paths (HarnessDir.learned_path, their
best_path.yaml) leave: its WorldSpec carries them as done_paths, and every worker's runner
builds the ``<task>_done`` states by executing them (harness_learning.sim.runner.Runner: a
sub-path 2 starts in its sub-path 1's ``_done`` state, fingers closed; a later cable's sub-path
1 from the previous ``_done`` state with the fingers released and closed again on its bundle
at its start, Runner.approach_and_grasp — how that corresponds to the ROS supervisor's
release / MoveTo / down / grasp is in Runner.prepare's docstring). So the task files' chain must
be the plan's order: each sub-path's ``initial_state`` the previous sub-path's ``_done`` (the
first: none), else the harness is refused naming the file and field. A progress line per trial
names the sub-path, the trial and the ETA of the whole harness (harness_dir.harness_eta).

The final run, in this process' own world: from the harness start (the first sub-path's start
state), each cable's two learned sub-paths joined (HarnessDir.cable_path) executed as one
path (Runner.execute, the learning's force limit and settle), the fingers released, the world
left to settle, then ``World.cable_in_clip`` (the ground truth standing for the top camera)
for every clip of every routed cable; the next cable's bundle is then grasped at its start
(Runner.approach_and_grasp). Each cable is a line of final/final.jsonl (HarnessDir.append_final,
the fields of the ROS final run). A final run resumed at cable k starts from cable k's learning
start state (the earlier cables routed by their learned sub-paths), as harness.launch's does.
Cable k's sensor noise is that of trial FINAL_TRIAL_INDEX + k of the run seed.

Exit status: 0 only when the final run is done and every insertion was confirmed; 2 for a board
--board refuses; 1 on a bad argument, config or directory, a failure, or an insertion not
confirmed (the line names the cable and the clip; the directory stays consistent, a resume runs
that cable again only when its line was not written); 3 when --stop-after stopped the learning;
130 on Ctrl-C (the finished trials are kept; --resume continues).
"""

from __future__ import annotations

import argparse
import sys
import time
from contextlib import ExitStack
from dataclasses import replace
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from harness_learning.board.fields import BoardConfigError
from harness_learning.harness import directory as harness_dir
from harness_learning.harness import generation
from harness_learning.harness import plan as harness_plan
from harness_learning.learning.learners import load_learner_config
from harness_learning.learning.loop import Trial
from harness_learning.learning.trial_log import TrialClock, stop_line
from harness_learning.sim.offline import learn
from harness_learning.sim.offline.learn import (
    OfflineLearning,
    ended_by,
    evaluation_runs,
    make_pool,
)
from harness_learning.sim.offline.world_cell import SETTLE_TIME, WorldSpec, trial_noise_seed

FINAL_TRIAL_INDEX = 500_000  # final-run cable k: the noise of trial FINAL_TRIAL_INDEX + k
PATH_SETTLE = 0.2  # [s] holding the path's last point before the release (Runner.run_task's)
STOPPED = 3  # exit status when --stop-after stopped the learning
BOARD_PLAN = generation.PLAN_DIR  # DIR/board_plan: the harness generated from --board


def _hms(seconds: float) -> str:
    s = max(0, round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class OfflineSubPath(OfflineLearning):
    """The offline learning of one sub-path of `owner`'s harness, from the state the learned
    paths before it leave, with a progress line for the whole harness."""

    def __init__(self, args: argparse.Namespace, owner: OfflineHarness,
                 sub: harness_plan.SubPath) -> None:
        self.owner, self.sub = owner, sub
        super().__init__(args, owner.done_paths(sub))
        # the runner's names (<task>_start, <task>_done), the task files of the plan
        self.spec = replace(self.spec, task=sub.name, tasks_dir=str(sub.file.parent),
                            task_order=tuple(owner.plan.names))
        self.interrupted = owner.stop_requested

    def on_trial(self, trial: Trial, clock: TrialClock) -> None:
        super().on_trial(trial, clock)
        o = self.owner
        o.trials_run += 1
        done = self.learner.trials - self._done_at_start
        per_trial = (time.monotonic() - self._started) / max(1, done)
        budget = self.learner.config.budget
        eta = harness_dir.harness_eta(o.plan, o.state, self.sub.name, trial.index + 1, budget,
                                  per_trial)
        print(f"harness: sub-path {self.sub.index + 1}/{len(o.plan.sub_paths)} "
              f"{self.sub.name}, trial {trial.index + 1}/{budget}; ETA of the harness "
              f"{_hms(eta)}", flush=True)


class OfflineHarness:
    """The harness of `args` (learn.parser with --harness); see the module docstring."""

    def __init__(self, args: argparse.Namespace) -> None:
        if args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
        if args.stop_after < 0:
            raise ValueError(f"--stop-after must be >= 0 trials, got {args.stop_after}")
        for flag, value in (("--task", args.task), ("--warm-start", args.warm_start)):
            if value:
                raise ValueError(f"{flag} {value!r} does not go with --harness (the harness "
                                 "config names the tasks; each starts from its initial path)")
        self.args = args = harness_sources(args)  # BoardConfigError: a board --board refuses
        self.plan = harness_plan.load_plan(args.harness_config)  # refused before anything moves
        _check_chain(self.plan)
        WorldSpec(str(args.board), self.plan.names[0],
                  board_overrides=tuple(args.board_override)).board()  # a bad board: refused
        self.dir = harness_dir.HarnessDir(args.run_dir, self.plan)
        self.state = self.dir.begin(args.resume)
        self.seed = load_learner_config(args.learner_config,
                                        seed=None if args.seed < 0 else args.seed).seed
        self.trials_run = 0  # learning trials finished by this call

    def stop_requested(self) -> bool:
        """True once this call's trials reach --stop-after (0: never)."""
        return 0 < self.args.stop_after <= self.trials_run

    def done_paths(self, sub: harness_plan.SubPath) -> dict[str, np.ndarray]:
        """{task: learned positions (M, 3) [m]} of the sub-paths before `sub`."""
        return {s.name: self.dir.learned_path(s.name).positions for s in self.plan.before(sub.name)}

    def _sub_args(self, sub: harness_plan.SubPath, resume: bool) -> argparse.Namespace:
        return argparse.Namespace(**{**vars(self.args), "task": sub.name,
                                     "tasks_dir": str(sub.file.parent),
                                     "run_dir": str(self.dir.run_dir(sub.name)),
                                     "resume": resume, "warm_start": "", "harness": False,
                                     "evaluation_runs": evaluation_runs(self.args)})

    # --- learning ----------------------------------------------------------------------

    def learn(self) -> bool:
        """Every sub-path not finished, in order (one pool of workers for all: a worker keeps
        its world from one sub-path to the next); False when stopped (--stop-after)."""
        with ExitStack() as stack:
            pool: Any = None
            while True:
                step = self.dir.next_step(self.state)
                if step.kind != "learn":
                    return True
                sub = step.sub_path
                assert sub is not None
                if self.stop_requested():
                    return False
                print(f"harness: sub-path {sub.index + 1}/{len(self.plan.sub_paths)} "
                      f"{sub.name} ({'resumed from its checkpoint' if step.resume else 'new'}"
                      f", from the learned paths of {[s.name for s in self.plan.before(sub.name)]}"
                      ")", flush=True)
                learning = OfflineSubPath(self._sub_args(sub, step.resume), self, sub)
                print(learning.describe(), flush=True)
                if pool is None:
                    pool = stack.enter_context(make_pool(self.args.backend, self.args.workers,
                                                         learning.spec, self.args.ray_address))
                reasons = learning.run(pool)
                if "shutdown" in reasons:
                    return False
                if not self.args.no_report:
                    from harness_learning.learning import report

                    report.write_report(self.dir.run_dir(sub.name))
                self.state = self.dir.finish_sub_path(self.state, sub.name, reasons)
                print(f"harness: {sub.name} learned ({stop_line(reasons)})", flush=True)

    # --- the final run -----------------------------------------------------------------

    def final_run(self) -> list[str]:
        """Each cable's learned path as one path, cable after cable; the insertions not
        confirmed ("<cable>/<clip> (after cable C)")."""
        step = self.dir.next_step(self.state)
        if step.kind == "done":
            return _missed(self.dir.final_records())
        if step.kind != "final":
            raise RuntimeError(f"final run before every sub-path is learned (next: "
                               f"{step.sub_path.name if step.sub_path else step.kind})")
        self.state = replace(self.state, final="running")
        self.dir.write_state(self.state)
        runner = self._final_runner()
        for k in range(step.cable_index, len(self.plan.cables)):
            first = self.plan.cables[k].sub_paths[0]
            if k == step.cable_index:  # the harness start, or (resumed) the earlier cables
                runner.prepare(first.name)  # routed by their learned sub-paths
            else:
                runner.approach_and_grasp(runner.task(first.name))
            self._final_cable(k, runner)
        self.state = replace(self.state, final="done")
        self.dir.write_state(self.state)
        return _missed(self.dir.final_records())

    def _final_runner(self) -> Any:
        from harness_learning.sim import World
        from harness_learning.sim.runner import Runner

        a = self.args
        spec = WorldSpec(str(a.board), self.plan.names[0], board_overrides=tuple(a.board_override),
                         noise=not a.no_noise)
        world = World(spec.board(), seed=spec.world_seed, noise=spec.noise)
        learned = {s.name: self.dir.learned_path(s.name).positions for s in self.plan.sub_paths}
        return Runner(world, tasks_dir=self.plan.sub_paths[0].file.parent, done_paths=learned,
                      task_order=self.plan.names)

    def _final_cable(self, k: int, runner: Any) -> None:
        cable = self.plan.cables[k]
        path = self.dir.cable_path(cable)
        print(f"harness: final run, cable {k + 1}/{len(self.plan.cables)} {cable.cable} "
              f"({len(path)} points)", flush=True)
        world = runner.world
        result = runner.execute(path.positions, path.orientation, path.speed,
                                settle=PATH_SETTLE,
                                noise_seed=trial_noise_seed(self.seed, FINAL_TRIAL_INDEX + k))
        due = harness_plan.insertions_due(self.plan, k)
        insertions = {f"{c}/{clip}": False for c, clip in due}
        if result.success:
            world.release()
            world.step(world.joint_positions, n=max(1, round(SETTLE_TIME / world.dt)))
            insertions = {f"{c}/{clip}": bool(world.cable_in_clip(c, clip)) for c, clip in due}
        self.dir.append_final(cable, path, result.success, result.forces, result.duration,
                              insertions, result.message)
        for name, ok in insertions.items():
            if not ok:
                print(f"harness: final run after cable {cable.cable}: {name} not confirmed",
                      file=sys.stderr, flush=True)


def harness_sources(args: argparse.Namespace) -> argparse.Namespace:
    """args with the board file and the harness config resolved (module docstring): given,
    the defaults, or --board's generated harness written to (or, resumed, compared with)
    DIR/board_plan. BoardConfigError for a board it refuses (nothing written); HarnessError
    for a DIR/board_plan the board no longer gives (left as it is)."""
    board = args.board or str(learn.DEFAULT_BOARD)
    config = args.harness_config or str(learn.CONFIG / "harness.yaml")
    if args.board and not args.harness_config:
        out = FsPath(args.run_dir) / BOARD_PLAN
        generated = generation.plan_board(FsPath(board).resolve())
        changed = generation.changed_files(generated, out)
        if changed:  # never overwritten: the run in DIR learns those tasks
            raise harness_plan.HarnessError(
                f"{changed[0]}: not what {board} generates now: the board changed since the "
                f"run began (resume it with its board, or start another --run-dir)")
        generation.write_harness(generated, out)
        config = str(out / "harness.yaml")
    return argparse.Namespace(**{**vars(args), "board": board, "harness_config": config})


def _check_chain(plan: harness_plan.HarnessPlan) -> None:
    """Each sub-path's initial_state is the previous sub-path's "<task>_done" (the first:
    none): the runner builds a start state from the task file's initial_state."""
    previous = None
    for sub in plan.sub_paths:
        wanted = None if previous is None else f"{previous}_done"
        if sub.task.initial_state != wanted:
            raise harness_plan.HarnessError(
                f"{sub.file}: initial_state = {sub.task.initial_state!r}, but {plan.source} "
                f"learns it {'first' if previous is None else 'after ' + previous}: "
                f"learn_offline --harness needs initial_state = {wanted!r}")
        previous = sub.name


def _missed(records: list[dict[str, Any]]) -> list[str]:
    last = records[-1]["insertions"] if records else {}
    return [f"{name} (after cable {records[-1]['cable']})" for name, ok in last.items() if not ok]


def run_harness(args: argparse.Namespace) -> int:
    """learn_offline --harness (see the module docstring); the exit status."""
    try:
        offline = OfflineHarness(args)
    except BoardConfigError as error:
        print(f"learn_offline: {args.board}: {error}", file=sys.stderr)
        return generation.INVALID_BOARD
    except (KeyboardInterrupt, RuntimeError, ValueError, OSError) as error:
        return ended_by(error, args.run_dir)
    try:
        print(f"harness {offline.args.harness_config} in {args.run_dir}: "
              f"{len(offline.plan.cables)} "
              f"cables, sub-paths {offline.plan.names}, finished "
              f"{sorted(offline.state.finished)}, final run {offline.state.final}", flush=True)
        if not offline.learn():
            print(f"learn_offline: stopped after {offline.trials_run} trials (--stop-after "
                  f"{args.stop_after}); --resume continues", flush=True)
            return STOPPED
        missed = offline.final_run()
    except (KeyboardInterrupt, RuntimeError, ValueError, OSError) as error:
        return ended_by(error, args.run_dir)
    if not args.no_report:
        from harness_learning.harness import report as harness_report

        print(f"report written to {harness_report.write_harness_report(args.run_dir)}",
              flush=True)
    if missed:
        print(f"learn_offline: final run done, not confirmed: {', '.join(missed)}",
              file=sys.stderr)
        return 1
    print(f"harness routed: every insertion confirmed; run directory {args.run_dir}", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    """The learn_offline command: --harness here (:func:`run_harness`), one task in
    :func:`harness_learning.sim.offline.learn.main`."""
    args = learn.parser().parse_args(argv)
    return run_harness(args) if args.harness else learn.main(argv)
