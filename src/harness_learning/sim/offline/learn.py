"""learn_offline: learn a sub-path, or a whole harness, in the simulated world without ROS.

    rosrun harness_learning learn_offline --task spc1 --workers N --run-dir DIR --budget B \\
        --seed S [--resume] [--warm-start SIM_RUN_DIR [--warm-start-factor F]] \\
        [--board-override fingers.pad_friction*=1.3 ...] [--backend process|ray]
    rosrun harness_learning learn_offline --harness [--harness-config config/harness.yaml | \\
        --board BOARD.yaml] --run-dir DIR --workers N --budget B --seed S [--resume] \\
        [--stop-after K]

``--harness`` (:mod:`harness_learning.sim.offline.harness`, whose ``main`` is the
command's entry point and hands a single task to :func:`main` here): the six sub-paths of
the harness config learned in order, each from the state the earlier sub-paths' learned paths
leave, then the final run (each cable's learned sub-paths joined, cable after cable, every
insertion so far checked); DIR has harness.launch's layout (harness.yaml, harness_state.json,
DIR/<task>/, final/final.jsonl, report.md), so ``rosrun harness_learning report DIR`` and
``--resume`` work on it. Exit status 0 only when every insertion of the final run is
confirmed; 3 when --stop-after stopped it (--resume continues).

The same learner (config/learner.yaml), score, memory and report as the supervisor
(harness_learning.learning.loop): each generation's open candidates (the learner's ask) are
performed at once by a :class:`~harness_learning.sim.offline.world_cell.WorldCell` in N worker
processes (or Ray actors), each with its own world in the task's start state, and remembered
in the learner's order. The run directory has learn.launch's format (task.yaml, trials.jsonl,
checkpoint.json, best_path.yaml, the report), so ``rosrun harness_learning report DIR`` and
``--resume`` work on it. With the same seed, 1 and N workers make the same trials, on a Ray
cluster's nodes too (``--backend ray --ray-address HOST:PORT``; what the nodes and this
process need, token authentication included, is ``--help``'s last part, :data:`RAY_HELP`).

A line per trial (its score, the best) and a progress line with the ETA are printed.
Exit status 0 when learning stopped (budget, saturation), 1 on a bad argument or a failure
(the message says which), 130 on Ctrl-C (the trials finished so far are kept; --resume
continues).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from harness_learning.learning.learners import load_learner_config
from harness_learning.learning.loop import LearningLoop, Trial, start_learner
from harness_learning.learning.memory import SIMULATION_FAULT, RunMemory
from harness_learning.learning.trial_log import (
    TrialClock,
    best_score,
    evaluation_line,
    initial_score,
    progress_line,
    stop_line,
    trial_line,
)
from harness_learning.learning.warm_start import load_warm_start, start_warm_learner
from harness_learning.sim.offline.pool import WorkerPool
from harness_learning.sim.offline.world_cell import (
    WorldCell,
    WorldSpec,
    done_paths_spec,
    setup_worker,
)
from harness_learning.tasks import path as hl_path

PACKAGE_ROOT = FsPath(__file__).resolve().parents[4]
CONFIG = PACKAGE_ROOT / "config"
DEFAULT_BOARD = CONFIG / "board.yaml"

RAY_HELP = """\
a Ray cluster (--backend ray --ray-address HOST:PORT):
  Every node has this package's checkout at the same path as here (the actors read the
  board and task files by the paths this run gives), built (`make setup`), and runs
  `source scripts/env.sh` before its `ray start`: the actors inherit the node's environment
  (PYTHONPATH, MUJOCO_GL), not this process'. The run directory stays here.
  Token authentication: a head started while a token exists (RAY_AUTH_TOKEN, the file
  RAY_AUTH_TOKEN_PATH names, or ~/.ray/auth_token, which any local Ray run makes) accepts
  only processes that send it, and Ray sends it to an explicit address only with
  RAY_AUTH_MODE=token. So on every node, before `ray start`, and here:
    export RAY_AUTH_MODE=token
  and the head's token (`ray get-auth-token` on the head prints it; `--generate` makes one)
  in RAY_AUTH_TOKEN, in the file RAY_AUTH_TOKEN_PATH names, or in ~/.ray/auth_token.
  A refused connection ends the run with exit status 1 and a line naming what is missing
  (RAY_AUTH_MODE, a token, the right token); so does a cluster with fewer CPUs than
  --workers (`ray start --num-cpus N` sets a node's). README: "Learning on a Ray cluster".
"""


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="learn_offline", description=__doc__.split("\n\n")[0],
                                 epilog=RAY_HELP,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="", help="task name (config/tasks/NAME.yaml) or file; "
                    "required without --harness")
    ap.add_argument("--run-dir", required=True, help="the run directory (learn.launch's "
                    "format; --harness: harness.launch's)")
    ap.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    ap.add_argument("--budget", type=int, default=0,
                    help="[trials] 0: the learner config's (resume: the run's); --harness: "
                    "per sub-path")
    ap.add_argument("--seed", type=int, default=-1,
                    help="learner and sensor-noise seed (-1: the learner config's)")
    ap.add_argument("--population", type=int, default=0, help="0: the learner config's")
    ap.add_argument("--elite", type=int, default=0, help="0: the learner config's")
    ap.add_argument("--learner", default="", help="learner kind (ga, cmaes, bo, profile, random); "
                    "default: the learner config's")
    ap.add_argument("--learner-config", default=str(CONFIG / "learner.yaml"))
    ap.add_argument("--board", default="", help="the board file (default config/board.yaml); "
                    "with --harness and no --harness-config, its harness is generated "
                    "(plan_board) into RUN_DIR/board_plan and learned")
    ap.add_argument("--board-override", action="append", default=[], metavar="KEY*=F|KEY=V",
                    help="change board.yaml (harness_learning.sim.offline.board_overrides), "
                    "repeatable")
    ap.add_argument("--tasks-dir", default=str(CONFIG / "tasks"))
    ap.add_argument("--resume", action="store_true", help="continue the run in --run-dir")
    ap.add_argument("--warm-start", default="", metavar="RUN_DIR",
                    help="start from this run's best path and search step")
    ap.add_argument("--warm-start-factor", type=float, default=1.0,
                    help="scale of the warm start's search step (default 1)")
    ap.add_argument("--backend", choices=("process", "ray"), default="process",
                    help="process: --workers processes on this machine; ray: --workers Ray "
                    "actors (one CPU each, spread over the cluster's nodes; see below)")
    ap.add_argument("--ray-address", default="", metavar="HOST:PORT",
                    help="--backend ray: the running cluster's head (its `ray start --head "
                    "--port PORT`), or auto (the one started on this machine); default: a "
                    "local Ray with --workers CPUs, started and stopped by this run")
    ap.add_argument("--no-noise", action="store_true", help="simulated sensor without noise")
    ap.add_argument("--no-report", action="store_true", help="do not write the report")
    ap.add_argument("--evaluation-runs", type=int, default=-1, metavar="N",
                    help="after learning, run the initial and the learned path N times more "
                    "each (evaluation.jsonl, the report's rows); -1: 2 with --harness (as "
                    "harness.launch), else 0")
    ap.add_argument("--harness", action="store_true",
                    help="learn a whole harness (its sub-paths in order, then the final run)")
    ap.add_argument("--harness-config", default="",
                    help="--harness: the harness config (default config/harness.yaml, the "
                    "hand-made tasks; with --board: the board's generated harness)")
    ap.add_argument("--stop-after", type=int, default=0, metavar="K",
                    help="--harness: stop at the end of the generation in which this call's "
                    "K-th trial finishes (0: never); --resume continues")
    return ap


def make_pool(backend: str, workers: int, spec: WorldSpec, ray_address: str = "") -> Any:
    """The workers: processes (WorkerPool) or Ray actors (RayPool), each set up with spec;
    for Ray, a line naming the nodes the actors run on. A Ray cluster that refuses this
    process (no RAY_AUTH_MODE=token, no token, a wrong one) or is short of CPUs raises
    RayClusterError (a RuntimeError) naming what is missing."""
    if backend == "ray":
        from harness_learning.sim.offline.ray_pool import RayPool

        pool = RayPool(workers, setup_worker, (spec,), address=ray_address or None)
        try:
            print(pool.describe(), flush=True)  # waits for the actors' set-up
        except BaseException:
            pool.close()
            raise
        return pool
    return WorkerPool(workers, setup_worker, (spec,))


class OfflineLearning:
    """The run of `args` (parsed by :func:`parser`): learner, memory, cell, loop."""

    def __init__(self, args: argparse.Namespace,
                 done_paths: Mapping[str, np.ndarray] | None = None) -> None:
        """done_paths: {earlier task: positions (M, 3) [m]} whose runs build the start state
        (WorldSpec.done_paths; default: the earlier tasks' initial paths)."""
        if args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
        if not args.task:
            raise ValueError("--task is required (or --harness for a whole harness)")
        self.args = args
        self.task = hl_path.load_task(_task_file(args.task, args.tasks_dir))
        self.spec = self.world_spec(args, done_paths or {})
        self.spec.board()  # a bad board file or override is refused before the run starts
        self.memory = RunMemory(args.run_dir)
        config = load_learner_config(args.learner_config, seed=None if args.seed < 0 else
                                     args.seed, population=args.population or None,
                                     elite=args.elite or None, kind=args.learner or None)
        self.warm = None
        if args.warm_start and not (args.resume and self.memory.has_progress()):
            self.warm = load_warm_start(args.warm_start, self.task, args.warm_start_factor)
            self.learner = start_warm_learner(self.memory, self.task, config, self.warm,
                                              args.budget)
        else:
            self.learner = start_learner(self.memory, self.task, config, args.resume,
                                         args.budget)
        self.seed = self.learner.config.seed
        self._started = time.monotonic()
        self._done_at_start = self.learner.trials
        self.interrupted: Callable[[], bool] = lambda: False  # asked around each generation

    @staticmethod
    def world_spec(args: argparse.Namespace, done_paths: Mapping[str, np.ndarray]) -> WorldSpec:
        """The workers' world: the board with its overrides, the task, the done paths."""
        return WorldSpec(board_file=str(args.board or DEFAULT_BOARD),
                         task=str(_task_file(args.task, args.tasks_dir)),
                         tasks_dir=args.tasks_dir,
                         board_overrides=tuple(args.board_override),
                         noise=not args.no_noise, done_paths=done_paths_spec(done_paths))

    def describe(self) -> str:
        c = self.learner.config
        what = (f"resuming {self.memory.run_dir}: {self.learner.trials} trials done"
                if self.learner.trials else f"new run in {self.memory.run_dir}")
        board = " ".join(self.spec.board_overrides)
        return (f"{what} (task {self.task.name}, learner {c.kind}, population {c.population}, "
                f"budget {c.budget}, seed {c.seed}, {self.args.workers} {self.args.backend} "
                f"workers{', board ' + board if board else ''})"
                + (f"\n{self.warm.describe()}" if self.warm else ""))

    def on_trial(self, trial: Trial, clock: TrialClock) -> None:
        k, budget = trial.index + 1, self.learner.config.budget
        records = self.loop.records
        print(trial_line(k, budget, trial.generation, trial.result.score,
                         best_score(self.learner.result, records), initial_score(records))
              + ("" if trial.result.ok else f" ({trial.result.message})"), flush=True)
        print(progress_line(k, budget, self.learner.trials - self._done_at_start,
                            time.monotonic() - self._started, clock).split(", supervisor")[0],
              flush=True)

    def run(self, pool: Any) -> dict[str, Any]:
        """Learn with `pool`'s workers until the learner stops; the stop reasons."""
        cell = WorldCell(self.spec, pool, self.seed)
        self.loop = LearningLoop(self.learner, cell, self.memory, self.task,
                                 on_trial=self.on_trial, interrupted=self.interrupted)
        self._started = time.monotonic()
        reasons = self.loop.run()
        runs = evaluation_runs(self.args)
        if "shutdown" in reasons or not runs:
            return reasons
        print(f"evaluation: the initial and the learned path, {runs} runs each", flush=True)
        records = self.loop.evaluate(runs)
        if self.interrupted():
            return {**reasons, "shutdown": True}
        print(f"evaluation: {evaluation_line(records)}", flush=True)
        return reasons


def fault_line(run_dir: str) -> str:
    """How many trials of the run a diverging simulation touched (re-run, or ended)."""
    trials = RunMemory(run_dir).read_trials(repair=False)
    ended = sum(1 for t in trials if t.extra.get("failure") == SIMULATION_FAULT)
    rerun = sum(1 for t in trials if t.extra.get("simulation_faults"))
    return f"simulation faults: {rerun} trials re-run after one, {ended} ended by one"


def ended_by(error: BaseException, run_dir: str) -> int:
    """The message and exit status of a run that `error` ended: 130 for Ctrl-C (the finished
    trials are kept, --resume continues), 1 for anything else."""
    if isinstance(error, KeyboardInterrupt):
        print(f"learn_offline: interrupted; the finished trials are in {run_dir} "
              "(--resume continues)", file=sys.stderr)
        return 130
    print(f"learn_offline: {error}", file=sys.stderr)
    return 1


def evaluation_runs(args: argparse.Namespace) -> int:
    """The evaluation runs of each path after learning (--evaluation-runs; -1: 2 for a
    harness, 0 for one task)."""
    n = int(args.evaluation_runs)
    if n < -1:
        raise ValueError(f"--evaluation-runs must be >= 0 (or -1), got {n}")
    return n if n >= 0 else (2 if args.harness else 0)


def _task_file(task: str, tasks_dir: str) -> FsPath:
    candidate = FsPath(task)
    return (candidate if candidate.suffix in (".yaml", ".yml")
            else FsPath(tasks_dir) / f"{task}.yaml")


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.harness:  # the command's entry point dispatches it; this is the one-task part
        print("learn_offline: --harness is learned by harness_learning.sim.offline.harness.main "
              "(the learn_offline command)", file=sys.stderr)
        return 1
    if args.stop_after:
        print("learn_offline: --stop-after is for --harness (one task: --budget)",
              file=sys.stderr)
        return 1
    try:
        learning = OfflineLearning(args)
        print(learning.describe(), flush=True)
        with make_pool(args.backend, args.workers, learning.spec, args.ray_address) as pool:
            reasons = learning.run(pool)
    except (KeyboardInterrupt, RuntimeError, ValueError, OSError) as error:
        return ended_by(error, args.run_dir)
    print(f"learning stopped: {stop_line(reasons)}; run directory {args.run_dir}", flush=True)
    print(fault_line(args.run_dir), flush=True)
    if not args.no_report:
        from harness_learning.learning import report

        report.write_report(args.run_dir)
        print(f"report written to {args.run_dir}", flush=True)
    return 0
