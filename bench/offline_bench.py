"""Offline learning: wall time per generation for 1 and 2 workers, and warm/cold.

(Over 400 lines: three measurements — speed, the parallel ceiling, warm against cold —
that share the pool set-up and the timing of one run.)

speed: the same learner (same seed: the same candidates) learns the same task for
``--generations`` generations once with 1 worker and once with 2 (harness_learning.sim.offline:
LearningLoop.step_batch on a WorldCell), the two runs' generations in turns (1, 2, then 2, 1,
...: a drift of the VM's throughput falls on both); the wall time of every generation's
step_batch is measured after the workers have set up, and printed side by side with the load
average (1 min) before each generation and after the last, and the ratio 2 workers / 1 worker.
The trials of both must be identical (checked and printed). Next to it, the machine's own
parallel ceiling, measured in the same run before and after the learning: ``--ceiling-units``
units of fixed CPU-bound work (a pure-Python loop of CEILING_LOOP iterations; the task's world
in its start state, the arm held still, stepped CEILING_SIM_SECONDS of simulated time) done by
1 process, then shared by 2 processes at once (the same WorkerPool; the same processes
before and after, idle while the learning runs, their worlds stepped on from where the
units before left them at rest), the ratio of their wall times (0.5 on two full cores);
and the pool's ratio over that ceiling (1.0: the pool gets all the machine allows). The
share of the generation's wall time the workers spent in trials shows the pool's own losses
(the parent's work between generations, the last trial of a generation alone).

warm: the sim-to-real stand-in. For each seed S: learn_offline on the nominal board
(``--sim-budget`` trials, learner seed S + ``--sim-seed-offset``: the simulation's draws are
not the perturbed runs'), then on the perturbed board (pad friction, bundle stiffness, board
friction each +30 %: offline.board_overrides.PERTURBED_BOARD) cold (the task's initial path)
and warm (``--warm-start`` the nominal run, ``--warm-start-factor``), ``--budget`` trials each.
Reduction after k trials: 1 − |S_best(k)|/|S_0|, S_best(k) the best successful trial's score in
the first k, S_0 the mean score of the task's initial path on the perturbed board over its
successful runs of ``--initial-runs`` (default INITIAL_RUNS; noise seeds apart from the runs'):
the same S_0 for the cold and the warm run. Measured besides with the same noise seeds: the
initial path on the nominal board (S_0 of the nominal runs) and each nominal run's warm path
(its best) on the perturbed board, before any learning there (what the warm start brings). A
run directory that already holds its budget is not run again, one with fewer trials is resumed
(``--out``). Printed per seed: the nominal run's reduction on its board, its warm path's on the
perturbed board, the cold run's first trial and final reduction, the warm run's first trial
(and whether it is the warm path) and its reduction after the trials it ran (a generation at a
time until it reached the cold run's final reduction; its whole budget with ``--full``: resumed
runs make the same trials), the number of trials the warm run needs to reach the cold run's
final reduction; the median over seeds of their ratio to the cold run's trials (the issue's
target: ≤ 1/3).

    python bench/offline_bench.py speed [--task spc1] [--generations 4] [--population 8] [--elite 4]
        [--ceiling-units 4] [--quick]
    python bench/offline_bench.py warm [--seeds 0 1 2] [--sim-budget 24] [--budget 24]
        [--workers 2] [--learner ga] [--warm-start-factor 1.0] [--json offline_warm.json] [--quick]
    python bench/offline_bench.py ray [--task spc1] [--trials 8] [--rounds R] [--ceiling-units 4]
        [--ceiling-scale 1.0] [--json FILE] [--quick]
    python bench/offline_bench.py [--quick]   # speed, then warm

ray: trials per minute of 1, 2 and 4 Ray actors (RayPool, one CPU each, spread over the nodes)
on a local two-node cluster (ray_pool.LocalCluster: a head and a second raylet on this machine,
RAY_NODE_CPUS logical CPUs, token authentication), the three pools held at once, R rounds
(default 2) of the same --trials trials on each, the counts in turns as in speed; printed as a
markdown table: beside each count, its ratio to one worker's and the machine's ceiling for that
many processes (ceiling_for: the units of speed's ceiling by 1 process and shared by w, each
worker in a session of its own as each node is; the better of before and after). --quick: the
same with QUICK_RAY's small sample (one round of 4 trials, ceiling units a twentieth of their
size).

Speed and warm count the simulation faults they met (sim.fault.SimulationFault: world_trial
restores the start state and runs the trial once more; a second fault fails it as "simulation
fault"): speed a line per worker count, warm a "sim faults" column per seed (its three runs)
and a line for the paths measured outside the runs. A diverged world is never averaged unseen.

The main results are printed as markdown tables. --quick: the same code path with a small
sample (speed: QUICK_SPEED, the ceiling's units a tenth of their size; warm: QUICK_WARM, its run
directories and JSON in a temporary directory removed at the end).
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

from harness_learning.learning.learners import TrialResult, load_learner_config
from harness_learning.learning.loop import LearningLoop, start_learner, trial_result
from harness_learning.learning.memory import FaultCount, RunMemory, fault_count
from harness_learning.learning.warm_start import load_warm_start
from harness_learning.sim.offline import learn
from harness_learning.sim.offline.board_overrides import PERTURBED_BOARD
from harness_learning.sim.offline.pool import WorkerPool
from harness_learning.sim.offline.world_cell import (
    TrialJob,
    WorldCell,
    WorldSpec,
    setup_worker,
    trial_noise_seed,
    world_trial,
)
from harness_learning.tasks.path import Path, load_task

CONFIG = learn.CONFIG
WORKER_LAPS = ("execute", "picture", "restore")  # world_trial's laps, in the worker
# Units of about a trial's CPU (measured: 4e6 iterations 0.14-0.28 CPU s, 2 s simulated
# 0.32-0.49 CPU s): shorter ones let the VM's drift decide their ratio (0.31 seen).
CEILING_LOOP = 16_000_000  # iterations of the pure-Python unit of the ceiling (0.6-0.9 CPU s here)
CEILING_SIM_SECONDS = 5.0  # [s] simulated per MuJoCo unit of the ceiling (~1 CPU s here)
#: --quick's settings of each measurement (its other arguments keep their defaults)
QUICK_SPEED = {"generations": 1, "population": 2, "elite": 1, "ceiling_units": 2,
               "ceiling_scale": 0.1}
QUICK_WARM = {"seeds": [0], "sim_budget": 2, "budget": 2, "population": 2, "elite": 1,
              "workers": 1, "initial_runs": 1}


def print_table(header: list[str], rows: list[list[str]]) -> None:
    """A markdown table: header, separator, one line per row."""
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


def _load() -> float:
    return os.getloadavg()[0]


def _spec(task: str, overrides: tuple[str, ...] = ()) -> WorldSpec:
    return WorldSpec(board_file=str(CONFIG / "board.yaml"), task=task, board_overrides=overrides)


class TimedLearning:
    """One learner (its seed: its candidates) learning `task` with `workers` worker processes;
    ``step()`` runs one generation's step_batch and appends its wall time [s] to ``times``,
    measured after the workers have set up. A context manager: the pool and the run
    directory go with it."""

    def __init__(self, workers: int, task: str, generations: int, population: int,
                 seed: int, kind: str, elite: int = 0) -> None:
        self.workers = workers
        self._spec = _spec(task)
        self._task = load_task(CONFIG / "tasks" / f"{task}.yaml")
        self._config = load_learner_config(CONFIG / "learner.yaml", seed=seed,
                                           population=population, elite=elite or None,
                                           kind=kind or None,
                                           budget=generations * population)
        self.times: list[float] = []
        self.loads: list[float] = []

    def __enter__(self) -> TimedLearning:
        self._dir = tempfile.TemporaryDirectory()
        self._pool = WorkerPool(self.workers, setup_worker, (self._spec,))
        self.memory = RunMemory(self._dir.name)
        self._learner = start_learner(self.memory, self._task, self._config, resume=False)
        self._loop = LearningLoop(self._learner, WorldCell(self._spec, self._pool,
                                                           self._config.seed),
                                  self.memory, self._task)
        self._pool.wait_ready()
        return self

    def __exit__(self, *exc: object) -> None:
        self._pool.close()
        self._dir.cleanup()

    @property
    def done(self) -> bool:
        return self._learner.stop()

    def step(self) -> None:
        self.loads.append(_load())
        t0 = time.perf_counter()
        self._loop.step_batch()
        self.times.append(time.perf_counter() - t0)

    def summary(self) -> dict[str, Any]:
        """Generation wall times [s], load averages, the trials (path, score), the workers'
        CPU per trial [s], the share of the wall time they spent in trials (their
        execute + check + restore laps) and the simulation faults of the trials."""
        records = self.memory.read_trials()
        cpu = [float(t.extra["worker_cpu"]) for t in records]
        busy = sum(t.result.timing.get(lap, 0.0) for t in records for lap in WORKER_LAPS)
        return {"workers": self.workers, "generation_seconds": list(self.times),
                "load": [*self.loads, _load()],
                "trials": [(t.result.path.to_dict(), t.result.score) for t in records],
                "cpu_per_trial": float(np.mean(cpu)), "cpu_seconds": float(np.sum(cpu)),
                "busy_share": busy / (self.workers * sum(self.times)),
                "simulation_faults": fault_count(t.extra for t in records)}


def interleaved_generations(task: str, generations: int, population: int, seed: int,
                            kind: str, elite: int = 0) -> list[dict[str, Any]]:
    """The same learning with 1 and with 2 workers, generation by generation in turns (1, 2,
    then 2, 1, ...): a drift of the machine's throughput (other tenants of the VM, CPU
    frequency) falls on both alike instead of on whichever ran second."""
    with TimedLearning(1, task, generations, population, seed, kind, elite) as one, \
            TimedLearning(2, task, generations, population, seed, kind, elite) as two:
        g = 0
        while not (one.done and two.done):
            for run in ((one, two) if g % 2 == 0 else (two, one)):
                if not run.done:
                    run.step()
            g += 1
        return [one.summary(), two.summary()]


_CEILING: dict[str, Any] = {}  # this worker's world for the MuJoCo unit


def setup_ceiling(spec: WorldSpec) -> None:
    """A ceiling worker's initializer: its own world in the task's start state."""
    from harness_learning.sim import World
    from harness_learning.sim.runner import Runner

    world = World(spec.board(), seed=spec.world_seed, noise=spec.noise)
    Runner(world, tasks_dir=spec.tasks_dir).prepare(spec.task)
    _CEILING["world"] = world


def ceiling_unit(job: tuple[str, float]) -> float:
    """One unit of the ceiling's fixed work (kind, scale: a share of its full size) in this
    worker; its CPU time [s]."""
    kind, scale = job
    cpu0 = time.process_time()
    if kind == "python":
        x = 0
        for i in range(round(scale * CEILING_LOOP)):
            x += i * i
    else:
        world = _CEILING["world"]
        world.step(world.joint_positions,
                   n=max(1, round(scale * CEILING_SIM_SECONDS / world.dt)))
    return time.process_time() - cpu0


def ceiling_pools(task: str) -> dict[int, WorkerPool]:
    """The ceiling's pools of 1 and of 2 workers, each worker in `task`'s start state, ready
    (the same workers measure the ceiling before and after the learning)."""
    pools = {w: WorkerPool(w, setup_ceiling, (_spec(task),)) for w in (1, 2)}
    for pool in pools.values():
        pool.wait_ready()
    return pools


def ceiling(pools: dict[int, WorkerPool], units: int, scale: float = 1.0) -> dict[str, Any]:
    """The machine's parallel ceiling: `units` units of each kind (`scale` of their full size)
    by the pool of 1 worker, then by the pool of 2 at once; wall [s], CPU [s] per unit and the
    ratio of the walls (2 / 1)."""
    out: dict[str, Any] = {}
    for kind in ("python", "mujoco"):
        row: dict[str, Any] = {}
        for w, pool in pools.items():
            t0 = time.perf_counter()
            cpu = pool.map(ceiling_unit, [(kind, scale)] * units)
            row[w] = {"wall": time.perf_counter() - t0, "cpu_per_unit": float(np.mean(cpu))}
        row["ratio"] = row[2]["wall"] / row[1]["wall"]
        out[kind] = row
    return out


def ceiling_name(kind: str, scale: float) -> str:
    """What one unit of the ceiling's `kind` of work is, at `scale` of its full size."""
    if kind == "python":
        return f"pure-Python loop ({round(scale * CEILING_LOOP):.2g} iterations)"
    return f"MuJoCo world ({scale * CEILING_SIM_SECONDS:g} s simulated, start state)"


def _print_ceiling(when: str, c: dict[str, Any], units: int, scale: float) -> None:
    print(f"machine's parallel ceiling {when} ({units} units, 1 process vs 2 at once):")
    for kind, row in c.items():
        print(f"  {ceiling_name(kind, scale):48s} 1: {row[1]['wall']:5.1f} s "
              f"({row[1]['cpu_per_unit']:.2f} CPU s/unit), 2: {row[2]['wall']:5.1f} s "
              f"({row[2]['cpu_per_unit']:.2f} CPU s/unit), ratio {row['ratio']:.2f}")


def speed(args: argparse.Namespace) -> None:
    pools = ceiling_pools(args.task)
    try:
        before = ceiling(pools, args.ceiling_units, args.ceiling_scale)
        runs = interleaved_generations(args.task, args.generations, args.population,
                                       args.seed, args.learner, args.elite)
        after = ceiling(pools, args.ceiling_units, args.ceiling_scale)
    finally:
        for pool in pools.values():
            pool.close()
    one, two = runs
    print(f"task {args.task}, {args.generations} generations of {args.population} candidates, "
          f"seed {args.seed}, {os.cpu_count()} CPUs")
    rows = [[str(g), f"{a:.1f}", f"{b:.1f}", f"{b / a:.2f}"]
            for g, (a, b) in enumerate(zip(one["generation_seconds"], two["generation_seconds"],
                                           strict=True))]
    total = sum(two["generation_seconds"]) / sum(one["generation_seconds"])
    rows.append(["all", f"{sum(one['generation_seconds']):.1f}",
                 f"{sum(two['generation_seconds']):.1f}", f"{total:.2f}"])
    print_table(["generation", "1 worker [s]", "2 workers [s]", "ratio"], rows)
    print("target: ratio of all generations <= 0.60")
    for run in runs:
        print(f"load average (1 min) during the {run['workers']}-worker run: "
              + " ".join(f"{x:.1f}" for x in run["load"]))
    for run in runs:  # the CPU the session got: the scheduler's autogroups share per session
        wall = sum(run["generation_seconds"])
        print(f"{run['workers']} worker(s): {run['cpu_per_trial']:.2f} CPU s per trial in the "
              f"workers, {run['cpu_seconds'] / wall:.2f} cores used on average, workers in "
              f"trials {100 * run['busy_share']:.0f} % of the wall time")
    for run in runs:
        print(f"{run['workers']} worker(s): simulation faults: {run['simulation_faults']}")
    print("same trials with 1 and 2 workers:", one["trials"] == two["trials"])
    _print_ceiling("before", before, args.ceiling_units, args.ceiling_scale)
    _print_ceiling("after", after, args.ceiling_units, args.ceiling_scale)
    for kind in ("python", "mujoco"):
        best = min(before[kind]["ratio"], after[kind]["ratio"])
        print(f"pool ratio {total:.2f} / {kind} ceiling {best:.2f} (the better of before and "
              f"after) = {total / best:.2f} (1.00: all the machine allows)")
    if args.json:
        FsPath(args.json).write_text(json.dumps(
            {"args": vars(args), "runs": runs, "ceiling_before": before,
             "ceiling_after": after}, indent=1, default=str))


def run_faults(run_dir: FsPath) -> FaultCount:
    """The simulation faults of a run directory's trials (none if it holds none)."""
    memory = RunMemory(run_dir)
    return fault_count(t.extra for t in memory.read_trials()) if memory.trials_file.exists() \
        else FaultCount()


def _curve(run_dir: FsPath, s0: float) -> list[float]:
    """Reduction 1 − |S_best(k)|/s0 after each trial k (nan before a success); s0 = |S_0|."""
    best, out = np.inf, []
    for t in RunMemory(run_dir).read_trials():
        if t.result.ok:
            best = min(best, abs(t.result.score))
        out.append(1.0 - best / s0 if np.isfinite(best) else float("nan"))
    return out


INITIAL_RUNS = 3  # runs of a path measured outside the runs (S_0, the warm paths)
INITIAL_NOISE = 90_000_000  # their noise seeds start here (the runs' trials: seed·10⁶ + k)


def path_scores(task: str, paths: list[Path], overrides: tuple[str, ...], workers: int,
                cache: FsPath | None = None, runs: int = INITIAL_RUNS) -> list[list[TrialResult]]:
    """`runs` trials of each path on the board with `overrides` (the same noise seeds for
    every path); `cache`: a JSON file of earlier measurements, reused for the same task,
    board, path and noise seeds, and extended (each entry with its runs' simulation faults:
    cache_faults)."""
    def key(entry: dict[str, Any]) -> str:
        return json.dumps({k: entry[k] for k in ("task", "overrides", "runs", "noise", "path")},
                          sort_keys=True)

    def new(path: Path) -> dict[str, Any]:
        return {"task": task, "overrides": list(overrides), "runs": runs,
                "noise": INITIAL_NOISE, "path": path.to_dict()}

    known = json.loads(cache.read_text()) if cache and cache.exists() else []
    found = {key(e): e for e in known}
    missing = [p for p in paths if key(new(p)) not in found]
    if missing:
        for p, (results, faults) in zip(missing, _measure(task, missing, overrides, workers,
                                                          runs), strict=True):
            entry = {**new(p), "results": [r.to_dict(with_penalties=True) for r in results],
                     "simulation_faults": vars(faults)}
            found[key(entry)] = entry
            known.append(entry)
        if cache:
            cache.write_text(json.dumps(known))
    return [[TrialResult.from_dict(d) for d in found[key(new(p))]["results"]] for p in paths]


def cache_faults(cache: FsPath) -> FaultCount | None:
    """The simulation faults of every path measurement in `cache` (None: an entry made
    before they were counted)."""
    counts = [e.get("simulation_faults") for e in json.loads(cache.read_text())] \
        if cache.exists() else []
    if any(c is None for c in counts):
        return None
    return sum((FaultCount(**c) for c in counts), FaultCount())


def _measure(task: str, paths: list[Path], overrides: tuple[str, ...], workers: int,
             runs: int) -> list[tuple[list[TrialResult], FaultCount]]:
    """`runs` trials of each path: their results and their simulation faults."""
    spec = _spec(task, overrides)
    jobs = [TrialJob(spec, p.positions, INITIAL_NOISE + k) for p in paths
            for k in range(runs)]
    with WorkerPool(workers, setup_worker, (spec,)) as pool:
        outcomes = pool.map(world_trial, jobs)
    kind = load_learner_config(CONFIG / "learner.yaml").score_kind
    results = [trial_result(p, o, kind) for p, o in
               zip([p for p in paths for _ in range(runs)], outcomes, strict=True)]
    return [(results[i * runs:(i + 1) * runs],
             fault_count(o.extra for o in outcomes[i * runs:(i + 1) * runs]))
            for i in range(len(paths))]


def _mean_abs(results: list[TrialResult]) -> float | None:
    """Mean |S| over the successful runs (None: none succeeded)."""
    oks = [abs(r.score) for r in results if r.ok]
    return float(np.mean(oks)) if oks else None


def _show(results: list[TrialResult]) -> str:
    return ", ".join(f"{r.score:.1f}" if r.ok else f"failed ({r.message})" for r in results)


def _learn(argv: list[str]) -> None:
    """learn_offline `argv`; a run directory with fewer trials than --budget is resumed (the
    same trials as one run: learn_offline's resume), one with as many is left alone."""
    run_dir = FsPath(argv[argv.index("--run-dir") + 1])
    budget = int(argv[argv.index("--budget") + 1])
    if RunMemory(run_dir).has_progress():
        if RunMemory(run_dir).n_trials >= budget:
            print(f"{run_dir}: {budget} trials done already", flush=True)
            return
        argv = [*argv, "--resume"]
    print("learn_offline " + " ".join(argv), flush=True)
    code = learn.main(argv)
    if code:
        raise SystemExit(f"learn_offline failed with {code}: {' '.join(argv)}")


def _pct(x: float | None) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{100 * x:.1f}%"


def warm(args: argparse.Namespace) -> None:
    if args.quick:  # nothing left behind: run directories and JSON in a removed directory
        with tempfile.TemporaryDirectory(prefix="offline_warm_quick_") as tmp:
            warm_runs(args, FsPath(tmp), FsPath(tmp) / "offline_warm.json")
    else:
        warm_runs(args, FsPath(args.out or tempfile.mkdtemp(prefix="offline_warm_")),
                  FsPath(args.json))


def warm_runs(args: argparse.Namespace, out: FsPath, json_file: FsPath) -> None:
    """The warm-against-cold measurement (module docstring); run directories under `out`,
    every measurement written to `json_file`."""
    out.mkdir(parents=True, exist_ok=True)
    common = ["--task", args.task, "--workers", str(args.workers), "--no-report"]
    if args.learner:
        common += ["--learner", args.learner]
    for flag, value in (("--population", args.population), ("--elite", args.elite)):
        if value:
            common += [flag, str(value)]
    perturbed = [x for o in PERTURBED_BOARD for x in ("--board-override", o)]
    task = load_task(CONFIG / "tasks" / f"{args.task}.yaml")
    dirs = {seed: {n: out / f"seed{seed}_{n}" for n in ("nominal", "cold", "warm")}
            for seed in args.seeds}
    for seed in args.seeds:  # the simulation's runs first: their best paths are measured
        _learn([*common, "--seed", str(seed + args.sim_seed_offset), "--budget",
                str(args.sim_budget), "--run-dir", str(dirs[seed]["nominal"])])
    warms = {seed: load_warm_start(dirs[seed]["nominal"], task, args.warm_start_factor)
             for seed in args.seeds}
    cache = out / "path_scores.json"
    nominal_initial = path_scores(args.task, [task.initial_path], (), args.workers, cache,
                                  args.initial_runs)[0]
    measured = path_scores(args.task, [task.initial_path, *(w.path for w in warms.values())],
                           PERTURBED_BOARD, args.workers, cache, args.initial_runs)
    initial, transferred = measured[0], dict(zip(args.seeds, measured[1:], strict=True))
    print("initial path on the nominal board: " + _show(nominal_initial))
    print("initial path on the perturbed board (S_0): " + _show(initial))
    for seed in args.seeds:
        print(f"seed {seed}: {warms[seed].describe()}; on the perturbed board: "
              + _show(transferred[seed]))
    rows = []
    config = load_learner_config(CONFIG / "learner.yaml", kind=args.learner or None,
                                 population=args.population or None, elite=args.elite or None)
    step = config.batch if config.kind == "bo" else config.population  # trials a generation
    if args.full:
        step = args.budget
    faults: dict[int, FaultCount] = {}
    for seed in args.seeds:
        s, d = ["--seed", str(seed)], dirs[seed]
        _learn([*common, *s, *perturbed, "--budget", str(args.budget), "--run-dir",
                str(d["cold"])])
        s0, s0_nominal = _mean_abs(initial), _mean_abs(nominal_initial)
        if s0 is None:
            rows.append({"seed": seed, "why": "the initial path fails on the perturbed board"})
            continue
        c = _curve(d["cold"], s0)
        # The warm run a generation at a time until it reaches the cold run's final reduction
        for k in range(step, args.budget + step, step):
            _learn([*common, *s, *perturbed, "--budget", str(min(k, args.budget)),
                    "--run-dir", str(d["warm"]), "--warm-start", str(d["nominal"]),
                    "--warm-start-factor", str(args.warm_start_factor)])
            w = _curve(d["warm"], s0)
            if args.full or max(w) >= c[-1]:
                break
        warm_trials = RunMemory(d["warm"]).read_trials()
        faults[seed] = sum((run_faults(d[n]) for n in ("nominal", "cold", "warm")),
                           FaultCount())
        moved = _mean_abs(transferred[seed])
        target = c[-1]
        reached = next((k + 1 for k, v in enumerate(w) if v >= target), None)
        rows.append({
            "seed": seed, "s0": s0, "s0_nominal": s0_nominal,
            "nominal_final": (_curve(d["nominal"], s0_nominal)[-1] if s0_nominal
                              else float("nan")),
            "warm_path_on_perturbed": 1.0 - moved / s0 if moved else float("nan"),
            "warm_path_scores": [r.score for r in transferred[seed]],
            "cold_first": c[0], "cold_final": target, "warm_first": w[0],
            "warm_first_is_warm_path": warm_trials[0].result.path == warms[seed].path,
            "warm_final": w[-1], "warm_trials_run": len(w), "warm_trials_to_cold_final": reached,
            "cold_trials": len(c), "cold_curve": c, "warm_curve": w,
            "simulation_faults": vars(faults[seed])})
    learner = args.learner or load_learner_config(CONFIG / "learner.yaml").kind
    print(f"\nwarm vs cold on the perturbed board ({', '.join(PERTURBED_BOARD)}), learner "
          f"{learner}, nominal run {args.sim_budget} trials, perturbed runs {args.budget} "
          f"trials each, warm start factor {args.warm_start_factor:g}; reductions against "
          f"the initial path's |S_0| on each board (the same S_0 for cold and warm)")
    ratios, table = [], []
    for r in rows:
        if "why" in r:
            table.append([str(r["seed"]), r["why"], *[""] * 7])
            continue
        k = r["warm_trials_to_cold_final"]
        ratios.append(k / r["cold_trials"] if k else np.inf)
        first = _pct(r["warm_first"]) + ("" if r["warm_first_is_warm_path"] else "*")
        needed = "not reached" if k is None else f"{k} of {r['cold_trials']}"
        table.append([str(r["seed"]), _pct(r["nominal_final"]),
                      _pct(r["warm_path_on_perturbed"]), _pct(r["cold_first"]),
                      _pct(r["cold_final"]), first,
                      f"{_pct(r['warm_final'])} @{r['warm_trials_run']}", needed,
                      str(faults[r["seed"]].runs)])
    print_table(["seed", "nominal", "warm path", "cold 1st", "cold final", "warm 1st",
                 "warm last", "warm trials to cold final", "sim faults"], table)
    print("nominal: the nominal run's best on its board; warm path: that path on the perturbed "
          f"board before learning (mean of {args.initial_runs}); * the warm run's first trial is "
          "not the warm path; warm last @k: after the k trials run (without --full the warm run "
          "stops at the end of the generation that reached the cold run's final reduction); "
          "sim faults: runs of the seed's nominal, cold and warm trials that a diverging "
          "simulation ended (" + "; ".join(f"seed {k}: {v}" for k, v in faults.items()) + ")")
    path_faults = cache_faults(cache)
    print("simulation faults of the paths measured outside the runs: "
          + ("not counted (measured before faults were)" if path_faults is None
             else str(path_faults)))
    if ratios:
        print(f"median warm trials / cold trials: {float(np.median(ratios)):.2f} "
              f"(target <= 0.33); load average at the end {os.getloadavg()[0]:.1f}")
    json_file.write_text(json.dumps({"args": vars(args), "runs_dir": str(out),
                                     "load_end": os.getloadavg(), "rows": rows},
                                    indent=1, default=str))
    print(f"run directories in {out}; wrote {json_file}")


# --- ray: trials per minute on Ray actors spread over a local two-node cluster -------------

RAY_WORKER_COUNTS = (1, 2, 4)
RAY_NODE_CPUS = (4, 3)  # logical CPUs of the head and the second node: the three pools at once
#: --quick's settings of the ray measurement (its other arguments keep their defaults)
QUICK_RAY = {"trials": 4, "rounds": 1, "ceiling_units": 4, "ceiling_scale": 0.05}


def setup_ceiling_alone(spec: WorldSpec) -> None:
    """setup_ceiling in a session of its own: the scheduler shares the CPU between sessions
    first (Linux autogroups), and each LocalCluster node is a session, so ceiling workers in
    one session would get less of a busy machine than the actors of two nodes; each in its
    own, they get at least as much."""
    os.setsid()
    setup_ceiling(spec)


def ceiling_for(pool: WorkerPool, units: int, counts: tuple[int, ...],
                scale: float = 1.0) -> dict[str, Any]:
    """The machine's parallel ceiling for each worker count w of `counts` (the pool has at
    least max(counts) workers set up by setup_ceiling_alone): `units` units of each kind
    (ceiling_unit, `scale` of their full size) as w jobs of units / w units each, so w
    processes at once share the same work; per kind and count the wall [s] and the speed-up
    wall(counts[0]) / wall(w) (2 on two full cores, for any w >= 2, counts[0] = 1)."""
    out: dict[str, Any] = {}
    for kind in ("python", "mujoco"):
        walls = {}
        for w in counts:
            t0 = time.perf_counter()
            pool.map(ceiling_unit, [(kind, scale * units / w)] * w)
            walls[w] = time.perf_counter() - t0
        out[kind] = {w: {"wall": walls[w], "speedup": walls[counts[0]] / walls[w]}
                     for w in counts}
    return out


def ray_rounds(address: str, task: str, trials: int, rounds: int,
               seed: int) -> dict[int, dict[str, Any]]:
    """For each of RAY_WORKER_COUNTS a RayPool on the cluster at `address` (held at once, set
    up before any timing), then `rounds` rounds in turns (1, 2, 4, then 4, 2, 1, ...) of the
    same `trials` trials (the task's initial path, noise seeds of run `seed`) on each pool;
    per count: the rounds' walls [s], trials per minute, the actors' placement, the load
    average (1 min) before and after each round, the trials' outcomes."""
    import ray

    from harness_learning.sim.offline.ray_pool import RayPool, check_cluster_access

    spec = _spec(task)
    positions = load_task(CONFIG / "tasks" / f"{task}.yaml").initial_path.positions
    jobs = [TrialJob(spec, positions, trial_noise_seed(seed, k)) for k in range(trials)]
    check_cluster_access(address)
    ray.init(address=address, include_dashboard=False, log_to_driver=False)  # the pools' Ray
    pools: dict[int, Any] = {}
    try:
        for w in RAY_WORKER_COUNTS:
            pools[w] = RayPool(w, setup_worker, (spec,), address=address)
        placement = {w: pool.describe() for w, pool in pools.items()}  # waits for set-up
        walls: dict[int, list[float]] = {w: [] for w in pools}
        outcomes: dict[int, list[Any]] = {}
        loads = [_load()]
        for r in range(rounds):
            for w in (RAY_WORKER_COUNTS if r % 2 == 0 else RAY_WORKER_COUNTS[::-1]):
                t0 = time.perf_counter()
                outcomes[w] = pools[w].map(world_trial, jobs)
                walls[w].append(time.perf_counter() - t0)
                loads.append(_load())
    finally:
        for pool in pools.values():
            pool.close()
        ray.shutdown()
    return {w: {"walls": walls[w], "trials_per_minute": 60.0 * trials * rounds / sum(walls[w]),
                "placement": placement[w], "loads": loads,
                "trials": [(o.success, o.insertion, np.asarray(o.forces).tolist())
                           for o in outcomes[w]]}
            for w in RAY_WORKER_COUNTS}


def print_ray_table(runs: dict[int, dict[str, Any]], before: dict[str, Any],
                    after: dict[str, Any]) -> None:
    """The ray measurement's markdown table: per worker count its rounds' walls, trials per
    minute, the ratio to one worker's, the machine's ceiling for that many processes (the
    better of before and after, each kind of work) and the ratio over the MuJoCo ceiling."""
    one = runs[RAY_WORKER_COUNTS[0]]["trials_per_minute"]
    rows = []
    for w, run in runs.items():
        ratio = run["trials_per_minute"] / one
        ceil = {k: max(before[k][w]["speedup"], after[k][w]["speedup"]) for k in before}
        rows.append([str(w), " ".join(f"{x:.1f}" for x in run["walls"]),
                     f"{run['trials_per_minute']:.1f}", f"{ratio:.2f}",
                     f"{ceil['python']:.2f}", f"{ceil['mujoco']:.2f}",
                     f"{ratio / ceil['mujoco']:.2f}"])
    header = ["workers", "round walls [s]", "trials/min", "vs 1 worker", "ceiling python",
              "ceiling MuJoCo", "vs MuJoCo ceiling"]
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


def ray_speed(args: argparse.Namespace) -> None:
    """The ``ray`` measurement (module docstring): the ceiling, trials per minute on the
    cluster, the ceiling again; printed as a table."""
    from harness_learning.sim.offline.ray_pool import LocalCluster

    units, scale = args.ceiling_units, args.ceiling_scale
    with WorkerPool(max(RAY_WORKER_COUNTS), setup_ceiling_alone, (_spec(args.task),)) as pool:
        pool.wait_ready()  # its workers idle (blocked on their pipe) while Ray runs
        before = ceiling_for(pool, units, RAY_WORKER_COUNTS, scale)
        with LocalCluster(RAY_NODE_CPUS) as cluster:
            os.environ.update(cluster.client_env)  # before this process' first use of Ray
            runs = ray_rounds(cluster.address, args.task, args.trials, args.rounds, args.seed)
        after = ceiling_for(pool, units, RAY_WORKER_COUNTS, scale)
    print(f"{time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} CPUs; Ray {_ray_version()} "
          f"cluster of 2 nodes on this machine (head {RAY_NODE_CPUS[0]}, second node "
          f"{RAY_NODE_CPUS[1]} logical CPUs), task {args.task}: {args.rounds} round(s) of the "
          f"same {args.trials} trials (its initial path, noise seeds of run {args.seed}) per "
          "worker count, the counts in turns")
    for w, run in runs.items():
        print(f"  {w} worker(s): {run['placement']}")
    print_ray_table(runs, before, after)
    print("vs 1 worker: trials per minute over 1 worker's; ceiling: the wall of "
          f"{units} units of fixed work ({ceiling_name('python', scale)}; "
          f"{ceiling_name('mujoco', scale)}) by 1 process over their wall shared by w processes "
          "at once, in the same pool of 4 (the better of before and after; 2.00 on two full "
          "cores); vs MuJoCo ceiling: vs 1 worker over the MuJoCo ceiling (1.00: all the "
          "machine allows)")
    print("load average (1 min) before and after each round: "
          + " ".join(f"{x:.1f}" for x in runs[RAY_WORKER_COUNTS[0]]["loads"]))
    same = all(run["trials"] == runs[RAY_WORKER_COUNTS[0]]["trials"] for run in runs.values())
    print(f"same trials for {', '.join(map(str, RAY_WORKER_COUNTS))} workers: {same}")
    if args.json:
        FsPath(args.json).write_text(json.dumps(
            {"args": vars(args), "runs": {w: {k: v for k, v in r.items() if k != "trials"}
                                          for w, r in runs.items()},
             "ceiling_before": before, "ceiling_after": after}, indent=1, default=str))


def _ray_version() -> str:
    import ray

    return ray.__version__


def add_ray_parser(sub: Any, quick: bool) -> None:
    """The ``ray`` subcommand's options; `quick` (--quick given): QUICK_RAY's settings are
    the defaults (an explicit option still wins)."""
    rp = sub.add_parser("ray", help="trials per minute for 1, 2, 4 Ray actors on a local "
                        "two-node cluster, beside the machine's ceiling")
    rp.add_argument("--task", default="spc1")
    rp.add_argument("--trials", type=int, default=8, help="trials a round (a multiple of 4 "
                    "keeps every actor of the 4-worker pool busy)")
    rp.add_argument("--rounds", type=int, default=2)
    rp.add_argument("--seed", type=int, default=0, help="the trials' noise seeds' run seed")
    rp.add_argument("--ceiling-units", type=int, default=4,
                    help="units of fixed work of each kind for the machine's ceiling")
    rp.add_argument("--ceiling-scale", type=float, default=1.0,
                    help="size of a ceiling unit, a share of its full size")
    rp.add_argument("--json", default="", help="write the measurements to this file")
    rp.add_argument("--quick", action="store_true", help="a small sample: " + ", ".join(
        f"--{k.replace('_', '-')} {v}" for k, v in QUICK_RAY.items()))
    if quick:
        rp.set_defaults(**QUICK_RAY)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 epilog="without a measurement: speed, then warm")
    sub = ap.add_subparsers(dest="what", required=True)
    sp = sub.add_parser("speed")
    sp.add_argument("--task", default="spc1")
    sp.add_argument("--generations", type=int, default=4)
    sp.add_argument("--population", type=int, default=8)
    sp.add_argument("--elite", type=int, default=0,
                    help="GA paths kept per generation; 0: learner.yaml's (below --population)")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--learner", default="ga",
                    help="learner kind (default ga: a generation of --population paths, what "
                    "the README's row measured; '': learner.yaml's)")
    sp.add_argument("--ceiling-units", type=int, default=4,
                    help="units of fixed work of each kind for the machine's ceiling")
    sp.add_argument("--ceiling-scale", type=float, default=1.0,
                    help="size of a ceiling unit, a share of its full size")
    sp.add_argument("--json", default="", help="write the measurements to this file")
    wp = sub.add_parser("warm")
    wp.add_argument("--task", default="spc1")
    wp.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    wp.add_argument("--sim-budget", type=int, default=24)
    wp.add_argument("--budget", type=int, default=24)
    wp.add_argument("--workers", type=int, default=2)
    wp.add_argument("--learner", default="ga",
                    help="learner kind (default ga, what the README's row measured; '': "
                    "learner.yaml's)")
    wp.add_argument("--population", type=int, default=0,
                    help="candidates per generation of every run; 0: learner.yaml's")
    wp.add_argument("--elite", type=int, default=0,
                    help="GA paths kept per generation; 0: learner.yaml's")
    wp.add_argument("--warm-start-factor", type=float, default=1.0)
    wp.add_argument("--sim-seed-offset", type=int, default=100,
                    help="the nominal run of seed S learns with seed S + this (not the "
                    "perturbed runs' own draws: with equal seeds the cold run re-draws the "
                    "nominal run's candidates and finds its best path by replaying it)")
    wp.add_argument("--full", action="store_true", help="run the warm run's whole budget "
                    "(default: a generation at a time until it reaches the cold run's final)")
    wp.add_argument("--out", default="", help="directory of the run directories (default: a "
                    "new temporary one)")
    wp.add_argument("--initial-runs", type=int, default=INITIAL_RUNS,
                    help="runs of the initial and the warm paths outside the learning runs")
    wp.add_argument("--json", default="offline_warm.json")
    argv = sys.argv[1:] if argv is None else argv
    add_ray_parser(sub, "--quick" in argv)
    for p, quick in ((sp, QUICK_SPEED), (wp, QUICK_WARM)):
        p.add_argument("--quick", action="store_true",
                       help="a small sample: " + ", ".join(f"--{k.replace('_', '-')} {v}"
                                                           for k, v in quick.items()))
    if "--quick" in argv:  # its settings become the defaults: an explicit argument still wins
        sp.set_defaults(**QUICK_SPEED)
        wp.set_defaults(**QUICK_WARM)
    if not {"speed", "warm", "-h", "--help"} & set(argv):  # both measurements
        for what in ("speed", "warm"):
            run(ap.parse_args([what, *argv]))
    else:
        run(ap.parse_args(argv))


def run(args: argparse.Namespace) -> None:
    {"speed": speed, "warm": warm, "ray": ray_speed}[args.what](args)


if __name__ == "__main__":
    sys.exit(main())
