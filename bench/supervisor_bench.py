"""Supervisor overhead per trial, as a share of the trial's duration (target < 1 %).

The supervisor's own work in one trial — ``ask``, scoring the forces, appending the trial to
trials.jsonl (fsync), ``tell``, replacing checkpoint.json and best_path.yaml atomically,
building and serialising the /harness/paths markers — is timed here with the node's own code
(harness_learning.learning.loop / trial_log / ros.path_markers) over a whole run of ``--trials``
synthetic trials on the spc1 task (the state and the markers grow with the run, so late
trials cost more than early ones). The trial duration it is compared with comes from a real
run directory (``--run-dir``, default: the newest under runs/ with trials): the wall time of
execute + picture + restore of each trial. Without one, the path's execution time at the
task speed is used (a lower bound of a trial, so the share is an upper bound).

With ``--learning RUN_DIR...`` it instead summarises finished runs (e.g. the demo with three
seeds): the initial path's score (trial 0), the learner's best mean score at the end
(checkpoint), the reduction of |score| and its median over the runs (target ≥ 50 %).

The per-component times are printed as a markdown table. --quick: the same run with 24 trials.

Run: python bench/supervisor_bench.py [--trials 240] [--run-dir runs/demo_spc1_...] [--quick]
     python bench/supervisor_bench.py --learning runs/seed0 runs/seed1 runs/seed2
"""

from __future__ import annotations

import argparse
import io
import json
import tempfile
import time
from pathlib import Path as FsPath

import numpy as np

from harness_learning.learning import scoring
from harness_learning.learning.learners import load_learner_config
from harness_learning.learning.loop import LearningLoop, Trial, TrialOutcome, start_learner
from harness_learning.learning.memory import RunMemory
from harness_learning.learning.trial_log import TrialClock
from harness_learning.ros.path_markers import paths_marker_array
from harness_learning.tasks.path import load_task

ROOT = FsPath(__file__).resolve().parents[1]
WAITS = ("execute", "picture", "restore")  # laps spent waiting on other nodes
QUICK_TRIALS = 24  # synthetic trials with --quick


def newest_run(root: FsPath) -> FsPath | None:
    runs = [p.parent for p in (root / "runs").glob("*/trials.jsonl") if p.stat().st_size > 0]
    return max(runs, key=lambda p: p.stat().st_mtime) if runs else None


def run_trial_durations(run_dir: FsPath) -> tuple[np.ndarray, np.ndarray]:
    """Per-trial wall time [s] of the run (sum of its laps) and the supervisor's measured
    in-loop share of ask + score [s]."""
    totals, own = [], []
    for line in (run_dir / "trials.jsonl").read_text().splitlines():
        timing = json.loads(line).get("timing", {})
        if timing:
            totals.append(sum(timing.values()))
            own.append(sum(v for k, v in timing.items() if k not in WAITS))
    return np.array(totals), np.array(own)


def synthetic_forces(rng: np.random.Generator, n_r: int = 1000) -> np.ndarray:
    """(n_r,) contact force [N] shaped like a spc1 trial: a ramp, a peak, noise."""
    s = np.linspace(0.0, 1.0, n_r)
    peak = rng.uniform(4.0, 10.0) * np.exp(-((s - rng.uniform(0.3, 0.8)) / 0.08) ** 2)
    return 2.0 + 3.0 * s + peak + rng.normal(0.0, 0.2, n_r)


class SyntheticCell:
    """A cell (harness_learning.learning.loop.Cell) that returns synthetic spc1 forces at once;
    80 % of the trials insert."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def prepare(self) -> None:
        pass

    def perform(self, path, trial_index: int) -> TrialOutcome:
        ok = bool(self.rng.random() > 0.2)
        forces = synthetic_forces(self.rng) if ok else np.zeros(0)
        times = np.linspace(0.0, 20.0, len(path))
        return TrialOutcome(ok, ok, forces, 20.0, times, "" if ok else "not inserted",
                            {"execute": 20.0})


def overhead_per_trial(n_trials: int, workdir: FsPath, kind: str = "") -> dict[str, np.ndarray]:
    """Own time [s] per trial by component over a synthetic run of n_trials, measured in the
    node's own loop (LearningLoop) and marker code; the lap names are the supervisor's.
    kind: the learner's ("": learner.yaml's)."""
    task = load_task(ROOT / "config" / "tasks" / "spc1.yaml")
    config = load_learner_config(ROOT / "config" / "learner.yaml", seed=0, kind=kind or None)
    memory = RunMemory(workdir / "run")
    learner = start_learner(memory, task, config, resume=False, budget=n_trials)
    explored: list[np.ndarray] = []
    parts: dict[str, list[float]] = {k: [] for k in ("ask", "score", "memory", "markers")}

    def on_trial(trial: Trial, clock: TrialClock) -> None:
        clock.lap("memory")
        explored.append(trial.result.path.positions)
        best = learner.result
        array = paths_marker_array(task.initial_path.positions, explored,
                                   None if best is None else best.path.positions)
        array.serialize(io.BytesIO())
        clock.lap("markers")
        for k in parts:
            parts[k].append(clock.laps[k])

    LearningLoop(learner, SyntheticCell(), memory, task, on_trial=on_trial).run()
    return {k: np.array(v) for k, v in parts.items()}


def _best_repeated(trials) -> tuple[float, int] | None:
    """(mean score, runs) of the best path run at least twice with every run inserted: a
    less noise-favoured figure than a best single run (scores vary run to run)."""
    groups: dict[str, list] = {}
    for t in trials:
        groups.setdefault(json.dumps(t.result.path.to_dict()), []).append(t.result)
    means = [(float(np.mean([r.score for r in rs])), len(rs)) for rs in groups.values()
             if len(rs) >= 2 and all(r.ok for r in rs)]
    return max(means) if means else None


def learning_summary(run_dirs: list[FsPath]) -> None:
    """Per run: initial score, best mean score, |score| reduction [%]; then the median."""
    from harness_learning.learning.learners import from_state
    from harness_learning.learning.memory import RunMemory

    reductions = []
    for run_dir in run_dirs:
        memory = RunMemory(run_dir)
        trials = memory.read_trials()
        learner = from_state(memory.load().learner_state)
        initial = trials[0].result.score
        runs = [t.result.score for t in trials if t.result.path == learner.initial_path]
        best = learner.result
        if best is None or initial <= scoring.FAILURE_SCORE:
            print(f"{run_dir}: no successful initial path or no result, skipped")
            continue
        reduction = 100.0 * (1.0 - abs(best.mean_score) / abs(initial))
        reductions.append(reduction)
        ok = sum(t.result.ok for t in trials)
        repeated = _best_repeated(trials)
        print(f"{run_dir}: {len(trials)} trials ({ok} inserted), initial {initial:.1f} "
              f"(mean of its {len(runs)} runs {np.mean(runs):.1f}), best mean {best.mean_score:.1f}"
              f" over {best.runs} runs (generation {best.generation}): |score| "
              f"{reduction:+.1f} % lower; best path run >= 2 times, all inserted: "
              + ("none" if repeated is None else
                 f"{repeated[0]:.1f} over {repeated[1]} runs "
                 f"({100.0 * (1.0 - abs(repeated[0]) / abs(initial)):+.1f} %)"))
    if reductions:
        median = float(np.median(reductions))
        print(f"median |score| reduction over {len(reductions)} runs: {median:.1f} % "
              f"({'meets' if median >= 50.0 else 'misses'} the >= 50 % target)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=None,
                        help=f"synthetic trials (default 240, the thesis'; {QUICK_TRIALS} with "
                        "--quick)")
    parser.add_argument("--quick", action="store_true",
                        help=f"the same run with {QUICK_TRIALS} trials (a few seconds)")
    parser.add_argument("--learner", default="", help="learner kind ('': learner.yaml's)")
    parser.add_argument("--run-dir", type=FsPath, default=None,
                        help="run directory whose trial durations to compare with")
    parser.add_argument("--learning", type=FsPath, nargs="+", default=None,
                        help="summarise the score reduction of these finished runs instead")
    args = parser.parse_args()
    if args.learning:
        learning_summary(args.learning)
        return
    args.trials = args.trials or (QUICK_TRIALS if args.quick else 240)

    (ROOT / "runs").mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory(dir=ROOT / "runs", prefix=".bench_") as tmp:
        t0 = time.perf_counter()
        parts = overhead_per_trial(args.trials, FsPath(tmp), args.learner)
        wall = time.perf_counter() - t0
    own = sum(parts.values())
    print(f"supervisor own time per trial over {args.trials} synthetic spc1 trials "
          f"({wall:.1f} s in all):")
    print("| part | median [ms] | max [ms] | mean of the last 10 trials [ms] |")
    print("|---|---|---|---|")
    for k, v in [*parts.items(), ("total", own)]:
        print(f"| {k} | {1e3 * np.median(v):.2f} | {1e3 * v.max():.2f} "
              f"| {1e3 * v[-10:].mean():.2f} |")

    run_dir = args.run_dir or newest_run(ROOT)
    if run_dir is not None and (run_dir / "trials.jsonl").exists():
        totals, in_loop = run_trial_durations(run_dir)
        trial = float(np.median(totals))
        print(f"trial duration: median {trial:.2f} s over {totals.size} trials of {run_dir} "
              f"(in-loop ask + score there: median {1e3 * np.median(in_loop):.2f} ms)")
    else:
        task = load_task(ROOT / "config" / "tasks" / "spc1.yaml")
        trial = task.initial_path.length / task.speed
        print(f"trial duration: no run directory, lower bound {trial:.2f} s = spc1 path length "
              f"{task.initial_path.length:.3f} m / speed {task.speed} m/s")
    share = 100.0 * np.median(own) / trial
    mean = 100.0 * np.mean(own) / trial
    p95 = 100.0 * np.percentile(own, 95) / trial
    worst = 100.0 * own.max() / trial
    verdict = "meets" if mean < 1.0 else "misses"
    print(f"overhead / trial duration: median {share:.3f} %, mean {mean:.3f} % ({verdict} the "
          f"< 1 % target), 95th percentile {p95:.3f} %, worst {worst:.3f} %")

if __name__ == "__main__":
    main()
