"""Uniform random search in the mutation boxes: the lower anchor of the learner benchmark.

Each generation is ``population`` paths whose free waypoints (box.py) are drawn uniformly in
their boxes, independently of everything told before. The reported best is the successful
path of best score (one run each: random search never re-runs). All randomness comes from
one numpy Generator seeded by the config and saved in the state.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from harness_learning.learning import scoring
from harness_learning.learning.learners.base import (
    BestRunLearner,
    TrialResult,
    rng_from_state,
    rng_state,
)
from harness_learning.learning.learners.box import BoxSpace
from harness_learning.learning.learners.config import LearnerConfig
from harness_learning.tasks.path import Path


class RandomSearchLearner(BestRunLearner):
    """``RandomSearchLearner(initial_path, config)``; population = config.population."""

    kind = "random"

    def __init__(self, initial_path: Path, config: LearnerConfig | None = None,
                 *, _restore: Mapping[str, Any] | None = None) -> None:
        self.config = config or LearnerConfig(kind="random")
        self.initial_path = initial_path
        self.space = BoxSpace(initial_path)
        self.rng = np.random.default_rng(self.config.seed)
        self._generation = 0
        self._trials = 0
        self._best: tuple[Path, float, int] | None = None
        self.best_history: list[float] = []
        if _restore is None:
            self._new_generation()
        else:
            self._load(_restore)

    def _new_generation(self) -> None:
        z = self.rng.uniform(-1.0, 1.0, (self.config.population, self.space.dim))
        self._candidates = [self.space.path(x) for x in z]
        self._told = [False] * len(self._candidates)

    def ask(self) -> list[Path]:
        return [p for p, t in zip(self._candidates, self._told, strict=True) if not t]

    def tell(self, results: Sequence[TrialResult]) -> None:
        for result in results:
            j = self._open_candidate(self._candidates, [True if t else None for t in self._told],
                                     result)
            self._told[j] = True
            self._trials += 1
            self._note_best(result, float(result.score))
            if all(self._told):
                self.best_history.append(self._best[1] if self._best else scoring.FAILURE_SCORE)
                self._generation += 1
                self._new_generation()

    def state(self) -> dict[str, Any]:
        return {
            "kind": self.kind, "config": self.config.to_dict(),
            "initial_path": self.initial_path.to_dict(), "rng": rng_state(self.rng),
            "generation": self._generation, "trials": self._trials,
            "best": self._best_state(),
            "best_history": list(self.best_history),
            "candidates": [p.to_dict() for p in self._candidates], "told": list(self._told),
        }

    def _load(self, s: Mapping[str, Any]) -> None:
        self.rng = rng_from_state(s["rng"])
        self._generation = int(s["generation"])
        self._trials = int(s["trials"])
        self._best = self._best_from_state(s["best"])
        self.best_history = [float(v) for v in s["best_history"]]
        self._candidates = [Path.from_dict(d) for d in s["candidates"]]
        self._told = [bool(t) for t in s["told"]]
