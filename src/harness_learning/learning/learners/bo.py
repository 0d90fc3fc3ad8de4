"""A safe, sample-efficient learner: trust-region Bayesian optimisation with a feasibility model.

Why this design: a trial costs minutes on the robot and a failure costs a re-grasp
and risk to the cables, budgets are 16–64 trials and the search space is small (3 coordinates
of each of 2–7 mutable waypoints). A Gaussian process (GP) uses every earlier trial, which
the GA and CMA-ES throw away after one generation; a trust region (TuRBO, Eriksson et al.
2019) keeps the search local around the best path, where a GP on a few dozen points is
trustworthy and where the cable still inserts; a second GP on the success indicator, with
candidates kept only where it predicts success with probability ≥ P_SAFE (as in SCBO,
Eriksson & Poloczek 2021, but stricter), makes a failure a constraint violation instead of a
−10⁶ score that would wreck a regression. A hand-written numpy GP (``gp.py``) keeps the state
a plain JSON document and the asks a deterministic function of it (no extra dependency).

One generation is ``batch`` paths, in run order:
  * re-runs: up to ``reruns`` successful paths with fewer than MAX_RUNS runs whose mean beats
    the best mean over ≥ 2 runs (the initial path in generation 0), so a reported best is the
    mean of its repeated runs, never one lucky run (thesis noise handling);
  * new candidates: from N_CANDIDATES points drawn in the trust region around the centre
    (the successful path of best mean score), each moving a random subset of the free
    waypoints — chosen with the thesis' force-based P_i of the centre (DESIGN §9) mixed half
    and half with the uniform distribution — by a uniform offset in [−L, L] box units per
    coordinate, clipped to the boxes. Each new candidate maximises one joint Thompson draw of
    the score GP among the not yet chosen points that the feasibility GP deems safe (or, when
    none is, has the largest probability of success).

The score GP models y = −ln|S| of every successful run (a relative model of |S|, so the N⁴ of
peak_mean_variance does no harm), with every y below the median of them raised to it
(``score_targets``): a stationary GP with one length-scale cannot fit both the cliff of a path
a hundred times worse than the initial one (a wide trust region makes a few) and the shallow
valley near the best, where the next candidates are chosen, and the worse half of the runs
then sets its length-scale and noise. The feasibility GP models ±1 for every run (motion and
insertion succeeded or not). The trust region's half-side L (box units, initially
``trust_region``, by default the whole box: broad while nothing failed) halves after a
generation with any failed trial (failures shrink the region explored around them), grows
×GROW after SUCCESS_TOLERANCE consecutive generations that improved the centre's mean,
halves after FAILURE_TOLERANCE generations without improvement, and stays within
[L_0·MIN_LENGTH_FRACTION, MAX_LENGTH]: the learner never stops before its budget or
saturation. Each change is logged and kept in ``events``.
Box coordinates (``box.py``): z = (p − centre)/bound ∈ [−1, 1]; fixed points never move.
All randomness comes from one numpy Generator seeded by the config and saved in the state.
"""

from __future__ import annotations

import logging
import math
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
from harness_learning.learning.learners.box import BoxSpace
from harness_learning.learning.learners.config import LearnerConfig
from harness_learning.learning.learners.gp import GaussianProcess
from harness_learning.tasks.path import Path

LOG = logging.getLogger(__name__)

MAX_RUNS = 3  # runs after which a path is not re-run any more
P_SAFE = 0.8  # smallest predicted probability of success of a new candidate
N_CANDIDATES = 400  # points drawn in the trust region per generation
GROW = 1.5  # factor on L after SUCCESS_TOLERANCE improving generations
SUCCESS_TOLERANCE = 2
FAILURE_TOLERANCE = 3  # generations without improvement before L halves
MIN_LENGTH_FRACTION = 1.0 / 8.0  # smallest L as a fraction of the first
MAX_LENGTH = 1.0  # [box units] largest L
KEEP_PENALTIES = 8  # records of best mean that keep their per-sample penalties (the state
# stays small: the centre's penalties are the only ones used, for the waypoint weights)
IMPROVEMENT = 1e-3  # relative rise of the centre's mean score that counts as improving
SCORE_NOISES = np.array([1e-4, 1e-3, 1e-2, 0.05, 0.2, 0.5])  # σ_n² on standardised targets
FEASIBILITY_NOISES = np.array([0.05, 0.2, 0.5])  # σ_n² on the ±1 indicator


def score_targets(y: np.ndarray) -> np.ndarray:
    """The score GP's targets: y (−ln|S| of successful runs) with each value below their
    median raised to the median (see the module docstring)."""
    return np.maximum(y, np.median(y))


@dataclass
class Runs:
    """All runs of one path: scores, whether each succeeded, the running mean of the
    penalties of its successful runs, the latest waypoint samples, the generation it was
    first asked in."""

    path: Path
    generation: int
    scores: list[float] = field(default_factory=list)
    oks: list[bool] = field(default_factory=list)
    penalties: np.ndarray = field(default_factory=lambda: np.zeros(0))
    waypoint_samples: np.ndarray | None = None

    @property
    def all_ok(self) -> bool:
        return bool(self.oks) and all(self.oks)

    @property
    def mean_score(self) -> float:
        return float(np.mean(self.scores)) if self.all_ok else scoring.FAILURE_SCORE

    def add(self, r: TrialResult) -> None:
        self.scores.append(float(r.score) if r.ok else scoring.FAILURE_SCORE)
        self.oks.append(r.ok)
        if r.ok and r.penalties.size:
            n_ok = sum(self.oks)
            same = self.penalties.size == r.penalties.size
            self.penalties = (self.penalties + (r.penalties - self.penalties) / n_ok if same
                              else r.penalties.copy())
            if r.waypoint_samples is not None:
                self.waypoint_samples = r.waypoint_samples.copy()

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path.to_dict(), "generation": self.generation,
                "scores": list(self.scores), "oks": list(self.oks),
                "penalties": self.penalties.tolist(),
                "waypoint_samples": (None if self.waypoint_samples is None
                                     else self.waypoint_samples.tolist())}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Runs:
        ws = d["waypoint_samples"]
        return cls(Path.from_dict(d["path"]), int(d["generation"]),
                   [float(s) for s in d["scores"]], [bool(o) for o in d["oks"]],
                   np.asarray(d["penalties"], dtype=float),
                   None if ws is None else np.asarray(ws, dtype=int))


class TrustRegionLearner(GenerationalLearner):
    """``TrustRegionLearner(initial_path, config)``; see the module docstring."""

    kind = "bo"

    def __init__(self, initial_path: Path, config: LearnerConfig | None = None,
                 *, _restore: Mapping[str, Any] | None = None) -> None:
        self.config = config or LearnerConfig(kind="bo")
        self.initial_path = initial_path
        self.space = BoxSpace(initial_path)
        self._length0 = min(MAX_LENGTH, self.config.trust_region)
        self.rng = np.random.default_rng(self.config.seed)
        self._generation = 0
        self._trials = 0
        self._records: list[Runs] = []
        self.best_history: list[float] = []  # reported best mean score after each generation
        self.events: list[dict[str, Any]] = []  # changes of the trust region and why
        self.length = self._length0  # [box units] half-side of the trust region
        self._improving = 0
        self._stalled = 0
        self._centre_score: float | None = None
        self._candidates: list[Path] = []
        self._told: list[bool] = []
        if _restore is None:
            self._new_generation()
        else:
            self._load(_restore)

    # --- ask/tell ------------------------------------------------------------------------

    def ask(self) -> list[Path]:
        return [p for p, t in zip(self._candidates, self._told, strict=True) if not t]

    def tell(self, results: Sequence[TrialResult]) -> None:
        for result in results:
            j = self._open_candidate(self._candidates, [True if t else None for t in self._told],
                                     result)
            self._record_for(result.path).add(result)
            self._told[j] = True
            self._trials += 1
            if all(self._told):
                self._end_generation()

    @property
    def result(self) -> LearnerResult | None:
        best = self._reported()
        if best is None:
            return None
        return LearnerResult(best.path, best.mean_score, len(best.scores), best.generation,
                             self._trials)

    @property
    def records(self) -> list[Runs]:
        """Every path run so far with its runs, in the order first asked."""
        return list(self._records)

    # --- records -------------------------------------------------------------------------

    def _record_for(self, path: Path) -> Runs:
        for r in self._records:
            if r.path == path:
                return r
        self._records.append(Runs(path, self._generation))
        return self._records[-1]

    def _centre(self) -> Runs | None:
        """The successful path of best mean score (more runs first on a tie)."""
        ok = [r for r in self._records if r.all_ok]
        return max(ok, key=lambda r: (r.mean_score, len(r.scores))) if ok else None

    def _reported(self) -> Runs | None:
        """The best mean over >= 2 runs; a single run only while nothing was re-run."""
        ok = [r for r in self._records if r.all_ok]
        repeated = [r for r in ok if len(r.scores) >= 2]
        pool = repeated or ok
        return max(pool, key=lambda r: (r.mean_score, len(r.scores))) if pool else None

    def _reruns(self) -> list[Path]:
        """Successful paths with < MAX_RUNS runs that beat the best repeated mean, best first."""
        ok = [r for r in self._records if r.all_ok]
        repeated = [r.mean_score for r in ok if len(r.scores) >= 2]
        floor = max(repeated) if repeated else -math.inf
        due = sorted((r for r in ok if len(r.scores) < MAX_RUNS and r.mean_score > floor),
                     key=lambda r: r.mean_score, reverse=True)
        return [r.path for r in due[: self.config.reruns]]

    # --- generations ---------------------------------------------------------------------

    def _new_generation(self) -> None:
        keep = [self.initial_path] if not self._records else self._reruns()
        self._candidates = keep + self._propose(self.config.batch - len(keep))
        self._told = [False] * len(self._candidates)

    def _end_generation(self) -> None:
        told = self._candidates
        failed = sum(1 for p in told if not self._record_for(p).oks[-1])
        centre = self._centre()
        score = None if centre is None else centre.mean_score
        before = self._centre_score
        improved = score is not None and (before is None
                                          or score > before + IMPROVEMENT * abs(before))
        if failed:
            self._resize(0.5, f"{failed} of {len(told)} trials failed")
            self._improving = self._stalled = 0
        elif improved:
            self._improving, self._stalled = self._improving + 1, 0
            if self._improving >= SUCCESS_TOLERANCE:
                self._resize(GROW, f"{self._improving} generations improved the best mean")
                self._improving = 0
        else:
            self._improving, self._stalled = 0, self._stalled + 1
            if self._stalled >= FAILURE_TOLERANCE:
                self._resize(0.5, f"{self._stalled} generations without improvement")
                self._stalled = 0
        self._centre_score = score
        self._drop_penalties()
        best = self._reported()
        self.best_history.append(best.mean_score if best else scoring.FAILURE_SCORE)
        self._generation += 1
        self._new_generation()

    def _drop_penalties(self) -> None:
        """Forget the penalties of all but the KEEP_PENALTIES successful records of best mean
        (one that becomes the centre later moves its waypoints with uniform weights)."""
        ranked = sorted((r for r in self._records if r.all_ok), key=lambda r: r.mean_score,
                        reverse=True)
        keep = {id(r) for r in ranked[:KEEP_PENALTIES]}
        for r in self._records:
            if id(r) not in keep and r.penalties.size:
                r.penalties = np.zeros(0)

    def _resize(self, factor: float, why: str) -> None:
        old = self.length
        self.length = float(np.clip(old * factor, self._length0 * MIN_LENGTH_FRACTION,
                                    MAX_LENGTH))
        self.events.append({"generation": self._generation, "trials": self._trials,
                            "why": why, "length": self.length})
        LOG.info("bo: generation %d: %s; trust region half-side %.3g -> %.3g box units",
                 self._generation, why, old, self.length)

    # --- proposals -----------------------------------------------------------------------

    def _propose(self, n: int) -> list[Path]:
        """n new candidate paths (see the module docstring)."""
        if n <= 0:
            return []
        centre = self._centre()
        z0 = self.space.z(centre.path if centre else self.initial_path)
        points = self._trust_region_points(z0, self._waypoint_weights(centre))
        x, ok, y = self._observations()
        p_safe = self._success_probability(x, ok, points)
        if ok.any():
            gp = GaussianProcess.fit(x[ok], score_targets(y[ok]), self._lengthscales(),
                                     SCORE_NOISES)
            draws = gp.sample(points, self.rng, n)
        else:
            draws = self.rng.random((n, len(points)))
        chosen: list[int] = []
        free = np.ones(len(points), dtype=bool)
        for s in range(n):
            safe = free & (p_safe >= P_SAFE)
            j = (int(np.flatnonzero(safe)[np.argmax(draws[s][safe])]) if safe.any()
                 else int(np.flatnonzero(free)[np.argmax(p_safe[free])]))
            chosen.append(j)
            free[j] = False
        return [self.space.path(points[j]) for j in chosen]

    def _waypoint_weights(self, centre: Runs | None) -> np.ndarray:
        """(n_free,) probability of moving each free waypoint: ½ P_i + ½ uniform."""
        mutable = self.initial_path.mutable_indices
        if centre is None:
            p = np.full(len(mutable), 1.0 / len(mutable))
        else:
            p = scoring.mutation_probabilities(centre.path, centre.penalties,
                                               centre.waypoint_samples)
        p = np.array([p[mutable.index(i)] for i in self.space.free])
        p = p / p.sum() if p.sum() > 0.0 else np.full(p.size, 1.0 / p.size)
        return 0.5 * p + 0.5 / p.size

    def _trust_region_points(self, z0: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """(N_CANDIDATES, dim) points around z0: a random subset of waypoints (drawn with
        ``weights``) moved by uniform offsets in [−L, L], clipped to [−1, 1]."""
        n_free = len(self.space.free)
        points = np.repeat(z0[None, :], N_CANDIDATES, axis=0)
        offsets = self.rng.uniform(-self.length, self.length, points.shape)
        for m in range(N_CANDIDATES):
            k = int(self.rng.integers(1, n_free + 1))
            for w in self.rng.choice(n_free, size=k, replace=False, p=weights):
                points[m, 3 * w: 3 * w + 3] += offsets[m, 3 * w: 3 * w + 3]
        return np.clip(points, -1.0, 1.0)

    def _observations(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x (n, dim) box coordinates, ok (n,) bool, y (n,) −ln|S|) of every run."""
        xs, oks, ys = [], [], []
        for r in self._records:
            z = self.space.z(r.path)
            for score, ok in zip(r.scores, r.oks, strict=True):
                xs.append(z)
                oks.append(ok)
                ys.append(-math.log(max(abs(score), 1e-12)) if ok else 0.0)
        return (np.array(xs).reshape(-1, self.space.dim), np.array(oks, dtype=bool),
                np.array(ys, dtype=float))

    def _success_probability(self, x: np.ndarray, ok: np.ndarray,
                             points: np.ndarray) -> np.ndarray:
        """(m,) P(success) at points from a GP on ±1 (1 everywhere while nothing failed)."""
        if ok.all():
            return np.ones(len(points))
        gp = GaussianProcess.fit(x, np.where(ok, 1.0, -1.0), self._lengthscales(),
                                 FEASIBILITY_NOISES, standardise=False)
        mean, var = gp.predict(points)
        z = mean / np.sqrt(var)
        return 0.5 * (1.0 + np.vectorize(math.erf)(z / math.sqrt(2.0)))

    def _lengthscales(self) -> np.ndarray:
        """Grid of Matérn length-scales [box units] from 0.05 to the boxes' diagonal."""
        return np.geomspace(0.05, 2.0 * math.sqrt(self.space.dim), 14)

    # --- state ---------------------------------------------------------------------------

    def state(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "config": self.config.to_dict(),
            "initial_path": self.initial_path.to_dict(),
            "rng": rng_state(self.rng),
            "generation": self._generation,
            "trials": self._trials,
            "records": [r.to_dict() for r in self._records],
            "best_history": list(self.best_history),
            "events": [dict(e) for e in self.events],
            "length": self.length,
            "improving": self._improving,
            "stalled": self._stalled,
            "centre_score": self._centre_score,
            "candidates": [p.to_dict() for p in self._candidates],
            "told": list(self._told),
        }

    def _load(self, s: Mapping[str, Any]) -> None:
        self.rng = rng_from_state(s["rng"])
        self._generation = int(s["generation"])
        self._trials = int(s["trials"])
        self._records = [Runs.from_dict(d) for d in s["records"]]
        self.best_history = [float(v) for v in s["best_history"]]
        self.events = [dict(e) for e in s["events"]]
        self.length = float(s["length"])
        self._improving = int(s["improving"])
        self._stalled = int(s["stalled"])
        self._centre_score = None if s["centre_score"] is None else float(s["centre_score"])
        self._candidates = [Path.from_dict(d) for d in s["candidates"]]
        self._told = [bool(t) for t in s["told"]]
