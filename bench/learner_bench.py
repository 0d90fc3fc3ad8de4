"""Learners side by side on the simulated board (issue 14): no ROS, one world per worker.

For every task, initial path ("own": the task file's; "perturbed": each free waypoint moved
by a seeded uniform offset within 60 % of its bound, redrawn until the path still inserts)
and seed, every learner starts from the same path with the same seed, the same score kind
(config/learner.yaml) and the same trial function: `Runner.run_task` with the candidate's
points, then the bundle released, 0.3 s of settling and `World.cable_in_clip` (the camera's
ground truth); score = scoring.trial_score. The k-th trial of every learner of one (task,
initial, seed) gets the same sensor-noise seed (when the runner takes one).

Measured per learner and (task, initial): the |score| reduction 1 − mean|S_best|/mean|S_0| of
the learner's reported best path re-run 3 times (outside its budget; not its best single run)
at 16, 32 and 64 trials, S_0 the initial path's mean over 3 runs (a failed re-run makes the
reduction "fail", counted as the worst value in the medians); the share of failed trials
(motion failed, force-limit stop, not inserted); wall seconds per trial (trial function) and
the learner's own seconds per trial (ask + tell). Output: a table on stdout (medians over
seeds), a JSON file with every run (written after each finished run) and a plot of the
best-so-far curves |S_reported|/|S_0| over the trials (median and quartiles over seeds).

    python bench/learner_bench.py [--tasks spc1 tpc1] [--seeds 0 1 2] [--budget 64]
        [--learners ga cmaes random bo] [--initial own perturbed] [--workers 2]
        [--json learner_bench.json] [--plot learner_bench.png] [--set bo.budget=32 ...]
    python bench/learner_bench.py --summarise learner_bench.json   # table + plot of a (partial) run
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import platform
import subprocess
import time
from pathlib import Path as FsPath
from typing import Any

os.environ.setdefault("MUJOCO_GL", "osmesa")

import numpy as np

from harness_learning import scoring
from harness_learning.learners import (
    LearnerConfig,
    TrialResult,
    load_learner_config,
    make_learner,
)
from harness_learning.learners.box import BoxSpace
from harness_learning.path import Path
from harness_learning.sim import World, load_board_config
from harness_learning.sim.offline.pool import WorkerPool
from harness_learning.sim.runner import PACKAGE_ROOT, Runner

#: The learners compared, with the settings each is run with (the rest: config/learner.yaml).
LEARNERS: dict[str, dict[str, Any]] = {
    "ga": {"kind": "ga", "population": 8, "elite": 4, "step": 0.01},  # the thesis' settings
    "cmaes": {"kind": "cmaes", "population": 8, "step": 0.01},
    "random": {"kind": "random", "population": 8},
    "bo": {"kind": "bo", "batch": 4, "reruns": 1, "trust_region": 1.0},
}
CHECKPOINTS = (16, 32, 64)  # [trials] at which the reported best is re-run
RERUNS = 3  # runs of a best (and of the initial) path per evaluation
SETTLE_STEPS = 300  # [world steps] after the release, before the clip is checked
PERTURB_SHARE = 0.6  # offsets within this share of each waypoint's bound
PERTURB_TRIES = 20  # perturbed paths drawn at most until one inserts
EVAL_NOISE = 10_000_000  # noise seeds of the evaluation re-runs start here

_RUNNER: Runner | None = None


def runner() -> Runner:
    """This process' world (built on first use; each worker process has its own)."""
    global _RUNNER
    if _RUNNER is None:
        world = World(load_board_config(PACKAGE_ROOT / "config" / "board.yaml"), seed=0,
                      noise=True)
        _RUNNER = Runner(world)
    return _RUNNER


def _inserted(run: Runner, task: Any) -> bool:
    """Releases the bundle, lets it settle and asks the world whether it is in the clip."""
    world = run.world
    if getattr(world, "grasped", None) is not None:
        world.release()
    world.step(world.joint_positions, n=SETTLE_STEPS)
    return bool(world.cable_in_clip(task.cable, task.clip))


def _waypoint_samples(result: Any, path: Path, n_r: int) -> np.ndarray | None:
    """Measured sample index of every path point (start included), None if unknown."""
    times = np.asarray(getattr(result, "waypoint_times", []), dtype=float).reshape(-1)
    if times.size == len(path) - 1:  # a runner that does not report the start
        times = np.concatenate([[0.0], times])
    if times.size != len(path) or n_r == 0 or result.duration <= 0.0:
        return None
    return scoring.waypoint_samples_from_times(times, result.duration, n_r)


def run_trial(task_name: str, path: Path, score_kind: str, noise_seed: int) -> TrialResult:
    """One trial in this process' world: run, release, check the clip, score."""
    run = runner()
    task = run.task(task_name)
    extra = ({"noise_seed": noise_seed}
             if "noise_seed" in inspect.signature(run.run_task).parameters else {})
    t0 = time.perf_counter()
    result = run.run_task(task_name, path.positions, **extra)
    inserted = bool(result.success) and _inserted(run, task)
    ok = bool(result.success) and inserted
    score, penalties = scoring.trial_score(result.success, inserted, result.forces, score_kind)
    forces = np.asarray(result.forces, dtype=float) if ok else np.zeros(0)
    message = result.message or ("" if inserted else "not inserted")
    return TrialResult(path, bool(result.success), inserted, forces, score, penalties,
                       _waypoint_samples(result, path, forces.size), float(result.duration),
                       message, {"trial": time.perf_counter() - t0})


def evaluate(task_name: str, path: Path, score_kind: str, noise_seed: int) -> list[float]:
    """Scores of RERUNS runs of path (FAILURE_SCORE for a failed run)."""
    return [run_trial(task_name, path, score_kind, noise_seed + k).score for k in range(RERUNS)]


def initial_path(job: dict[str, Any]) -> dict[str, Any]:
    """Phase 1: the (task, initial, seed)'s starting path and its score over RERUNS runs."""
    task = runner().task(job["task"])
    path, tries = task.initial_path, 0
    if job["initial"] == "perturbed":
        space = BoxSpace(path)
        rng = np.random.default_rng([job["seed"], 7919])
        for tries in range(1, PERTURB_TRIES + 1):
            candidate = path
            for i in space.free:
                wp = path.waypoints[i]
                offset = rng.uniform(-PERTURB_SHARE, PERTURB_SHARE, 3) * wp.bound
                candidate = candidate.moved(i, np.clip(np.asarray(wp.position) + offset,
                                                       wp.lower, wp.upper))
            if run_trial(job["task"], candidate, job["score_kind"], EVAL_NOISE - tries).ok:
                path = candidate
                break
        else:
            return {**job, "path": None, "tries": tries, "scores": []}
    scores = evaluate(job["task"], path, job["score_kind"], EVAL_NOISE + 1000 * job["seed"])
    return {**job, "path": path.to_dict(), "tries": tries, "scores": scores}


def learn(job: dict[str, Any]) -> dict[str, Any]:
    """Phase 2: one learner run from the job's initial path, evaluated at the checkpoints."""
    start = Path.from_dict(job["path"])
    s0 = float(np.mean(np.abs(job["initial_scores"])))
    config = LearnerConfig(**{**job["base_config"], **job["settings"],
                              "budget": job["budget"], "seed": job["seed"],
                              "saturation_generations": 10**6})
    learner = make_learner(start, config)
    curve: list[float] = []
    told: list[list[Any]] = []  # score, ok, message of every trial
    failed, wall, own = 0, 0.0, 0.0
    checkpoints: dict[str, Any] = {}
    t = time.perf_counter()
    while not learner.stop():
        paths = learner.ask()
        own += time.perf_counter() - t
        for p in paths:
            r = run_trial(job["task"], p, config.score_kind, 1000 * job["seed"] + learner.trials)
            told.append([r.score, r.ok, r.message[:80]])
            wall += r.timing["trial"]
            failed += not r.ok
            t = time.perf_counter()
            learner.tell([r])
            own += time.perf_counter() - t
            best = learner.result
            curve.append(abs(best.mean_score) / s0 if best else 1.0)
            if learner.trials in CHECKPOINTS:
                checkpoints[str(learner.trials)] = _checkpoint(job, best, s0)
            t = time.perf_counter()
    return {key: job[key] for key in ("task", "initial", "seed", "learner", "budget")} | {
        "s0": s0, "trials": learner.trials, "failed_share": failed / max(learner.trials, 1),
        "wall_per_trial": wall / max(learner.trials, 1),
        "learner_per_trial": own / max(learner.trials, 1), "curve": curve, "told": told,
        "settings": job["settings"],
        "checkpoints": checkpoints, "events": getattr(learner, "events", None)
        or getattr(learner, "restarts", None) or []}


def _checkpoint(job: dict[str, Any], best: Any, s0: float) -> dict[str, Any]:
    if best is None:
        return {"reduction": None, "scores": [], "runs": 0, "why": "no successful path"}
    scores = evaluate(job["task"], best.path, job["base_config"]["score_kind"],
                      EVAL_NOISE + 100_000 + 1000 * job["seed"])
    ok = all(s > scoring.FAILURE_SCORE for s in scores)
    return {"reduction": 1.0 - float(np.mean(np.abs(scores))) / s0 if ok else None,
            "scores": scores, "runs": best.runs, "reported": best.mean_score,
            "path": best.path.to_dict()}


# --- summary ------------------------------------------------------------------------------

def _median(values: list[float | None]) -> float | None:
    """Median with None (a failed evaluation) as the worst value; None if the median is."""
    v = sorted(-math.inf if x is None else x for x in values)
    if not v:
        return None
    m = v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])
    return None if math.isinf(m) else float(m)


def summarise(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    keys = sorted({(r["task"], r["initial"], r["learner"]) for r in runs})
    for task, initial, learner in keys:
        group = [r for r in runs if (r["task"], r["initial"], r["learner"]) == (task, initial,
                                                                                  learner)]
        row: dict[str, Any] = {"task": task, "initial": initial, "learner": learner,
                               "seeds": len(group)}
        for c in CHECKPOINTS:
            values = [r["checkpoints"][str(c)]["reduction"] for r in group
                      if str(c) in r["checkpoints"]]
            row[f"reduction_{c}"] = _median(values) if values else "n/a"
            row[f"failed_evaluations_{c}"] = sum(v is None for v in values)
        row["failed_share"] = float(np.median([r["failed_share"] for r in group]))
        row["wall_per_trial"] = float(np.median([r["wall_per_trial"] for r in group]))
        row["learner_per_trial"] = float(np.median([r["learner_per_trial"] for r in group]))
        rows.append(row)
    return rows


def print_table(rows: list[dict[str, Any]]) -> None:
    def cell(v: Any) -> str:
        return v if isinstance(v, str) else "fail" if v is None else f"{100 * v:6.1f} %"
    head = (f"{'task':6} {'initial':9} {'learner':7} {'seeds':>5} "
            + " ".join(f"{'red@' + str(c):>9}" for c in CHECKPOINTS)
            + f" {'failed':>7} {'s/trial':>8} {'learner s':>9}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['task']:6} {r['initial']:9} {r['learner']:7} {r['seeds']:5d} "
              + " ".join(f"{cell(r[f'reduction_{c}']):>9}" for c in CHECKPOINTS)
              + f" {100 * r['failed_share']:6.1f}% {r['wall_per_trial']:8.2f} "
              f"{r['learner_per_trial']:9.3f}")


def plot(runs: list[dict[str, Any]], filename: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(r["task"], r["initial"]) for r in runs})
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4), squeeze=False)
    for ax, (task, initial) in zip(axes[0], panels, strict=True):
        for learner in LEARNERS:
            curves = [r["curve"] for r in runs if (r["task"], r["initial"], r["learner"])
                      == (task, initial, learner)]
            if not curves:
                continue
            n = min(len(c) for c in curves)
            c = np.array([c[:n] for c in curves])
            q1, med, q3 = np.percentile(c, [25, 50, 75], axis=0)
            x = np.arange(1, n + 1)
            ax.plot(x, med, label=f"{learner} ({len(curves)} seeds)")
            ax.fill_between(x, q1, q3, alpha=0.2)
        ax.set_yscale("log")
        ax.set_xlabel("trials")
        ax.set_ylabel("reported best |S| / initial |S|")
        ax.set_title(f"{task}, {initial} initial path")
        ax.legend()
    fig.tight_layout()
    fig.savefig(filename, dpi=100)


# --- main ---------------------------------------------------------------------------------

def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], cwd=PACKAGE_ROOT, capture_output=True, text=True,
                              check=False).stdout.strip()
    except OSError:
        return ""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", nargs="+", default=["spc1", "tpc1"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--budget", type=int, default=64)
    ap.add_argument("--learners", nargs="+", default=list(LEARNERS), choices=list(LEARNERS))
    ap.add_argument("--initial", nargs="+", default=["own", "perturbed"],
                    choices=["own", "perturbed"])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--summarise", metavar="JSON",
                    help="only print the table and plot the curves of an earlier (partial) run")
    ap.add_argument("--set", nargs="*", default=[], metavar="LEARNER.KEY=VALUE",
                    help="change a learner's setting, e.g. bo.budget=32")
    ap.add_argument("--json", default="learner_bench.json")
    ap.add_argument("--plot", default="learner_bench.png")
    args = ap.parse_args()
    if args.summarise:
        runs = json.loads(FsPath(args.summarise).read_text())["runs"]
        print_table(summarise(runs))
        plot(runs, args.plot)
        print(f"{len(runs)} runs of {args.summarise}; wrote {args.plot}")
        return
    base = load_learner_config(PACKAGE_ROOT / "config" / "learner.yaml").to_dict()
    for item in args.set:
        name, _, value = item.partition("=")
        learner, _, key = name.partition(".")
        if learner not in LEARNERS or key not in base or not value:
            raise SystemExit(f"--set {item[:200]!r}: expected LEARNER.KEY=VALUE with LEARNER in "
                             f"{', '.join(LEARNERS)} and KEY a learner.yaml key")
        LEARNERS[learner][key] = type(base[key])(value)
    meta = {"args": vars(args), "commit": _git("rev-parse", "HEAD"),
            "sim_dirty": _git("status", "--porcelain", "--", "src/harness_learning/sim",
                              "config/board.yaml"),
            "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                        "load_start": os.getloadavg()},
            "learners": LEARNERS, "score_kind": base["score_kind"], "started": time.time()}
    jobs = [{"task": t, "initial": i, "seed": s, "score_kind": base["score_kind"]}
            for s in args.seeds for t in args.tasks for i in args.initial]
    t0 = time.perf_counter()
    # harness_learning.sim.offline's pool (spawned workers given the devel space's package, each
    # building its own world; a worker that dies costs its job only, run again in a new one)
    with WorkerPool(min(args.workers, len(jobs))) as pool:
        starts = pool.map(initial_path, jobs)
        learn_jobs = [{**j, "learner": name, "base_config": base,
                       "budget": LEARNERS[name].get("budget", args.budget),
                       "settings": dict(LEARNERS[name]),
                       "initial_scores": j["scores"]}
                      for j in starts if j["path"] is not None
                      and all(s > scoring.FAILURE_SCORE for s in j["scores"])
                      for name in args.learners]
        meta["initial_paths"] = starts
        runs: list[dict[str, Any]] = []
        for run in pool.imap_unordered(learn, learn_jobs):
            runs.append(run)
            print(f"[{time.perf_counter() - t0:7.0f} s] {run['task']} {run['initial']} "
                  f"seed {run['seed']} {run['learner']}: "
                  + ", ".join(f"{c}: {v['reduction']}" for c, v in run["checkpoints"].items())
                  + f", failed {run['failed_share']:.2f}", flush=True)
            _write(args.json, meta, runs)
    meta["wall_seconds"] = time.perf_counter() - t0
    meta["machine"]["load_end"] = os.getloadavg()
    rows = _write(args.json, meta, runs)
    print_table(rows)
    plot(runs, args.plot)
    print(f"wrote {args.json} and {args.plot} in {meta['wall_seconds']:.0f} s")


def _write(filename: str, meta: dict[str, Any], runs: list[dict[str, Any]]) -> list[Any]:
    rows = summarise(runs)
    tmp = FsPath(f"{filename}.tmp")
    tmp.write_text(json.dumps({**meta, "summary": rows, "runs": runs}, indent=1))
    tmp.replace(filename)
    return rows


if __name__ == "__main__":
    main()
