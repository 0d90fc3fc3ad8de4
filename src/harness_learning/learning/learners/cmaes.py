"""CMA-ES (pycma) over the mutable waypoints' coordinates, behind the same ask/tell interface.

The search space is the mutable waypoints' positions normalised by their boxes:
z = (p − centre)/bound ∈ [−1, 1] per coordinate (waypoints with a zero bound are left where
they are). The first generation's mean is the initial path's z (the boxes only bound the
search). pycma minimises, so it is told −S; a failed trial is told −FAILURE_SCORE (10⁶).
The initial sigma is ``step`` [m] divided by the mean bound.

The learner never stops with budget left because of pycma: when every candidate of a
generation failed, or pycma's own stop test fires (e.g. ``tolfun`` after equal failure
values), it logs why, records it in ``restarts`` (saved in the state) and restarts pycma
from the best known path (the initial path while nothing succeeded) with half the sigma it
last started with (not below 1/16 of the first). Only the budget and saturation stop it.

pycma draws from numpy's global random state and from ``opts["randn"]``: the latter is given
a RandomState of the learner's own (pickled with the strategy), the former is seeded, saved
in the state and restored around every call into pycma, so a restored learner asks the same
paths.
"""

from __future__ import annotations

import base64
import logging
import pickle
from collections.abc import Mapping, Sequence
from typing import Any

import cma
import numpy as np

from harness_learning.learning import scoring
from harness_learning.learning.learners.base import BestRunLearner, TrialResult
from harness_learning.learning.learners.box import BoxSpace
from harness_learning.learning.learners.config import LearnerConfig
from harness_learning.tasks.path import Path

LOG = logging.getLogger(__name__)
#: Factor on sigma at each restart, and the smallest sigma as a fraction of the first.
RESTART_SIGMA_FACTOR = 0.5
MIN_SIGMA_FRACTION = 1.0 / 16.0


class CmaesLearner(BestRunLearner):
    """``CmaesLearner(initial_path, config)``; population = config.population."""

    kind = "cmaes"

    def __init__(self, initial_path: Path, config: LearnerConfig | None = None,
                 *, run_initial_first: bool = False,
                 _restore: Mapping[str, Any] | None = None) -> None:
        """run_initial_first: the first generation's first candidate is the initial path itself
        (pycma's inject), the rest drawn around it (a warm start: the source run's best path is
        run again on the new board, as the GA's warm first generation does)."""
        self.config = config or LearnerConfig(kind="cmaes")
        self.initial_path = initial_path
        self.space = BoxSpace(initial_path)
        self._sigma0 = self.config.step / float(self.space.bounds.mean())
        if _restore is not None:
            self._load(_restore)
            return
        self._trials = 0
        self._generation = 0
        self._best: tuple[Path, float, int] | None = None
        self.best_history: list[float] = []
        self.restarts: list[dict[str, Any]] = []
        self._sigma = self._sigma0
        np_state = np.random.get_state()
        np.random.seed(self.config.seed)
        try:
            self._random_state = _np_state_to_json(np.random.get_state())
        finally:
            np.random.set_state(np_state)
        self._es = self._strategy(self.space.z(initial_path), self._sigma)
        if run_initial_first:
            self._es.inject([self.space.z(initial_path)], force=True)
        self._new_generation()

    def _strategy(self, x0: np.ndarray, sigma: float) -> cma.CMAEvolutionStrategy:
        """A pycma strategy at mean x0 (z) with sigma (z units); seeded by config and restarts."""
        seed = self.config.seed + 1 + 1000 * len(self.restarts)
        return self._with_own_random(lambda: cma.CMAEvolutionStrategy(
            np.asarray(x0, dtype=float), sigma,
            {"bounds": [-1.0, 1.0], "popsize": self.config.population, "seed": seed,
             "verbose": -9, "randn": np.random.RandomState(seed - 1).randn, "verb_log": 0,
             "verb_disp": 0}))

    def _restart(self, reason: str) -> None:
        """Log ``reason`` and restart pycma around the best known path with a smaller sigma."""
        self._sigma = max(self._sigma * RESTART_SIGMA_FACTOR,
                          self._sigma0 * MIN_SIGMA_FRACTION)
        centre = self._best[0] if self._best is not None else self.initial_path
        self.restarts.append({"generation": self._generation, "trials": self._trials,
                              "reason": reason, "sigma": self._sigma,
                              "from": "best" if self._best is not None else "initial"})
        LOG.warning("cmaes: %s; restarting from the %s path with sigma %.4g (box units)",
                    reason, self.restarts[-1]["from"], self._sigma)
        self._es = self._strategy(self.space.z(centre), self._sigma)

    def _with_own_random(self, fn: Any) -> Any:
        """Call fn() with numpy's global random state set to this learner's."""
        np_state = np.random.get_state()
        np.random.set_state(_np_state_from_json(self._random_state))
        try:
            out = fn()
            self._random_state = _np_state_to_json(np.random.get_state())
        finally:
            np.random.set_state(np_state)
        return out

    def _new_generation(self) -> None:
        self._solutions = [np.asarray(x, dtype=float)
                           for x in self._with_own_random(self._es.ask)]
        self._candidates = [self.space.path(x) for x in self._solutions]
        self._scores: list[float | None] = [None] * len(self._candidates)
        self._messages: list[str] = [""] * len(self._candidates)

    def ask(self) -> list[Path]:
        return [p for p, s in zip(self._candidates, self._scores, strict=True) if s is None]

    def tell(self, results: Sequence[TrialResult]) -> None:
        for result in results:
            j = self._open_candidate(self._candidates, self._scores, result)
            score = float(result.score) if result.ok else scoring.FAILURE_SCORE
            self._scores[j] = score
            self._messages[j] = result.message
            self._trials += 1
            self._note_best(result, score)
            if all(s is not None for s in self._scores):
                self._end_generation()

    def _end_generation(self) -> None:
        scores = [float(s) for s in self._scores if s is not None]
        self.best_history.append(self._best[1] if self._best else scoring.FAILURE_SCORE)
        if all(s <= scoring.FAILURE_SCORE for s in scores):
            why = sorted({m[:80] for m in self._messages if m}) or ["not inserted"]
            self._restart(f"generation {self._generation}: all {len(scores)} candidates "
                          f"failed ({'; '.join(why[:3])})")
        else:
            values = [-s for s in scores]
            self._with_own_random(lambda: self._es.tell(self._solutions, values))
            cma_stop = dict(self._es.stop())
            if cma_stop:
                self._restart(f"generation {self._generation}: pycma stop {sorted(cma_stop)}")
        self._generation += 1
        self._new_generation()

    def state(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "config": self.config.to_dict(),
            "initial_path": self.initial_path.to_dict(),
            "es": base64.b64encode(pickle.dumps(self._es)).decode(),
            "random_state": self._random_state,
            "generation": self._generation,
            "trials": self._trials,
            "best": self._best_state(),
            "best_history": list(self.best_history),
            "restarts": list(self.restarts),
            "sigma": self._sigma,
            "solutions": [x.tolist() for x in self._solutions],
            "scores": list(self._scores),
            "messages": list(self._messages),
        }

    def _load(self, s: Mapping[str, Any]) -> None:
        # The state is this program's own checkpoint, written by state() above.
        self._es = pickle.loads(base64.b64decode(s["es"]))
        self._random_state = s["random_state"]
        self._generation = int(s["generation"])
        self._trials = int(s["trials"])
        self._best = self._best_from_state(s["best"])
        self.best_history = [float(v) for v in s["best_history"]]
        self.restarts = [dict(r) for r in s.get("restarts", [])]
        self._sigma = float(s.get("sigma", self._sigma0))
        self._solutions = [np.asarray(x, dtype=float) for x in s["solutions"]]
        self._candidates = [self.space.path(x) for x in self._solutions]
        self._scores = [None if v is None else float(v) for v in s["scores"]]
        self._messages = [str(m) for m in s.get("messages", [""] * len(self._scores))]


def _np_state_to_json(st: tuple) -> dict[str, Any]:
    name, keys, pos, has_gauss, cached = st
    return {"name": name, "keys": [int(k) for k in keys], "pos": int(pos),
            "has_gauss": int(has_gauss), "cached_gaussian": float(cached)}


def _np_state_from_json(d: Mapping[str, Any]) -> tuple:
    return (d["name"], np.asarray(d["keys"], dtype=np.uint32), d["pos"], d["has_gauss"],
            d["cached_gaussian"])
