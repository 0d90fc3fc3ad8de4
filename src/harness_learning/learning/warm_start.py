"""Warm start: a new run starts from what an earlier run (the simulation's) found.

``load_warm_start(source_dir, task, factor)`` reads the source run directory (the format of
harness_learning.learning.memory: task.yaml, checkpoint.json, trials.jsonl): its learner is restored
exactly as a resume would, and its best path (the learner's result) becomes the new run's
initial path. The source's best distinct paths (``paths``: the best path first, then every
other path whose runs all succeeded, by mean score over its runs in trials.jsonl) start a GA
target's first generation: its ``elite`` (learner.yaml) best are re-executed on the new board
and bred from, instead of the best path alone (the GA's elites, with new scores). Where the
source learner has an adaptive search step — CMA-ES's σ, the trust region's half-side of the
BO learner — its final value, converted to metres (box units × the mean box half-side) and
multiplied by ``factor``, becomes the new learner's: ``step`` (the CMA-ES's initial σ, the
GA's mutation size) or, for a BO target, ``trust_region`` (the share of a box, at most 1);
the GA and random search have none and keep the config's. The search boxes stay the task's
(a path's waypoints carry their box centres). The learned model itself (CMA-ES's covariance,
the GP's observations, any scores) is not carried over: the new board's scores are new.

A source run of another task, or of a path of another shape (number of points, which points
are mutable, their boxes, the frame), is refused with what differs.
"""

from __future__ import annotations

import base64
import json
import pickle
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from harness_learning.learning.learners import GeneticLearner, from_state, make_learner
from harness_learning.learning.learners.base import Learner
from harness_learning.learning.learners.box import BoxSpace
from harness_learning.learning.learners.config import LearnerConfig
from harness_learning.learning.memory import RunMemory
from harness_learning.tasks.path import Path, Task


@dataclass(frozen=True)
class WarmStart:
    """source: the run directory read; path: its best path (the new initial path);
    mean_score: that path's mean score there; source_kind: the source learner's kind;
    source_step [m]: its final adaptive step (None: it has none); factor: the scale applied;
    trials: how many trials the source run made; paths: its best distinct successful paths,
    `path` first (see the module docstring)."""

    source: str
    path: Path
    mean_score: float
    source_kind: str
    source_step: float | None
    factor: float
    trials: int
    paths: tuple[Path, ...] = ()

    @property
    def step(self) -> float | None:
        """[m] the new learner's step (source_step × factor), None: the config's."""
        return None if self.source_step is None else self.source_step * self.factor

    def config(self, config: LearnerConfig, path: Path | None = None) -> LearnerConfig:
        """`config` with the warm step (when there is one): ``step`` [m], or for the BO and
        the profile learner ``trust_region`` (step / mean box half-side of `path`, default
        the warm path, at most 1)."""
        if self.step is None:
            return config
        if config.kind in ("bo", "profile"):
            mean_bound = float(BoxSpace(path or self.path).bounds.mean())
            return replace(config, trust_region=min(1.0, self.step / mean_bound))
        return replace(config, step=self.step)

    def describe(self) -> str:
        step = ("the config's step" if self.step is None else
                f"step {self.step * 1e3:.2f} mm ({self.source_kind}'s final "
                f"{self.source_step * 1e3:.2f} mm × {self.factor:g})")
        return (f"warm start from {self.source} ({self.trials} trials, {self.source_kind}): "
                f"its best path (mean score {self.mean_score:.1f}), {step}; "
                f"{len(self.paths)} successful paths ranked for a GA's first generation")


def path_shape_differences(source: Path, target: Path) -> list[str]:
    """What differs between two paths' shapes (empty: the same shape)."""
    if len(source) != len(target):
        return [f"{len(source)} points instead of {len(target)}"]
    found = []
    if source.frame != target.frame:
        found.append(f"frame {source.frame!r} instead of {target.frame!r}")
    for i, (a, b) in enumerate(zip(source.waypoints, target.waypoints, strict=True)):
        if a.mutable != b.mutable:
            found.append(f"point {i} {'mutable' if a.mutable else 'fixed'} instead of "
                         f"{'mutable' if b.mutable else 'fixed'}")
        elif a.mutable and not np.isclose(a.bound, b.bound, rtol=0.0, atol=1e-9):
            found.append(f"point {i} bound {a.bound:g} m instead of {b.bound:g} m")
        elif a.mutable and not np.allclose(a.centre, b.centre, rtol=0.0, atol=1e-6):
            found.append(f"point {i} box centre {np.round(a.centre, 4).tolist()} m instead of "
                         f"{np.round(b.centre, 4).tolist()} m")
    return found


def adaptive_step(state: Mapping[str, Any], initial_path: Path) -> float | None:
    """[m] the learner state's final adaptive step (CMA-ES σ, BO trust-region half-side, the
    profile learner's mean half-side over its waypoints), None for a learner without one."""
    mean_bound = float(BoxSpace(initial_path).bounds.mean())
    kind = state.get("kind")
    if kind == "cmaes":
        # The learner's own checkpoint (its pickled pycma strategy), written by state().
        es = pickle.loads(base64.b64decode(state["es"]))
        return float(es.sigma) * mean_bound
    if kind == "bo":
        return float(state["length"]) * mean_bound
    if kind == "profile":
        return float(np.mean(state["lengths"])) * mean_bound
    return None


def load_warm_start(source_dir: str | FsPath, task: Task, factor: float = 1.0) -> WarmStart:
    """The warm start from run directory `source_dir` for learning `task` (see the module
    docstring); ValueError naming what is missing or differs."""
    if not (isinstance(factor, int | float) and np.isfinite(factor) and factor > 0.0):
        raise ValueError(f"warm start factor must be a number > 0, got {factor!r}")
    memory = RunMemory(source_dir)
    if not memory.task_file.exists() or not memory.has_progress():
        raise ValueError(f"warm start: {source_dir} is not a run directory with trials "
                         "(task.yaml, checkpoint.json, trials.jsonl)")
    source_task = memory.task()
    if source_task.name != task.name:
        raise ValueError(f"warm start: {source_dir} learned task {source_task.name!r}, not "
                         f"{task.name!r}")
    differences = path_shape_differences(source_task.initial_path, task.initial_path)
    if differences:
        raise ValueError(f"warm start: the path of {source_dir} has another shape than task "
                         f"{task.name!r}'s: {'; '.join(differences)[:200]}")
    learner = memory.resume(lambda: _no_checkpoint(source_dir), from_state)
    best = learner.result
    if best is None:
        raise ValueError(f"warm start: {source_dir} has no successful path yet")
    return WarmStart(str(source_dir), best.path, best.mean_score, learner.kind,
                     adaptive_step(learner.state(), source_task.initial_path), float(factor),
                     learner.trials, ranked_paths(memory, best.path))


def ranked_paths(memory: RunMemory, best: Path) -> tuple[Path, ...]:
    """`best`, then the other distinct paths of the run in `memory` whose runs all succeeded,
    by mean score over their runs (best first; a tie keeps the order first run)."""
    runs: dict[str, tuple[Path, list[float], bool]] = {}
    for trial in memory.read_trials():
        key = json.dumps(trial.result.path.to_dict(), sort_keys=True)
        path, scores, all_ok = runs.get(key, (trial.result.path, [], True))
        runs[key] = (path, [*scores, trial.result.score], all_ok and trial.result.ok)
    ranked = sorted(((path, float(np.mean(scores))) for path, scores, all_ok in runs.values()
                     if all_ok), key=lambda item: -item[1])  # stable: ties in run order
    return (best, *(path for path, _ in ranked if path != best))


def _no_checkpoint(source_dir: str | FsPath) -> Learner:
    raise ValueError(f"warm start: {source_dir} has trials but no checkpoint.json")


def start_warm_learner(memory: RunMemory, task: Task, config: LearnerConfig,
                       warm: WarmStart, budget: int = 0) -> Learner:
    """A new run in `memory` (which must hold no progress) whose learner starts from `warm`:
    its initial path and step, for the GA also its first generation from ``warm.paths``, for
    CMA-ES the warm path as its first candidate;
    `budget` > 0 replaces the config's."""
    memory.start(task)
    config = warm.config(config)
    config = replace(config, budget=budget) if budget else config
    if config.kind == GeneticLearner.kind:
        return GeneticLearner(warm.path, config, start_paths=warm.paths or (warm.path,))
    if config.kind == "cmaes":
        from harness_learning.learning.learners.cmaes import (
            CmaesLearner,  # pycma: only when asked for
        )

        return CmaesLearner(warm.path, config, run_initial_first=True)
    return make_learner(warm.path, config)
