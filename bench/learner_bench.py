"""Learners side by side on the simulated board: no ROS, one world per worker.

(Over 400 lines: a benchmark's protocol, its resumable store and its summary belong to one
measurement; the code fingerprint and replay guard the stored results it prints.)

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
seeds, the number of seeds of each row), a JSON file with every run (written after each
finished run and each initial path) and a plot of the best-so-far curves |S_reported|/|S_0|
over the trials (median and quartiles over seeds). Simulation faults (sim.fault.SimulationFault:
a diverged physics step fails the trial with the fault's message, as the runner reports it)
are counted, not hidden in the failed share: per run (its trials and its checkpoints' re-runs,
``simulation_faults``), per initial path, and in the table's "faults" column (the sum over the
row's runs; "?" when a stored run predates the count).

Deterministic runs, so a protocol can be gathered over several sessions (--resume): a run is
a function of its key (task, initial, seed, learner, its settings, budget, score kind) and
of the code: every trial restores the task's start state and restarts the sensor
noise from its own seed (learning trial k of seed s: 1000·s + k; re-runs from EVAL_NOISE on),
whichever worker runs it and whatever it ran before (checked: the same job run twice, in fresh
worker processes and after other tasks' jobs, gives identical scores, trial by trial).
``--resume`` reads the --json file, keeps its runs and initial paths and runs only the missing
(task, initial, seed, learner) runs; it refuses a file made with other code: the JSON's meta
holds a fingerprint of what a trial depends on (CODE_PATHS: the simulator, the learners, the
score, the path/execution code the simulator runs, the C++ core, the board, robot and task
files; Python compared without comments and docstrings, YAML as data) and the bench's own
protocol constants (PROTOCOL), and a difference is named file by file (each run records the
fingerprint it ran with). ``--accept-code-change`` continues a file whose code changed only
after one stored initial path per task re-runs with the path and scores the file holds, and,
when a learner's code changed, the first LEARNER_REPLAY_TRIALS trials of one stored run per
learner re-run with the scores it holds, exactly (recorded in the session's meta; a learner's
change that only shows later in a run is not caught). ``--replace bo`` is for a learner
changed on purpose: its stored runs are dropped (how many, in the session's meta) and run
again with its new code; the other learners' runs are replayed as above. Without --resume an
existing --json file with runs is refused (not overwritten). Jobs run most informative first,
so a partial run is already a comparison: all tasks, own initial paths, the first five seeds,
ga and bo; then the perturbed initial paths; then the other learners; then further seeds.

    python bench/learner_bench.py [--tasks spc1 tpc1] [--seeds 0 1 2] [--budget 64]
        [--learners ga cmaes random bo] [--initial own perturbed] [--workers 2]
        [--json learner_bench.json] [--plot learner_bench.png] [--set bo.budget=32 ...]
        [--resume [--accept-code-change] [--replace bo ...]]
    python bench/learner_bench.py --summarise learner_bench.json   # table + plot of a (partial) run
    python bench/learner_bench.py --quick   # the same protocol on a small sample (QUICK)

``--quick``: the code path above on QUICK's sample (one task, own initial path, one seed, ga,
bo and profile with small generations, a QUICK budget and one checkpoint at its end), its JSON
and plot in a temporary directory removed at the end: it reads and writes nothing else
(bench/results/ is not touched) and starts a new file (no --resume), so it runs whatever the
code.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import inspect
import itertools
import json
import math
import os
import platform
import re
import subprocess
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path as FsPath
from typing import Any

os.environ.setdefault("MUJOCO_GL", "osmesa")

import numpy as np
import yaml

from harness_learning.learning import scoring
from harness_learning.learning.learners import (
    LearnerConfig,
    TrialResult,
    load_learner_config,
    make_learner,
)
from harness_learning.learning.learners.box import BoxSpace
from harness_learning.learning.memory import SIMULATION_FAULT
from harness_learning.sim import SimulationFault, World, load_board_config
from harness_learning.sim.offline.pool import WorkerPool
from harness_learning.sim.runner import PACKAGE_ROOT, Runner
from harness_learning.tasks.path import Path

#: The learners compared, with the settings each is run with: every config key its learner
#: reads but score_kind (config/learner.yaml's), budget and seed (the run's), so that the
#: settings and the learners' code (in the fingerprint) say what a run did.
LEARNERS: dict[str, dict[str, Any]] = {
    "ga": {"kind": "ga", "population": 8, "elite": 4, "step": 0.01},  # the thesis' settings
    "cmaes": {"kind": "cmaes", "population": 8, "step": 0.01},
    "random": {"kind": "random", "population": 8},
    "bo": {"kind": "bo", "batch": 4, "reruns": 1, "trust_region": 1.0},
    "profile": {"kind": "profile", "batch": 4, "reruns": 1, "trust_region": 0.5},
}
CHECKPOINTS = (16, 32, 64)  # [trials] at which the reported best is re-run
#: [trials] of one stored run per learner that an accepted change of a learner's code re-runs
LEARNER_REPLAY_TRIALS = 16
RERUNS = 3  # runs of a best (and of the initial) path per evaluation
SETTLE_STEPS = 300  # [world steps] after the release, before the clip is checked
PERTURB_SHARE = 0.6  # offsets within this share of each waypoint's bound
PERTURB_TRIES = 20  # perturbed paths drawn at most until one inserts
EVAL_NOISE = 10_000_000  # noise seeds of the evaluation re-runs start here
NO_SATURATION = 10**6  # saturation_generations of every run: learners stop on their budget
INITIALS = ("own", "perturbed")
#: --quick's sample: what it sets unless given on the command line ("set": --set's items)
QUICK: dict[str, Any] = {"tasks": ["spc1"], "seeds": [0], "initial": ["own"],
                         "learners": ["ga", "bo", "profile"], "budget": 2, "checkpoints": [2],
                         "set": ["ga.population=2", "ga.elite=1", "bo.batch=2"]}
PRIORITY_LEARNERS = ("ga", "bo")  # run first: the thesis' method and the candidate default
PRIORITY_SEEDS = 5  # the first this many seeds (of --seeds) run before any further one

#: The bench's own choices that change what a run measures; a --resume file must have the
#: same. Bump "version" when run_trial, initial_path, learn or _checkpoint change.
PROTOCOL: dict[str, Any] = {"version": 1, "checkpoints": list(CHECKPOINTS), "reruns": RERUNS,
                            "settle_steps": SETTLE_STEPS, "perturb_share": PERTURB_SHARE,
                            "perturb_tries": PERTURB_TRIES, "eval_noise": EVAL_NOISE}

#: What a trial's outcome depends on, relative to the package root (directories: every file
#: under them): the simulator, the learners, the score, the path and execution code the
#: simulator runs, the C++ core, the board, robot and task files, the URDF template.
CODE_PATHS = ("src/harness_learning/sim", "src/harness_learning/learning/learners",
              "src/harness_learning/learning/scoring.py", "src/harness_learning/tasks/path.py",
              "src/harness_learning/execution", "src/harness_learning/common",
              "src/harness_learning/board/layout.py", "src/harness_learning/robot/config.py",
              "src/harness_learning/robot/description.py",
              "src/core", "config/board.yaml", "config/robot.yaml", "config/tasks", "urdf")
#: Under CODE_PATHS but no part of a trial: the offline learning loop and the worker pool.
CODE_EXCLUDED = ("src/harness_learning/sim/offline",)
_C_COMMENT = re.compile(rb"//[^\n]*|/\*.*?\*/", re.S)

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
    """One trial in this process' world: run, release, check the clip, score. A simulation
    fault (in the motion or while the bundle settles) fails it with the fault's message
    (is_fault); the next trial's start state re-arms the world."""
    run = runner()
    task = run.task(task_name)
    extra = ({"noise_seed": noise_seed}
             if "noise_seed" in inspect.signature(run.run_task).parameters else {})
    t0 = time.perf_counter()
    result = run.run_task(task_name, path.positions, **extra)
    success, message = bool(result.success), result.message
    try:
        inserted = success and _inserted(run, task)
    except SimulationFault as fault:
        success, inserted, message = False, False, str(fault)
    ok = success and inserted
    score, penalties = scoring.trial_score(success, inserted, result.forces, score_kind)
    forces = np.asarray(result.forces, dtype=float) if ok else np.zeros(0)
    message = message or ("" if inserted else "not inserted")
    # the runner's duration: the stop's sample time after a force-limit (or other) stop, the
    # motion's end when it ran to the end (then not inserted)
    return TrialResult(path, success, inserted, forces, score, penalties,
                       _waypoint_samples(result, path, forces.size), float(result.duration),
                       message, {"trial": time.perf_counter() - t0},
                       failure_time=None if ok else float(result.duration))


def is_fault(message: str) -> bool:
    """Whether a trial's message (a TrialResult's, or a run's ``told`` one) is a simulation
    fault's."""
    return message.startswith(SIMULATION_FAULT)


def evaluate(task_name: str, path: Path, score_kind: str,
             noise_seed: int) -> tuple[list[float], int]:
    """Scores of RERUNS runs of path (FAILURE_SCORE for a failed run) and how many of the
    runs a simulation fault ended."""
    results = [run_trial(task_name, path, score_kind, noise_seed + k) for k in range(RERUNS)]
    return [r.score for r in results], sum(is_fault(r.message) for r in results)


def initial_path(job: dict[str, Any]) -> dict[str, Any]:
    """Phase 1: the (task, initial, seed)'s starting path and its score over RERUNS runs."""
    task = runner().task(job["task"])
    path, tries, faults = task.initial_path, 0, 0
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
            tried = run_trial(job["task"], candidate, job["score_kind"], EVAL_NOISE - tries)
            faults += is_fault(tried.message)
            if tried.ok:
                path = candidate
                break
        else:
            return {**job, "path": None, "tries": tries, "scores": [],
                    "simulation_faults": faults}
    scores, more = evaluate(job["task"], path, job["score_kind"], EVAL_NOISE + 1000 * job["seed"])
    return {**job, "path": path.to_dict(), "tries": tries, "scores": scores,
            "simulation_faults": faults + more}


def learn(job: dict[str, Any]) -> dict[str, Any]:
    """Phase 2: one learner run from the job's initial path, evaluated at the checkpoints."""
    start = Path.from_dict(job["path"])
    s0 = float(np.mean(np.abs(job["initial_scores"])))
    config = LearnerConfig(**job["config"], budget=job["budget"], seed=job["seed"])
    learner = make_learner(start, config)
    stop_after = job.get("stop_after")  # a learner replay: its first trials only, no checkpoint
    curve: list[float] = []
    told: list[list[Any]] = []  # score, ok, message of every trial
    failed, wall, own = 0, 0.0, 0.0
    checkpoints: dict[str, Any] = {}
    t = time.perf_counter()
    while not learner.stop() and (stop_after is None or learner.trials < stop_after):
        paths = learner.ask()[: None if stop_after is None else stop_after - learner.trials]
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
            if learner.trials in job.get("checkpoints", CHECKPOINTS) and stop_after is None:
                checkpoints[str(learner.trials)] = _checkpoint(job, best, s0)
            t = time.perf_counter()
    faults = sum(is_fault(message) for _, _, message in told) \
        + sum(c.get("simulation_faults", 0) for c in checkpoints.values())
    return {key: job[key] for key in (*KEY_FIELDS, "config", "code")} | {
        "s0": s0, "trials": learner.trials, "failed_share": failed / max(learner.trials, 1),
        "simulation_faults": faults,
        "wall_per_trial": wall / max(learner.trials, 1),
        "learner_per_trial": own / max(learner.trials, 1), "curve": curve, "told": told,
        "checkpoints": checkpoints, "events": getattr(learner, "events", None)
        or getattr(learner, "restarts", None) or []}


def _checkpoint(job: dict[str, Any], best: Any, s0: float) -> dict[str, Any]:
    if best is None:
        return {"reduction": None, "scores": [], "runs": 0, "why": "no successful path",
                "simulation_faults": 0}
    scores, faults = evaluate(job["task"], best.path, job["score_kind"],
                              EVAL_NOISE + 100_000 + 1000 * job["seed"])
    ok = all(s > scoring.FAILURE_SCORE for s in scores)
    return {"reduction": 1.0 - float(np.mean(np.abs(scores))) / s0 if ok else None,
            "scores": scores, "runs": best.runs, "reported": best.mean_score,
            "path": best.path.to_dict(), "simulation_faults": faults}


# --- jobs and resuming ---------------------------------------------------------------------

KEY_FIELDS = ("task", "initial", "seed", "learner", "settings", "budget", "score_kind")
START_FIELDS = ("task", "initial", "seed", "score_kind")


def run_config(base: Mapping[str, Any], settings: Mapping[str, Any]) -> dict[str, Any]:
    """The learner config a run uses, but for its budget and seed (fields of their own):
    config/learner.yaml's values, the learner's settings over them, no saturation stop."""
    config = {**base, **settings, "saturation_generations": NO_SATURATION}
    return {k: config[k] for k in sorted(config) if k not in ("budget", "seed")}


def run_key(run: Mapping[str, Any]) -> tuple[Any, ...]:
    """What makes a run (or a job) the same run: task, initial, seed, learner, its settings
    (canonical JSON: LEARNERS' entry after --set, which names every config key its learner
    reads; the code that reads them is in the fingerprint), budget [trials], score kind."""
    return (str(run["task"]), str(run["initial"]), int(run["seed"]), str(run["learner"]),
            json.dumps(run["settings"], sort_keys=True), int(run["budget"]),
            str(run["score_kind"]))


def start_key(job: Mapping[str, Any]) -> tuple[Any, ...]:
    """What makes an initial path (and its 3-run score) the same: task, initial, seed, score
    kind."""
    return (str(job["task"]), str(job["initial"]), int(job["seed"]), str(job["score_kind"]))


def make_jobs(tasks: Sequence[str], initials: Sequence[str], seeds: Sequence[int],
              learners: Sequence[str], base: Mapping[str, Any],
              budget: int) -> list[dict[str, Any]]:
    """Every learner run of the protocol, most informative first (order_jobs)."""
    jobs = []
    for task in tasks:
        for initial in initials:
            for seed in seeds:
                for name in learners:
                    settings = {k: v for k, v in LEARNERS[name].items()
                                if k not in ("budget", "seed")}  # fields of their own
                    jobs.append({"task": task, "initial": initial, "seed": int(seed),
                                 "learner": name, "score_kind": base["score_kind"],
                                 "budget": int(LEARNERS[name].get("budget", budget)),
                                 "settings": settings, "config": run_config(base, settings)})
    return order_jobs(jobs, tasks, seeds, learners)


def order_jobs(jobs: Sequence[dict[str, Any]], tasks: Sequence[str], seeds: Sequence[int],
               learners: Sequence[str]) -> list[dict[str, Any]]:
    """Jobs in the order a partial run is most useful: the first PRIORITY_SEEDS seeds before
    the others; among them PRIORITY_LEARNERS (ga, bo) before the rest; own initial paths
    before perturbed ones; then seed by seed, task by task (every task gets seed k before any
    gets seed k + 1), learners in the given order."""
    seeds, tasks, learners = list(seeds), list(tasks), list(learners)

    def rank(job: Mapping[str, Any]) -> tuple[int, ...]:
        s = seeds.index(job["seed"])
        return (s >= PRIORITY_SEEDS, job["learner"] not in PRIORITY_LEARNERS,
                INITIALS.index(job["initial"]), s, tasks.index(job["task"]),
                learners.index(job["learner"]))

    return sorted(jobs, key=rank)


def pending(jobs: Sequence[dict[str, Any]], runs: Sequence[Mapping[str, Any]]) -> list[Any]:
    """The jobs with no run of the same key in runs, in their order."""
    done = {run_key(r) for r in runs}
    return [j for j in jobs if run_key(j) not in done]


def _meaning(path: FsPath) -> bytes:
    """A file's content as far as it can change a trial: Python as its syntax tree without
    docstrings (comments are not in it), YAML as data, C/C++ without comments and blank
    space, anything else as bytes."""
    data = path.read_bytes()
    if path.suffix == ".py":
        tree = ast.parse(data)
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if (isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef
                           | ast.AsyncFunctionDef) and body and isinstance(body[0], ast.Expr)
                    and isinstance(body[0].value, ast.Constant)
                    and isinstance(body[0].value.value, str)):
                node.body = body[1:] or [ast.Pass()]
        return ast.dump(tree).encode()
    if path.suffix in (".yaml", ".yml"):
        return json.dumps(yaml.safe_load(data), sort_keys=True).encode()
    if path.suffix in (".c", ".cc", ".cpp", ".h", ".hpp"):
        return b" ".join(_C_COMMENT.sub(b" ", data).split())
    return data


def code_fingerprint(root: FsPath = PACKAGE_ROOT, paths: Sequence[str] = CODE_PATHS,
                     excluded: Sequence[str] = CODE_EXCLUDED) -> dict[str, Any]:
    """{"hash": sha256 over every file, "files": {path relative to root: its sha256 (16 hex
    digits)}} of the files under `paths` but not under `excluded` (caches and compiled
    Python left out)."""
    files: dict[str, str] = {}
    for name in paths:
        top = root / name
        found = sorted(top.rglob("*")) if top.is_dir() else [top] if top.exists() else []
        for f in found:
            rel = f.relative_to(root).as_posix()
            if (f.is_file() and "__pycache__" not in f.parts and f.suffix != ".pyc"
                    and not any(rel.startswith(x + "/") for x in excluded)):
                files[rel] = hashlib.sha256(_meaning(f)).hexdigest()[:16]
    whole = hashlib.sha256("\n".join(f"{k} {v}" for k, v in sorted(files.items())).encode())
    return {"hash": whole.hexdigest(), "files": files}


def check_resumable(old: Mapping[str, Any], code: Mapping[str, Any],
                    protocol: Mapping[str, Any], filename: str,
                    accept_change: bool = False) -> list[str]:
    """The files whose code differs from the meta `old` of an earlier bench file ([]: the
    same code). Raises ValueError, naming what differs, when the protocol differs or the code
    does, unless `accept_change` (the caller then re-runs initial paths to show that the
    trials did not change, replay_jobs, and, when a learner's code changed, the first
    LEARNER_REPLAY_TRIALS trials of one stored run per learner: learner_replay_jobs)."""
    old_code = old.get("code")
    if not isinstance(old_code, Mapping) or "hash" not in old_code:
        raise ValueError(f"--resume {filename}: the file holds no code fingerprint (made by an "
                         f"older learner_bench.py): its runs cannot be checked against this "
                         f"code; start a new --json file")
    if old_code["hash"] != code["hash"]:
        before, now = old_code.get("files", {}), code["files"]
        changed = sorted(k for k in set(before) | set(now) if before.get(k) != now.get(k))
        how = {k: "new" if k not in before else "gone" if k not in now else "changed"
               for k in changed}
        what = (", ".join(f"{k} ({how[k]})" for k in changed[:6])
                + (", ..." if len(changed) > 6 else ""))
        if not accept_change:
            hint = ("; if the change cannot alter a trial, --accept-code-change continues the "
                    "file once one initial path per task (and, for a learner's change, the "
                    f"first {LEARNER_REPLAY_TRIALS} trials of one run per learner) re-run "
                    "with the scores it holds")
            raise ValueError(f"--resume {filename}: made with other simulator/learner code "
                             f"(commit {str(old.get('commit', '?'))[:12]}): {len(changed)} "
                             f"file(s) differ: {what}; its runs are not comparable with this "
                             f"code's: check that code out or start a new --json file{hint}")
    else:
        changed = []
    ours = json.loads(json.dumps(protocol))
    theirs = old.get("protocol")
    if theirs != ours:
        keys = sorted(k for k in set(ours) | set(theirs or {})
                      if (theirs or {}).get(k) != ours.get(k))
        raise ValueError(f"--resume {filename}: made with another bench protocol: "
                         + ", ".join(f"{k} {(theirs or {}).get(k)!r} (now {ours.get(k)!r})"
                                     for k in keys))
    return changed


def replay_jobs(starts: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One stored initial path per task (an own one where there is one) to re-evaluate after
    an accepted code change: the START_FIELDS of each."""
    chosen: dict[str, Mapping[str, Any]] = {}
    for s in sorted(starts, key=lambda s: (INITIALS.index(s["initial"]), s["seed"])):
        chosen.setdefault(s["task"], s)
    return [{k: s[k] for k in START_FIELDS} for _, s in sorted(chosen.items())]


def replay_mismatch(stored: Sequence[Mapping[str, Any]],
                    again: Sequence[Mapping[str, Any]]) -> str:
    """"" when every re-evaluated initial path has the stored path, tries and scores exactly,
    else what differs first."""
    by_key = {start_key(s): s for s in stored}
    for new in again:
        old = by_key[start_key(new)]
        for field in ("path", "tries", "scores"):
            if old[field] != new[field]:
                return (f"{new['task']} {new['initial']} seed {new['seed']}: {field} "
                        f"{str(old[field])[:120]} stored, {str(new[field])[:120]} now")
    return ""


def learner_changed(changed: Sequence[str]) -> bool:
    """Whether any of the `changed` files is a learner's code."""
    return any(k.startswith("src/harness_learning/learning/learners/") for k in changed)


def learner_replay_jobs(runs: Sequence[Mapping[str, Any]], starts: Sequence[Mapping[str, Any]],
                        trials: int = LEARNER_REPLAY_TRIALS) -> list[dict[str, Any]]:
    """For each learner kind in `runs`, its first stored run (in file order) as a learn() job
    that stops after `trials` trials: what a learner's changed code must ask again."""
    by_start = {start_key(s): s for s in starts}
    chosen: dict[str, dict[str, Any]] = {}
    for run in runs:
        start = by_start.get(start_key(run))
        if run["learner"] in chosen or start is None or len(run["told"]) < trials:
            continue
        chosen[run["learner"]] = {**{k: run[k] for k in (*KEY_FIELDS, "config")},
                                  "code": run.get("code"), "path": start["path"],
                                  "initial_scores": start["scores"], "stop_after": trials}
    return list(chosen.values())


def drop_learner_runs(runs: Sequence[dict[str, Any]], learners: Sequence[str]
                      ) -> tuple[list[dict[str, Any]], dict[str, int]]:
    """(the runs of every other learner, {learner: how many of its runs were dropped}): what
    --replace keeps of a file whose `learners`' code changed on purpose (their runs are
    run again with the new code; the others are checked by the replay as usual)."""
    kept = [r for r in runs if r["learner"] not in learners]
    dropped = {name: sum(r["learner"] == name for r in runs) for name in learners}
    return kept, dropped


def learner_replay_mismatch(runs: Sequence[Mapping[str, Any]],
                            again: Sequence[Mapping[str, Any]]) -> str:
    """"" when every replayed run told the stored runs' first trials exactly (score, success,
    message), else the first difference."""
    by_key = {run_key(r): r for r in runs}
    for new in again:
        told = by_key[run_key(new)]["told"][: len(new["told"])]
        for k, (was, now) in enumerate(zip(told, new["told"], strict=True)):
            if list(was) != list(now):
                return (f"{new['task']} {new['initial']} seed {new['seed']} {new['learner']}: "
                        f"trial {k} told {was} stored, {now} now")
    return ""


# --- summary ------------------------------------------------------------------------------

def _median(values: list[float | None]) -> float | None:
    """Median with None (a failed evaluation) as the worst value; None if the median is."""
    v = sorted(-math.inf if x is None else x for x in values)
    if not v:
        return None
    m = v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])
    return None if math.isinf(m) else float(m)


def labels(runs: Sequence[Mapping[str, Any]]) -> list[str]:
    """Each run's learner as the table names it: the learner's name, with "#k" after it when
    the runs hold k > 1 variants (other settings or budget) of that learner."""
    def variant(r: Mapping[str, Any]) -> tuple[str, int]:
        return json.dumps(r["settings"], sort_keys=True), int(r["budget"])

    variants: dict[str, list[tuple[str, int]]] = {}
    for r in runs:
        v = variants.setdefault(r["learner"], [])
        if variant(r) not in v:
            v.append(variant(r))
    out = []
    for r in runs:
        v = variants[r["learner"]]
        out.append(r["learner"] if len(v) == 1 else f"{r['learner']}#{v.index(variant(r)) + 1}")
    return out


def summarise(runs: list[dict[str, Any]],
              checkpoints: Sequence[int] = CHECKPOINTS) -> list[dict[str, Any]]:
    """One row per (task, initial, learner variant): medians over its seeds (``seeds``: how
    many, ``seed_list``: which), the reductions at `checkpoints` [trials]."""
    rows = []
    names = labels(runs)
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r, name in zip(runs, names, strict=True):
        groups.setdefault((r["task"], r["initial"], name), []).append(r)
    for (task, initial, learner), group in sorted(groups.items()):
        row: dict[str, Any] = {"task": task, "initial": initial, "learner": learner,
                               "seeds": len(group),
                               "seed_list": sorted(int(r["seed"]) for r in group),
                               "budget": int(group[0]["budget"]),
                               "settings": group[0]["settings"]}
        for c in checkpoints:
            values = [r["checkpoints"][str(c)]["reduction"] for r in group
                      if str(c) in r["checkpoints"]]
            row[f"reduction_{c}"] = _median(values) if values else "n/a"
            row[f"failed_evaluations_{c}"] = sum(v is None for v in values)
        row["failed_share"] = float(np.median([r["failed_share"] for r in group]))
        row["wall_per_trial"] = float(np.median([r["wall_per_trial"] for r in group]))
        row["learner_per_trial"] = float(np.median([r["learner_per_trial"] for r in group]))
        counted = [r["simulation_faults"] for r in group if "simulation_faults" in r]
        row["simulation_faults"] = sum(counted) if len(counted) == len(group) else None
        rows.append(row)
    return rows


def print_table(rows: list[dict[str, Any]], checkpoints: Sequence[int] = CHECKPOINTS) -> None:
    """The summary rows as an aligned table: a header, a rule, a line per row."""
    def cell(v: Any) -> str:
        return v if isinstance(v, str) else "fail" if v is None else f"{100 * v:6.1f} %"
    head = (f"{'task':6} {'initial':9} {'learner':8} {'seeds':>5} "
            + " ".join(f"{'red@' + str(c):>9}" for c in checkpoints)
            + f" {'failed':>7} {'s/trial':>8} {'learner s':>9} {'faults':>6}")
    print(head)
    print("-" * len(head))
    ga_failed = ga_failed_shares(rows)
    for r in rows:
        worse = failed_more_than_ga(r, ga_failed)
        print(f"{r['task']:6} {r['initial']:9} {r['learner']:8} {r['seeds']:5d} "
              + " ".join(f"{cell(r[f'reduction_{c}']):>9}" for c in checkpoints)
              + f" {100 * r['failed_share']:6.1f}% {r['wall_per_trial']:8.2f} "
              f"{r['learner_per_trial']:9.3f} {faults_cell(r.get('simulation_faults')):>6}"
              + ("  > ga's failed" if worse else ""))
    variants = {r["learner"]: r for r in rows if "#" in r["learner"]}
    for name, r in sorted(variants.items()):
        print(f"{name}: budget {r['budget']}, settings "
              f"{json.dumps(r['settings'], sort_keys=True)}")
    print("seeds: how many seeds each row's medians are over; fail: the median is a failed "
          "re-run of the best path; failed: the median share of failed trials (> ga's failed: "
          "more than the GA's median on that task and initial path); faults: runs a simulation "
          "fault ended (trials and checkpoint re-runs, summed over the row's runs; ?: a run "
          "stored before they were counted), also in the failed share")


def faults_cell(faults: int | None) -> str:
    """A row's simulation faults as the table shows them (None: not counted)."""
    return "?" if faults is None else str(faults)


def ga_failed_shares(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], float]:
    """{(task, initial): the GA's median failed-trial share} of the rows (its first variant,
    "ga" or "ga#1", when there are several)."""
    out: dict[tuple[str, str], float] = {}
    for r in rows:
        if r["learner"] in ("ga", "ga#1"):
            out[(r["task"], r["initial"])] = float(r["failed_share"])
    return out


def failed_more_than_ga(row: Mapping[str, Any],
                        ga_failed: Mapping[tuple[str, str], float]) -> bool:
    """Whether the row's learner (not the GA) failed a larger median share of its trials
    than the GA on the same task and initial path."""
    ga = ga_failed.get((row["task"], row["initial"]))
    return (ga is not None and not str(row["learner"]).startswith("ga")
            and float(row["failed_share"]) > ga)


PLOT_TOP = 3.0  # [|S| / initial |S|] top of the curves' axis: a first generation far worse
# than the initial path would otherwise squash the rest of the panel


def plot(runs: list[dict[str, Any]], filename: str) -> None:
    """Best-so-far curves (median and quartiles over seeds) in a grid: a row per kind of initial
    path, a column per task (in the order run), one colour per learner in every panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = labels(runs)
    learners = sorted(set(names))
    colours = {name: f"C{i}" for i, name in enumerate(learners)}
    tasks = list(dict.fromkeys(r["task"] for r in runs))
    initials = [i for i in INITIALS if any(r["initial"] == i for r in runs)]
    fig, axes = plt.subplots(len(initials), len(tasks), figsize=(4 * len(tasks),
                             3.3 * len(initials)), squeeze=False)
    for ax, (initial, task) in zip(axes.flat, itertools.product(initials, tasks), strict=True):
        top = 0.0
        for learner in learners:
            curves = [r["curve"] for r, name in zip(runs, names, strict=True)
                      if (r["task"], r["initial"], name) == (task, initial, learner)]
            if not curves:
                continue
            n = min(len(c) for c in curves)
            c = np.array([c[:n] for c in curves])
            q1, med, q3 = np.percentile(c, [25, 50, 75], axis=0)
            x = np.arange(1, n + 1)
            ax.plot(x, med, color=colours[learner], label=f"{learner} ({len(curves)} seeds)")
            ax.fill_between(x, q1, q3, color=colours[learner], alpha=0.2)
            top = max(top, float(q3.max()))
        ax.set_yscale("log")
        if top > PLOT_TOP:
            ax.set_ylim(top=PLOT_TOP)
        ax.set_xlabel("trials")
        ax.set_ylabel("reported best |S| / initial |S|")
        ax.set_title(f"{task}, {initial} initial path")
        ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(filename, dpi=100)


# --- main ---------------------------------------------------------------------------------

def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], cwd=PACKAGE_ROOT, capture_output=True, text=True,
                              check=False).stdout.strip()
    except OSError:
        return ""


def _earlier(filename: str, resume: bool, code: Mapping[str, Any],
             accept_change: bool = False) -> tuple[dict[str, Any], list[str]]:
    """The meta and runs of the --json file to continue ({} for a new one) and the files whose
    code changed since (check_resumable); an existing file with runs is only continued with
    --resume, and only when made with the same code (or an accepted change)."""
    f = FsPath(filename)
    if not f.exists():
        if resume:
            print(f"--resume: {filename} does not exist yet; starting it")
        return {}, []
    try:
        old = json.loads(f.read_text())
    except (OSError, ValueError) as e:
        raise SystemExit(f"--json {filename}: not a learner_bench JSON file ({e})") from e
    if not isinstance(old, dict) or not isinstance(old.get("runs"), list):
        raise SystemExit(f"--json {filename}: not a learner_bench JSON file (no 'runs' list)")
    if not resume:
        if old["runs"] or old.get("initial_paths"):
            raise SystemExit(f"--json {filename} holds {len(old['runs'])} runs: pass --resume "
                             f"to continue it, or name another file")
        return {}, []
    try:
        changed = check_resumable(old, code, PROTOCOL, filename, accept_change)
    except ValueError as e:
        raise SystemExit(str(e)) from e
    return old, changed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", nargs="+", default=["spc1", "tpc1"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--budget", type=int, default=64)
    ap.add_argument("--learners", nargs="+", default=list(LEARNERS), choices=list(LEARNERS))
    ap.add_argument("--initial", nargs="+", default=list(INITIALS), choices=list(INITIALS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--summarise", metavar="JSON",
                    help="only print the table and plot the curves of an earlier (partial) run")
    ap.add_argument("--set", nargs="*", default=[], metavar="LEARNER.KEY=VALUE",
                    help="change a learner's setting, e.g. bo.budget=32")
    ap.add_argument("--json", default=None,
                    help="the results file (default learner_bench.json; with --quick: in a "
                    "temporary directory)")
    ap.add_argument("--plot", default=None,
                    help="the curves (default learner_bench.png; with --quick: in a temporary "
                    "directory)")
    ap.add_argument("--quick", action="store_true",
                    help="the same protocol on a small sample: " + ", ".join(
                        f"--{k} {' '.join(map(str, v)) if isinstance(v, list) else v}"
                        for k, v in QUICK.items()) + "; nothing written outside a removed "
                    "temporary directory")
    ap.add_argument("--resume", action="store_true",
                    help="continue the --json file (made with the same code): keep its runs and "
                         "initial paths, run only the missing ones")
    ap.add_argument("--accept-code-change", action="store_true",
                    help="with --resume: continue a file made with other code when one "
                         "stored initial path per task re-runs with the same path and scores "
                         "and, if a learner's code changed, the first trials of one stored run "
                         "per learner re-run to the stored ones; recorded in the file's "
                         "sessions")
    ap.add_argument("--replace", nargs="+", default=[], choices=list(LEARNERS),
                    metavar="LEARNER",
                    help="with --resume: drop these learners' stored runs (their code changed "
                         "on purpose) and run them again; the other learners' runs are kept")
    args = ap.parse_args()
    if args.replace and not args.resume:
        raise SystemExit("--replace needs --resume: it changes an existing --json file")
    if args.summarise:
        stored = json.loads(FsPath(args.summarise).read_text())
        runs = stored["runs"]
        print_table(summarise(runs, _checkpoints(stored)), _checkpoints(stored))
        plot(runs, args.plot or "learner_bench.png")
        print(f"{len(runs)} runs of {args.summarise}; wrote {args.plot or 'learner_bench.png'}")
        return
    if not args.quick:
        run_protocol(args, args.json or "learner_bench.json", args.plot or "learner_bench.png",
                     CHECKPOINTS)
        return
    if args.resume:
        raise SystemExit("--quick starts a new file in a temporary directory: no --resume")
    for key, value in QUICK.items():
        if key != "checkpoints" and getattr(args, key) == ap.get_default(key):
            setattr(args, key, value)
    with tempfile.TemporaryDirectory(prefix="learner_bench_quick_") as tmp:
        run_protocol(args, args.json or f"{tmp}/learner_bench.json",
                     args.plot or f"{tmp}/learner_bench.png", QUICK["checkpoints"])


def _checkpoints(stored: Mapping[str, Any]) -> list[int]:
    """The checkpoints [trials] a stored file's protocol names (CHECKPOINTS if none)."""
    return list(stored.get("protocol", {}).get("checkpoints", CHECKPOINTS))


def run_protocol(args: argparse.Namespace, json_file: str, plot_file: str,
                 checkpoints: Sequence[int]) -> None:
    """The protocol's runs (module docstring) of the parsed arguments, stored in `json_file`
    (continued with --resume), the curves plotted to `plot_file`, the best paths re-run at
    `checkpoints` [trials]."""
    args.json, args.plot = json_file, plot_file
    protocol = {**PROTOCOL, "checkpoints": list(checkpoints)}
    base = load_learner_config(PACKAGE_ROOT / "config" / "learner.yaml").to_dict()
    for item in args.set:
        name, _, value = item.partition("=")
        learner, _, key = name.partition(".")
        if learner not in LEARNERS or key not in base or not value:
            raise SystemExit(f"--set {item[:200]!r}: expected LEARNER.KEY=VALUE with LEARNER in "
                             f"{', '.join(LEARNERS)} and KEY a learner.yaml key")
        LEARNERS[learner][key] = type(base[key])(value)
    code = code_fingerprint()
    old, changed = _earlier(args.json, args.resume, code, args.accept_code_change)
    runs, dropped = drop_learner_runs(list(old.get("runs", [])), args.replace)
    starts: list[dict[str, Any]] = list(old.get("initial_paths", []))
    session = {"args": vars(args), "commit": _git("rev-parse", "HEAD"),
               "sim_dirty": _git("status", "--porcelain", "--", "src/harness_learning/sim",
                                 "config/board.yaml"),
               "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                           "load_start": os.getloadavg()},
               "started": time.time(), "runs_before": len(runs), "code": code["hash"],
               "replaced": dropped}
    meta = {**{k: v for k, v in old.items() if k not in ("summary", "runs")},
            "code": code, "protocol": protocol, "score_kind": base["score_kind"],
            "learners": LEARNERS, "sessions": [*old.get("sessions", []), session]}
    meta.setdefault("commit", session["commit"])  # of the first session
    meta.setdefault("started", session["started"])
    meta["initial_paths"] = starts
    jobs = pending(make_jobs(args.tasks, args.initial, args.seeds, args.learners, base,
                             args.budget), runs)
    cached = {start_key(s) for s in starts}
    wanted: list[dict[str, Any]] = []
    for j in jobs:
        key = {k: j[k] for k in START_FIELDS}
        if start_key(key) not in cached and key not in wanted:
            wanted.append(key)
    print(f"{len(runs)} runs in {args.json} already"
          + "".join(f" ({n} {name} runs dropped: --replace)" for name, n in dropped.items())
          + f", {len(jobs)} to run; {len(cached)} initial paths cached, {len(wanted)} to "
          f"evaluate", flush=True)
    t0 = time.perf_counter()
    # harness_learning.sim.offline's pool (spawned workers given the devel space's package, each
    # building its own world; a worker that dies costs its job only, run again in a new one)
    with WorkerPool(max(1, min(args.workers, len(jobs)))) as pool:
        if changed:
            again = pool.map(initial_path, replay_jobs(starts))
            why = replay_mismatch(starts, again)
            if why:
                raise SystemExit(f"--accept-code-change: the changed code ({', '.join(changed)}) "
                                 f"changes the trials: {why}; start a new --json file")
            replayed = []
            if learner_changed(changed):
                learned = pool.map(learn, learner_replay_jobs(runs, starts))
                why = learner_replay_mismatch(runs, learned)
                if why:
                    raise SystemExit(f"--accept-code-change: the changed learner code changes "
                                     f"the runs: {why}; start a new --json file")
                replayed = [run_key(r) for r in learned]
                print(f"learner code change accepted: {len(learned)} learners' first "
                      f"{LEARNER_REPLAY_TRIALS} trials re-ran as stored", flush=True)
            session["accepted_change"] = {"files": changed, "from": old["code"]["hash"],
                                          "replayed": [start_key(s) for s in again],
                                          "learners_replayed": replayed}
            print(f"code change accepted: {', '.join(changed)}; {len(again)} initial paths "
                  f"re-ran with the stored scores", flush=True)
        for start in pool.imap_unordered(initial_path, wanted):
            starts.append(start)
            _write(args.json, meta, runs)
        by_key = {start_key(s): s for s in starts}
        learn_jobs = []
        for j in jobs:
            start = by_key[start_key(j)]
            if start["path"] is None or not all(x > scoring.FAILURE_SCORE
                                                for x in start["scores"]):
                continue
            learn_jobs.append({**j, "path": start["path"], "initial_scores": start["scores"],
                               "code": code["hash"], "checkpoints": list(checkpoints)})
        unusable = sorted({start_key(j) for j in jobs} - {start_key(j) for j in learn_jobs})
        for key in unusable:
            s = by_key[key]
            why = (f"no perturbed path inserted in {s['tries']} tries" if s["path"] is None
                   else f"the initial path failed a run: scores {s['scores']}")
            print(f"skipped {key[0]} {key[1]} seed {key[2]}: {why}", flush=True)
        for run in pool.imap_unordered(learn, learn_jobs):
            runs.append(run)
            print(f"[{time.perf_counter() - t0:7.0f} s] {run['task']} {run['initial']} "
                  f"seed {run['seed']} {run['learner']}: "
                  + ", ".join(f"{c}: {v['reduction']}" for c, v in run["checkpoints"].items())
                  + f", failed {run['failed_share']:.2f}, simulation faults "
                  f"{run['simulation_faults']}", flush=True)
            _write(args.json, meta, runs)
    session["wall_seconds"] = time.perf_counter() - t0
    counted = [s.get("simulation_faults") for s in starts]
    print("simulation faults of the initial paths' runs: "
          + (f"{sum(counted)}" if None not in counted else
             f"{sum(c for c in counted if c is not None)} in "
             f"{sum(c is not None for c in counted)} of {len(starts)} (the others stored "
             "before they were counted)"), flush=True)
    session["machine"]["load_end"] = os.getloadavg()
    session["runs_added"] = len(runs) - session["runs_before"]
    rows = _write(args.json, meta, runs)
    print_table(rows, checkpoints)
    if runs:
        plot(runs, args.plot)
    print(f"wrote {args.json} ({len(runs)} runs, {session['runs_added']} new) and {args.plot} "
          f"in {session['wall_seconds']:.0f} s")


def _write(filename: str, meta: dict[str, Any], runs: list[dict[str, Any]]) -> list[Any]:
    rows = summarise(runs, meta["protocol"]["checkpoints"])
    tmp = FsPath(f"{filename}.tmp")
    tmp.write_text(json.dumps({**meta, "summary": rows, "runs": runs}, indent=1))
    tmp.replace(filename)
    return rows


if __name__ == "__main__":
    main()
