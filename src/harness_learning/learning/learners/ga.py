"""The thesis' genetic learner (Algorithm 3, 5.1.3–5.1.4) behind the ask/tell interface.

One generation is ``population`` paths: the ``elite`` best paths so far (re-executed; a path's
score is the mean over all its runs) followed by children. A child is a copy of a parent
(the elites in turn) with one mutable waypoint moved: the waypoint is chosen with the
probabilities P_i of the parent's force penalties (DESIGN §9), and moved by a step drawn
uniformly in [−step, step] [m] on each axis, clipped to the waypoint's box. A path with a
failed run (motion failed, or no insertion) is never an elite nor a parent. The first
generation is the initial path and children of it drawn with uniform P (no forces yet); a
warm start (learning.warm_start) gives ``start_paths`` instead: the first generation
re-executes them (at most ``elite``, its scores are new) and breeds from them in turn, as
from elites without forces yet. While no path has succeeded the start paths are the parents.
All randomness comes from one numpy Generator seeded from the config, saved in the state.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from harness_learning.learning import scoring
from harness_learning.learning.learners.base import (
    GenerationalLearner,
    LearnerResult,
    TrialResult,
    rng_from_state,
    rng_state,
)
from harness_learning.learning.learners.config import LearnerConfig
from harness_learning.tasks.path import Path

#: Draws of a mutation step before giving up on moving a waypoint pinned at its box corner.
_MAX_REDRAWS = 20


@dataclass
class Record:
    """Runs of one path: scores of every run, whether all succeeded, the running mean of
    the per-sample penalties of its successful runs and the latest waypoint sample indices."""

    path: Path
    scores: list[float] = field(default_factory=list)
    all_ok: bool = True
    penalties: np.ndarray = field(default_factory=lambda: np.zeros(0))
    waypoint_samples: np.ndarray | None = None

    @property
    def mean_score(self) -> float:
        return float(np.mean(self.scores)) if self.scores else scoring.FAILURE_SCORE

    def add(self, r: TrialResult) -> None:
        self.scores.append(float(r.score))
        self.all_ok = self.all_ok and r.ok
        if r.ok and r.penalties.size:
            n_ok = sum(1 for s in self.scores if s > scoring.FAILURE_SCORE)
            if self.penalties.size != r.penalties.size:
                self.penalties = r.penalties.copy()
            else:
                self.penalties = self.penalties + (r.penalties - self.penalties) / n_ok
            if r.waypoint_samples is not None:
                self.waypoint_samples = r.waypoint_samples.copy()

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path.to_dict(), "scores": list(self.scores), "all_ok": self.all_ok,
                "penalties": self.penalties.tolist(),
                "waypoint_samples": (None if self.waypoint_samples is None
                                     else self.waypoint_samples.tolist())}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Record:
        ws = d["waypoint_samples"]
        return cls(Path.from_dict(d["path"]), [float(s) for s in d["scores"]],
                   bool(d["all_ok"]), np.asarray(d["penalties"], dtype=float),
                   None if ws is None else np.asarray(ws, dtype=int))


class GeneticLearner(GenerationalLearner):
    """Thesis GA. ``GeneticLearner(initial_path, config)``; see the module docstring."""

    kind = "ga"

    def __init__(self, initial_path: Path, config: LearnerConfig | None = None,
                 *, start_paths: Sequence[Path] = (),
                 _restore: Mapping[str, Any] | None = None) -> None:
        self.config = config or LearnerConfig()
        if not initial_path.mutable_indices:
            raise ValueError(f"path {initial_path.name!r} has no mutable waypoint to learn")
        self.initial_path = initial_path
        # The first generation's parents (a warm start's best paths; else the initial path).
        self._start_paths = list(start_paths)[: self.config.elite] or [initial_path]
        self.rng = np.random.default_rng(self.config.seed)
        self._generation = 0
        self._trials = 0
        self._elites: list[Record] = []
        self._best: Record | None = None
        self._best_generation = -1
        self.best_history: list[float] = []  # best mean score at the end of each generation
        self._candidates: list[Path] = []
        self._results: list[Record | None] = []  # per candidate: its record once told
        if _restore is None:
            self._new_generation()
        else:
            self._load(_restore)

    # --- ask/tell ------------------------------------------------------------------------

    def ask(self) -> list[Path]:
        return [p for p, r in zip(self._candidates, self._results, strict=True) if r is None]

    def tell(self, results: Sequence[TrialResult]) -> None:
        for result in results:
            j = self._open_candidate(self._candidates, self._results, result)
            record = self._record_for(result.path)
            record.add(result)
            self._results[j] = record
            self._trials += 1
            if all(r is not None for r in self._results):
                self._end_generation()

    @property
    def result(self) -> LearnerResult | None:
        if self._best is None:
            return None
        return LearnerResult(self._best.path, self._best.mean_score, len(self._best.scores),
                             self._best_generation, self._trials)

    @property
    def elites(self) -> list[Record]:
        """Parents of the current generation, best first."""
        return list(self._elites)

    # --- generations ---------------------------------------------------------------------

    def _record_for(self, path: Path) -> Record:
        for r in [*self._elites, *(r for r in self._results if r is not None)]:
            if r.path == path:
                return r
        return Record(path)

    def _end_generation(self) -> None:
        pool: list[Record] = []
        for r in self._results:
            if r is not None and all(r is not p for p in pool):
                pool.append(r)
        eligible = sorted((r for r in pool if r.all_ok), key=lambda r: r.mean_score,
                          reverse=True)
        self._elites = eligible[: self.config.elite]
        if self._elites:
            self._best = self._elites[0]
            self._best_generation = self._generation
        self.best_history.append(self._best.mean_score if self._best else scoring.FAILURE_SCORE)
        self._generation += 1
        self._new_generation()

    def _new_generation(self) -> None:
        parents = self._elites or [Record(p) for p in self._start_paths]
        keep = [r.path for r in parents]
        children = [self.make_child(parents[k % len(parents)])
                    for k in range(self.config.population - len(keep))]
        self._candidates = keep + children
        self._results = [None] * len(self._candidates)

    def make_child(self, parent: Record) -> Path:
        """A copy of ``parent.path`` with one mutable waypoint, drawn with P_i of the parent's
        penalties, moved by a uniform step in [−step, step] m per axis inside its box."""
        path = parent.path
        mutable = path.mutable_indices
        p = scoring.mutation_probabilities(path, parent.penalties, parent.waypoint_samples)
        i = int(mutable[self.rng.choice(len(mutable), p=p)])
        wp = path.waypoints[i]
        old = np.asarray(wp.position)
        for _ in range(_MAX_REDRAWS):
            new = np.clip(old + self.rng.uniform(-self.config.step, self.config.step, 3),
                          wp.lower, wp.upper)
            if not np.array_equal(new, old):
                break
        return path.moved(i, new)

    # --- state ---------------------------------------------------------------------------

    def state(self) -> dict[str, Any]:
        index = {id(r): k for k, r in enumerate(self._all_records())}
        return {
            "kind": self.kind,
            "config": self.config.to_dict(),
            "initial_path": self.initial_path.to_dict(),
            "start_paths": [p.to_dict() for p in self._start_paths],
            "rng": rng_state(self.rng),
            "generation": self._generation,
            "trials": self._trials,
            "records": [r.to_dict() for r in self._all_records()],
            "elites": [index[id(r)] for r in self._elites],
            "best": None if self._best is None else index[id(self._best)],
            "best_generation": self._best_generation,
            "best_history": list(self.best_history),
            "candidates": [p.to_dict() for p in self._candidates],
            "results": [None if r is None else index[id(r)] for r in self._results],
        }

    def _all_records(self) -> list[Record]:
        out: list[Record] = []
        for r in [*self._elites, self._best, *self._results]:
            if r is not None and all(r is not o for o in out):
                out.append(r)
        return out

    def _load(self, s: Mapping[str, Any]) -> None:
        records = [Record.from_dict(d) for d in s["records"]]
        if "start_paths" in s:  # older checkpoints: the initial path
            self._start_paths = [Path.from_dict(d) for d in s["start_paths"]]
        self.rng = rng_from_state(s["rng"])
        self._generation = int(s["generation"])
        self._trials = int(s["trials"])
        self._elites = [records[k] for k in s["elites"]]
        self._best = None if s["best"] is None else records[s["best"]]
        self._best_generation = int(s["best_generation"])
        self.best_history = [float(v) for v in s["best_history"]]
        self._candidates = [Path.from_dict(d) for d in s["candidates"]]
        self._results = [None if k is None else records[k] for k in s["results"]]
