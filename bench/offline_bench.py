"""Offline learning (issue 15): wall time per generation for 1 and 2 workers, and warm/cold.

speed: the same learner (same seed: the same candidates) learns the same task for
``--generations`` generations once with 1 worker and once with 2 (harness_learning.sim.offline:
LearningLoop.step_batch on a WorldCell); the wall time of every generation's step_batch is
measured after the workers have set up, and printed side by side with the load average
(1 min) before and after, and the ratio 2 workers / 1 worker. The trials of both must be
identical (checked and printed).

warm: the sim-to-real stand-in. For each seed: learn_offline on the nominal board
(``--sim-budget`` trials), then on the perturbed board (pad friction, bundle stiffness, board
friction each +30 %: offline.board_overrides.PERTURBED_BOARD) cold (the task's initial path)
and warm (``--warm-start`` the nominal run, ``--warm-start-factor``), ``--budget`` trials
each. Reduction after k trials: 1 − |S_best(k)|/|S_0|, S_best(k) the best successful trial's
score in the first k, S_0 the mean score of the task's initial path on the perturbed board
over its successful runs of INITIAL_RUNS (noise seeds apart from the runs'). A run directory
that already holds its budget is not run again. Printed per seed: the cold run's final
reduction, the warm run's first trial and the number of trials the warm run needs to reach
the cold run's final reduction; the median over seeds of their ratio to the cold run's trials
(the issue's target: ≤ 1/3).

    python bench/offline_bench.py speed [--task spc1] [--generations 2] [--population 8]
    python bench/offline_bench.py warm [--seeds 0 1 2] [--sim-budget 24] [--budget 24]
        [--workers 2] [--learner cmaes] [--warm-start-factor 1.0] [--json offline_warm.json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from harness_learning.learners import TrialResult, load_learner_config
from harness_learning.learning_loop import LearningLoop, start_learner, trial_result
from harness_learning.memory import RunMemory
from harness_learning.path import load_task
from harness_learning.sim.offline import learn
from harness_learning.sim.offline.board_overrides import PERTURBED_BOARD
from harness_learning.sim.offline.pool import WorkerPool
from harness_learning.sim.offline.world_cell import (
    TrialJob,
    WorldCell,
    WorldSpec,
    setup_worker,
    world_trial,
)

CONFIG = learn.CONFIG


def _load() -> float:
    return os.getloadavg()[0]


def timed_generations(workers: int, task: str, generations: int, population: int,
                      seed: int, kind: str) -> dict[str, Any]:
    """Wall time [s] of each generation's step_batch with `workers` worker processes."""
    spec = WorldSpec(board_file=str(CONFIG / "board.yaml"), task=task)
    task_model = load_task(CONFIG / "tasks" / f"{task}.yaml")
    config = load_learner_config(CONFIG / "learner.yaml", seed=seed, population=population,
                                 kind=kind or None, budget=generations * population)
    with tempfile.TemporaryDirectory() as run_dir, WorkerPool(workers, setup_worker,
                                                              (spec,)) as pool:
        memory = RunMemory(run_dir)
        learner = start_learner(memory, task_model, config, resume=False)
        loop = LearningLoop(learner, WorldCell(spec, pool, seed), memory, task_model)
        pool.wait_ready()
        times, loads = [], [_load()]
        while not learner.stop():
            t0 = time.perf_counter()
            loop.step_batch()
            times.append(time.perf_counter() - t0)
            loads.append(_load())
        records = memory.read_trials()
        trials = [(t.result.path.to_dict(), t.result.score) for t in records]
        cpu = [float(t.extra["worker_cpu"]) for t in records]
    return {"workers": workers, "generation_seconds": times, "load": loads, "trials": trials,
            "cpu_per_trial": float(np.mean(cpu)), "cpu_seconds": float(np.sum(cpu))}


def speed(args: argparse.Namespace) -> None:
    runs = [timed_generations(w, args.task, args.generations, args.population, args.seed,
                              args.learner) for w in (1, 2)]
    one, two = runs
    print(f"task {args.task}, {args.generations} generations of {args.population} candidates, "
          f"seed {args.seed}, {os.cpu_count()} CPUs")
    print(f"{'gen':>3} {'1 worker [s]':>13} {'2 workers [s]':>14} {'ratio':>6}")
    for g, (a, b) in enumerate(zip(one["generation_seconds"], two["generation_seconds"],
                                   strict=True)):
        print(f"{g:3d} {a:13.1f} {b:14.1f} {b / a:6.2f}")
    total = sum(two["generation_seconds"]) / sum(one["generation_seconds"])
    print(f"all {sum(one['generation_seconds']):13.1f} {sum(two['generation_seconds']):14.1f} "
          f"{total:6.2f}  (target <= 0.60)")
    for run in runs:
        print(f"load average (1 min) during the {run['workers']}-worker run: "
              + " ".join(f"{x:.1f}" for x in run["load"]))
    for run in runs:  # the CPU the session got: the scheduler's autogroups share per session
        wall = sum(run["generation_seconds"])
        print(f"{run['workers']} worker(s): {run['cpu_per_trial']:.2f} CPU s per trial in the "
              f"workers, {run['cpu_seconds'] / wall:.2f} cores used on average")
    print("same trials with 1 and 2 workers:", one["trials"] == two["trials"])


def _curve(run_dir: FsPath, s0: float) -> list[float]:
    """Reduction 1 − |S_best(k)|/s0 after each trial k (nan before a success); s0 = |S_0|."""
    best, out = np.inf, []
    for t in RunMemory(run_dir).read_trials():
        if t.result.ok:
            best = min(best, abs(t.result.score))
        out.append(1.0 - best / s0 if np.isfinite(best) else float("nan"))
    return out


INITIAL_RUNS = 3  # runs of the task's initial path on the perturbed board for S_0
INITIAL_NOISE = 90_000_000  # their noise seeds start here (the runs' trials: seed·10⁶ + k)


def initial_scores(task: str, overrides: tuple[str, ...], workers: int) -> list[TrialResult]:
    """INITIAL_RUNS trials of the task's own initial path on the board with `overrides`."""
    spec = WorldSpec(board_file=str(CONFIG / "board.yaml"), task=task, board_overrides=overrides)
    path = load_task(CONFIG / "tasks" / f"{task}.yaml").initial_path
    jobs = [TrialJob(spec, path.positions, INITIAL_NOISE + k) for k in range(INITIAL_RUNS)]
    with WorkerPool(workers, setup_worker, (spec,)) as pool:
        outcomes = pool.map(world_trial, jobs)
    kind = load_learner_config(CONFIG / "learner.yaml").score_kind
    return [trial_result(path, o, kind) for o in outcomes]


def _learn(argv: list[str]) -> None:
    run_dir = FsPath(argv[argv.index("--run-dir") + 1])
    budget = int(argv[argv.index("--budget") + 1])
    if RunMemory(run_dir).has_progress() and RunMemory(run_dir).n_trials >= budget:
        print(f"{run_dir}: {budget} trials done already", flush=True)
        return
    print("learn_offline " + " ".join(argv), flush=True)
    code = learn.main(argv)
    if code:
        raise SystemExit(f"learn_offline failed with {code}: {' '.join(argv)}")


def warm(args: argparse.Namespace) -> None:
    out = FsPath(args.out or tempfile.mkdtemp(prefix="offline_warm_"))
    common = ["--task", args.task, "--workers", str(args.workers), "--no-report"]
    if args.learner:
        common += ["--learner", args.learner]
    perturbed = [x for o in PERTURBED_BOARD for x in ("--board-override", o)]
    rows = []
    initial = initial_scores(args.task, PERTURBED_BOARD, args.workers)
    print("initial path on the perturbed board: "
          + ", ".join(f"{r.score:.1f}" if r.ok else f"failed ({r.message})" for r in initial))
    for seed in args.seeds:
        s = ["--seed", str(seed)]
        nominal, cold, hot = (out / f"seed{seed}_{n}" for n in ("nominal", "cold", "warm"))
        _learn([*common, *s, "--budget", str(args.sim_budget), "--run-dir", str(nominal)])
        _learn([*common, *s, *perturbed, "--budget", str(args.budget), "--run-dir", str(cold)])
        _learn([*common, *s, *perturbed, "--budget", str(args.budget), "--run-dir", str(hot),
                "--warm-start", str(nominal), "--warm-start-factor",
                str(args.warm_start_factor)])
        oks = [r.score for r in initial if r.ok]
        if not oks:
            rows.append({"seed": seed, "why": "the initial path fails on the perturbed board"})
            continue
        s0 = float(np.mean(np.abs(oks)))
        c, w = _curve(cold, s0), _curve(hot, s0)
        target = c[-1]
        reached = next((k + 1 for k, v in enumerate(w) if v >= target), None)
        rows.append({"seed": seed, "s0": s0, "cold_final": target, "warm_first": w[0],
                     "warm_final": w[-1], "warm_trials_to_cold_final": reached,
                     "cold_trials": len(c), "cold_curve": c, "warm_curve": w})
    print(f"\nwarm vs cold on the perturbed board ({', '.join(PERTURBED_BOARD)}), "
          f"nominal run {args.sim_budget} trials, perturbed runs {args.budget} trials each")
    print(f"{'seed':>4} {'cold final':>10} {'warm 1st':>9} {'warm final':>10} "
          f"{'warm trials to cold final':>26}")
    ratios = []
    for r in rows:
        if "why" in r:
            print(f"{r['seed']:4d} {r['why']}")
            continue
        k = r["warm_trials_to_cold_final"]
        ratios.append(k / r["cold_trials"] if k else np.inf)
        print(f"{r['seed']:4d} {100 * r['cold_final']:9.1f}% {100 * r['warm_first']:8.1f}% "
              f"{100 * r['warm_final']:9.1f}% {('not reached' if k is None else k):>26}")
    if ratios:
        print(f"median warm trials / cold trials: {float(np.median(ratios)):.2f} "
              "(target <= 0.33)")
    FsPath(args.json).write_text(json.dumps({"args": vars(args), "runs_dir": str(out),
                                             "load_end": os.getloadavg(), "rows": rows},
                                            indent=1, default=str))
    print(f"run directories in {out}; wrote {args.json}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    sp = sub.add_parser("speed")
    sp.add_argument("--task", default="spc1")
    sp.add_argument("--generations", type=int, default=2)
    sp.add_argument("--population", type=int, default=8)
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--learner", default="")
    wp = sub.add_parser("warm")
    wp.add_argument("--task", default="spc1")
    wp.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    wp.add_argument("--sim-budget", type=int, default=24)
    wp.add_argument("--budget", type=int, default=24)
    wp.add_argument("--workers", type=int, default=2)
    wp.add_argument("--learner", default="cmaes")
    wp.add_argument("--warm-start-factor", type=float, default=1.0)
    wp.add_argument("--out", default="", help="directory of the run directories (default: a "
                    "new temporary one)")
    wp.add_argument("--json", default="offline_warm.json")
    args = ap.parse_args()
    speed(args) if args.what == "speed" else warm(args)


if __name__ == "__main__":
    sys.exit(main())
