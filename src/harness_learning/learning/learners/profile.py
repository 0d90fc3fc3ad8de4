"""A learner that reads the whole force profile: segment models, causal failures, trust regions
per waypoint.

(Over 400 lines: the segment models, the causal failure rule and the per-waypoint trust
regions are one design; split, none of them explains itself.)

Why this design: bo (``bo.py``) sees one number per trial, ln|S|, and one success bit; the
GA sees where along the path the force was high, but only to choose which waypoint to move.
A trial measures far more: the force profile, split by waypoint segment (segment k runs from
point k to point k + 1, ``TrialResult.segments``), and, for a failure, its kind and where
along the path it happened (``failure_fraction``). Three facts of a cable routed along a path
make that usable:

  * **causality**: the force in segment k depends on the waypoints the arm has passed and the
    one it is heading to (points 0 … k + 1), never on later ones; and a failure at path
    fraction s happened in the segment holding s, so only the waypoints up to that segment's
    end can be to blame;
  * **composition**: every score of DESIGN §8 is a function of per-segment statistics: with
    n_k samples of mean m_k, mean square r_k² and peak p_k, the profile's mean is
    μ = Σ n_k m_k / N, its mean square Σ n_k r_k² / N, its variance the difference, its peak
    max p_k; so S follows exactly from 3 numbers per segment (composite Bayesian
    optimisation, Astudillo & Frazier 2019);
  * **locality of the force**: the waypoints whose adjacent segments carry the high force are
    the ones to move (the thesis' P_i, DESIGN §9, by segment instead of a sample window).

So the learner models, for each segment k, ln m_k, ln(r_k² − m_k²) and ln p_k with one
Gaussian process each (``gp.py``) on the box coordinates of the free waypoints up to point
k + 1 only (a 3–6-dimensional model for the early segments instead of one 6–12-dimensional
one, and 3·(N_p − 1) observations per trial instead of one), and composes a Thompson draw of
every segment's statistics into a draw of |S| (n_k from the candidate's segment lengths, as
the trajectory runs at constant speed). Feasibility is causal too: for each segment a GP on
±1 (+1: the arm went through it, −1: the trial failed in it; a segment after a failure is not
observed), P(success) the product over the segments that ever failed; a not-inserted trial
(or a failure with no time) fails in the last segment, whose model sees every waypoint.

One generation, in run order:
  * generation 0 is the initial path alone: every later candidate is drawn knowing its force
    profile (bo's first generation spends three trials in the whole box blind, where most of
    its failures come from);
  * re-runs: up to ``reruns`` unconfirmed successful paths that beat the reported best. A path
    is confirmed once run twice, or, run once, when its |S| is lower than that of every path
    run twice by more than LEAD_SIGMAS times the run-to-run noise σ of ln|S| (pooled over the
    paths run twice, at least NOISE_FLOOR; unknown, so nothing single is confirmed, until a
    path was run twice). The reported best is the confirmed path of best mean: never one
    lucky run, yet no trial spent re-running a path whose lead the noise cannot explain (in
    the simulator σ is ~0.1 %, bo's fixed re-runs cost a quarter of its budget);
  * new candidates (``batch`` − re-runs; the last generation is cut to the budget's rest):
    from N_CANDIDATES points around the centre (the successful path of best mean), each
    moving a random subset of the free waypoints, drawn with the centre's segment weights
    (WEIGHT_SHARE of them, the rest uniform: W_i is the penalty mass Σ f(F) of the two
    segments that meet at waypoint i), by a uniform offset in [−L_i, L_i] box units per
    coordinate, L_i waypoint i's own trust-region half-side; each candidate minimises one
    joint Thompson draw of the composed |S| among the points not yet chosen that the
    feasibility models deem safe (P ≥ P_SAFE; none safe: the most probably safe).

Trust regions, one per free waypoint, initially ``trust_region`` (a share of its box):
after a generation, every failed trial halves L_i of the waypoints it can be blamed for —
those it moved (against the centre it was drawn around) up to the end of the segment it
failed in; a failure whose candidate moved none of those (a re-run, or moves only after the
failure) halves all of them up to that segment's end. Waypoints after the failure keep their
region. Without failures, SUCCESS_TOLERANCE generations that improved the centre's mean grow
every L_i ×GROW, FAILURE_TOLERANCE generations without improvement halve them; each stays
within [L_0·MIN_LENGTH_FRACTION, min(MAX_LENGTH, L_0·MAX_GROWTH)]. Every change is logged
and kept in ``events``.

Box coordinates (``box.py``): z = (p − centre)/bound ∈ [−1, 1], clipped, so a candidate never
leaves its boxes; fixed (imposed, non-mutable) points never move. All randomness comes from
one numpy Generator seeded by the config and saved in the state: ``from_state(state())``
asks exactly what this learner would.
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
    SegmentForces,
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
NOISE_FLOOR = 0.01  # smallest σ of ln|S| between runs of one path assumed (1 % of |S|)
LEAD_SIGMAS = 3.0  # lead over the best repeated path, in σ, that confirms a single run
P_SAFE = 0.8  # smallest predicted probability of success of a new candidate
N_CANDIDATES = 300  # points drawn around the centre per generation
WEIGHT_SHARE = 0.75  # share of the segment weights in the waypoint choice (rest: uniform)
GROW = 1.5  # factor on every L_i after SUCCESS_TOLERANCE improving generations
SUCCESS_TOLERANCE = 2
FAILURE_TOLERANCE = 3  # generations without improvement before every L_i halves
MIN_LENGTH_FRACTION = 1.0 / 8.0  # smallest L_i as a fraction of the first
MAX_LENGTH = 1.0  # [box units] largest L_i
MAX_GROWTH = 1.5  # largest L_i as a multiple of the first (a grown region is where a late
# trial fails: the models know little of the box beyond the region explored so far)
IMPROVEMENT = 1e-3  # relative rise of the centre's mean score that counts as improving
FLOOR = 1e-3  # [N] (and [N²] for the variance) added before a logarithm
NOISES = np.array([1e-3, 1e-2, 0.05, 0.2, 0.5])  # σ_n² on standardised targets
FEASIBILITY_NOISES = np.array([0.05, 0.2, 0.5])  # σ_n² on the ±1 indicator


@dataclass
class Run:
    """One run of a path: its score, whether it succeeded, the segment it failed in (None on
    success) and its force profile by segment (None on failure)."""

    score: float
    ok: bool
    failed_segment: int | None = None
    segments: SegmentForces | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"score": self.score, "ok": self.ok, "failed_segment": self.failed_segment,
                "segments": None if self.segments is None else self.segments.to_dict()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Run:
        seg = d["segments"]
        fs = d["failed_segment"]
        return cls(float(d["score"]), bool(d["ok"]), None if fs is None else int(fs),
                   None if seg is None else SegmentForces.from_dict(seg))


@dataclass
class ProfiledRuns:
    """Every run of one path and the generation it was first asked in."""

    path: Path
    generation: int
    runs: list[Run] = field(default_factory=list)

    @property
    def all_ok(self) -> bool:
        return bool(self.runs) and all(r.ok for r in self.runs)

    @property
    def mean_score(self) -> float:
        return (float(np.mean([r.score for r in self.runs])) if self.all_ok
                else scoring.FAILURE_SCORE)

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path.to_dict(), "generation": self.generation,
                "runs": [r.to_dict() for r in self.runs]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ProfiledRuns:
        return cls(Path.from_dict(d["path"]), int(d["generation"]),
                   [Run.from_dict(r) for r in d["runs"]])


def composed_magnitude(kind: str, shares: np.ndarray, mean: np.ndarray, mean_square: np.ndarray,
                       peak: np.ndarray) -> np.ndarray:
    """|S| of score kind `kind` (DESIGN §8) from per-segment statistics: shares (S,) n_k / N,
    mean, mean_square, peak (..., S) [N, N², N] of each segment; (...,) [N² or N⁴]."""
    mu = mean @ shares
    second = mean_square @ shares
    variance = np.maximum(second - mu * mu, 0.0)
    if kind == "squared":
        return second
    if kind == "variance":
        return variance
    return peak.max(axis=-1) * mu * variance


class ProfileLearner(GenerationalLearner):
    """``ProfileLearner(initial_path, config)``; see the module docstring."""

    kind = "profile"

    def __init__(self, initial_path: Path, config: LearnerConfig | None = None,
                 *, _restore: Mapping[str, Any] | None = None) -> None:
        self.config = config or LearnerConfig(kind="profile")
        self.initial_path = initial_path
        self.space = BoxSpace(initial_path)
        self.n_segments = len(initial_path) - 1
        # per segment: the columns of z (free waypoints up to the segment's end point)
        self._inputs = [np.array([3 * m + a for m, i in enumerate(self.space.free) if i <= k + 1
                                  for a in range(3)], dtype=int)
                        for k in range(self.n_segments)]
        self._length0 = min(MAX_LENGTH, self.config.trust_region)
        self.rng = np.random.default_rng(self.config.seed)
        self._generation = 0
        self._trials = 0
        self._records: list[ProfiledRuns] = []
        self.best_history: list[float] = []
        self.events: list[dict[str, Any]] = []
        self.lengths = np.full(len(self.space.free), self._length0)  # [box units] L_i
        self._improving = 0
        self._stalled = 0
        self._centre_score: float | None = None
        self._candidates: list[Path] = []
        self._moved: list[list[int]] = []  # per candidate: free waypoints (k) it moved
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
            self._record_for(result.path).runs.append(self._run_of(result))
            self._told[j] = True
            self._trials += 1
            if all(self._told):
                self._end_generation()

    @property
    def result(self) -> LearnerResult | None:
        best = self._reported()
        if best is None:
            return None
        return LearnerResult(best.path, best.mean_score, len(best.runs), best.generation,
                             self._trials)

    @property
    def records(self) -> list[ProfiledRuns]:
        """Every path run so far with its runs, in the order first asked."""
        return list(self._records)

    # --- what a trial says ---------------------------------------------------------------

    def _run_of(self, r: TrialResult) -> Run:
        if r.ok:
            seg = r.segments if (r.segments is not None
                                 and r.segments.counts.size == self.n_segments) else None
            return Run(float(r.score), True, None, seg)
        return Run(scoring.FAILURE_SCORE, False, self.failed_segment(r), None)

    def failed_segment(self, r: TrialResult) -> int:
        """The segment a failed trial failed in: the one holding its failure_fraction for a
        force-limit stop or another stop after the motion began; the last one (whose model
        sees every waypoint) when it was not inserted or its time is unknown."""
        last = self.n_segments - 1
        timed = r.failure_kind == "force_limit" or (r.failure_kind == "other"
                                                    and (r.failure_time or 0.0) > 0.0)
        if not timed or r.failure_fraction is None:
            return last
        return self.segment_at(r.path, r.failure_fraction)

    def segment_at(self, path: Path, fraction: float) -> int:
        """The segment k of `path` holding the share `fraction` [0, 1] of its length."""
        seg = np.linalg.norm(np.diff(path.positions, axis=0), axis=1)
        total = float(seg.sum())
        if not total > 0.0:
            return self.n_segments - 1
        ends = np.cumsum(seg) / total
        return int(min(np.searchsorted(ends, fraction, side="right"), self.n_segments - 1))

    def blamed(self, failed_segment: int, moved: Sequence[int]) -> list[int]:
        """Free waypoints (indices into space.free) a failure in `failed_segment` is blamed
        on: those in `moved` up to the segment's end point, else all up to it."""
        before = [m for m, i in enumerate(self.space.free) if i <= failed_segment + 1]
        moved_before = [m for m in before if m in moved]
        return moved_before or before

    # --- records -------------------------------------------------------------------------

    def _record_for(self, path: Path) -> ProfiledRuns:
        for r in self._records:
            if r.path == path:
                return r
        self._records.append(ProfiledRuns(path, self._generation))
        return self._records[-1]

    def _centre(self) -> ProfiledRuns | None:
        ok = [r for r in self._records if r.all_ok]
        return max(ok, key=lambda r: (r.mean_score, len(r.runs))) if ok else None

    def noise(self) -> float:
        """σ of ln|S| between runs of one path [relative], pooled over the successful paths
        run more than once, at least NOISE_FLOOR; inf while no path was run twice."""
        squares, dof = 0.0, 0
        for r in self._records:
            if r.all_ok and len(r.runs) >= 2:
                y = np.log(np.abs([run.score for run in r.runs]))
                squares += float(np.sum((y - y.mean()) ** 2))
                dof += len(y) - 1
        return max(math.sqrt(squares / dof), NOISE_FLOOR) if dof else math.inf

    def confirmed(self, r: ProfiledRuns) -> bool:
        """Whether the mean of `r` (successful) can be reported: run at least twice, or once
        with |S| lower than every path run twice by more than LEAD_SIGMAS noise σ (never one
        lucky run: a lead the run-to-run noise could explain needs a re-run)."""
        if len(r.runs) >= 2:
            return True
        repeated = [q.mean_score for q in self._records if q.all_ok and len(q.runs) >= 2]
        if not repeated:
            return False
        lead = math.log(abs(max(repeated))) - math.log(abs(r.mean_score))
        return lead > LEAD_SIGMAS * self.noise()

    def _reported(self) -> ProfiledRuns | None:
        """The confirmed successful path of best mean; while none is, the best single run."""
        ok = [r for r in self._records if r.all_ok]
        pool = [r for r in ok if self.confirmed(r)] or ok
        return max(pool, key=lambda r: (r.mean_score, len(r.runs))) if pool else None

    def _reruns(self) -> list[Path]:
        """Unconfirmed successful paths that beat the reported best, best first (not the
        initial path while it is the only path run)."""
        if len(self._records) < 2:
            return []
        best = self._reported()
        floor = best.mean_score if best is not None and self.confirmed(best) else -math.inf
        due = sorted((r for r in self._records if r.all_ok and not self.confirmed(r)
                      and len(r.runs) < MAX_RUNS and r.mean_score > floor),
                     key=lambda r: r.mean_score, reverse=True)
        return [r.path for r in due[: self.config.reruns]]

    # --- generations ---------------------------------------------------------------------

    def _new_generation(self) -> None:
        rest = self.config.budget - self._trials
        size = self.config.batch if rest <= 0 else min(self.config.batch, rest)  # past the
        # budget (a resume may raise it) a whole generation
        if not self._records:
            keep: list[Path] = [self.initial_path]
            new: list[tuple[Path, list[int]]] = []
        else:
            keep = self._reruns()[:size]
            new = self._propose(size - len(keep))
        self._candidates = keep + [p for p, _ in new]
        self._moved = [[] for _ in keep] + [m for _, m in new]
        self._told = [False] * len(self._candidates)

    def _end_generation(self) -> None:
        failures = []
        for path, moved in zip(self._candidates, self._moved, strict=True):
            run = self._record_for(path).runs[-1]
            if not run.ok and run.failed_segment is not None:
                failures.append((run.failed_segment, moved))
        centre = self._centre()
        score = None if centre is None else centre.mean_score
        before = self._centre_score
        improved = (score is not None and before is not None  # generation 0: nothing to beat
                    and score > before + IMPROVEMENT * abs(before))
        if failures:
            for seg, moved in failures:
                self._resize(self.blamed(seg, moved), 0.5,
                             f"a trial failed in segment {seg}")
            self._improving = self._stalled = 0
        elif improved:
            self._improving, self._stalled = self._improving + 1, 0
            if self._improving >= SUCCESS_TOLERANCE:
                self._resize(list(range(len(self.space.free))), GROW,
                             f"{self._improving} generations improved the best mean")
                self._improving = 0
        else:
            self._improving, self._stalled = 0, self._stalled + 1
            if self._stalled >= FAILURE_TOLERANCE:
                self._resize(list(range(len(self.space.free))), 0.5,
                             f"{self._stalled} generations without improvement")
                self._stalled = 0
        self._centre_score = score
        best = self._reported()
        self.best_history.append(best.mean_score if best else scoring.FAILURE_SCORE)
        self._generation += 1
        self._new_generation()

    def _resize(self, which: Sequence[int], factor: float, why: str) -> None:
        old = self.lengths.copy()
        for m in which:
            self.lengths[m] = float(np.clip(self.lengths[m] * factor,
                                            self._length0 * MIN_LENGTH_FRACTION,
                                            min(MAX_LENGTH, self._length0 * MAX_GROWTH)))
        self.events.append({"generation": self._generation, "trials": self._trials,
                            "why": why, "waypoints": [self.space.free[m] for m in which],
                            "lengths": self.lengths.tolist()})
        LOG.info("profile: generation %d: %s; trust regions of waypoints %s %s -> %s box units",
                 self._generation, why, [self.space.free[m] for m in which],
                 np.round(old, 3).tolist(), np.round(self.lengths, 3).tolist())

    # --- proposals -----------------------------------------------------------------------

    def _propose(self, n: int) -> list[tuple[Path, list[int]]]:
        """n new candidate paths with the free waypoints each moved (see the docstring)."""
        if n <= 0:
            return []
        centre = self._centre()
        z0 = self.space.z(centre.path if centre else self.initial_path)
        points, moved = self._trust_region_points(z0, self.waypoint_weights(centre))
        p_safe = self.success_probability(points)
        draws = self._magnitude_draws(points, n)
        chosen: list[int] = []
        free = np.ones(len(points), dtype=bool)
        for s in range(n):
            safe = free & (p_safe >= P_SAFE)
            j = (int(np.flatnonzero(safe)[np.argmin(draws[s][safe])]) if safe.any()
                 else int(np.flatnonzero(free)[np.argmax(p_safe[free])]))
            chosen.append(j)
            free[j] = False
        return [(self.space.path(points[j]), moved[j]) for j in chosen]

    def segment_masses(self, runs: ProfiledRuns) -> np.ndarray | None:
        """(S,) the penalty mass Σ f(F_i) of each segment, mean over the path's successful
        runs with a profile (f of the score kind, from the segment statistics); None without
        one."""
        profiles = [r.segments for r in runs.runs if r.ok and r.segments is not None]
        if not profiles:
            return None
        masses = []
        for seg in profiles:
            n = seg.counts.astype(float)
            total = max(n.sum(), 1.0)
            mu = float(n @ seg.mean) / total
            square = seg.rms ** 2
            if self.config.score_kind == "squared":
                masses.append(n * square)
            else:  # variance and peak_mean_variance: Σ (F − μ)² (the latter × peak·μ, same P)
                masses.append(n * (square - 2.0 * mu * seg.mean + mu * mu))
        return np.maximum(np.mean(masses, axis=0), 0.0)

    def waypoint_weights(self, centre: ProfiledRuns | None) -> np.ndarray:
        """(n_free,) probability of moving each free waypoint: WEIGHT_SHARE of W_i / Σ W (W_i
        the masses of the two segments meeting at waypoint i) and the rest uniform; uniform
        without a profile."""
        n_free = len(self.space.free)
        masses = None if centre is None else self.segment_masses(centre)
        if masses is None or not masses.sum() > 0.0:
            return np.full(n_free, 1.0 / n_free)
        w = np.array([masses[i - 1] + (masses[i] if i < self.n_segments else 0.0)
                      for i in self.space.free])
        w = w / w.sum() if w.sum() > 0.0 else np.full(n_free, 1.0 / n_free)
        return WEIGHT_SHARE * w + (1.0 - WEIGHT_SHARE) / n_free

    def _trust_region_points(self, z0: np.ndarray, weights: np.ndarray
                             ) -> tuple[np.ndarray, list[list[int]]]:
        """(N_CANDIDATES, dim) points around z0 and the free waypoints each moved: a random
        subset (drawn with `weights`) moved by uniform offsets in [−L_i, L_i], clipped."""
        n_free = len(self.space.free)
        points = np.repeat(z0[None, :], N_CANDIDATES, axis=0)
        moved: list[list[int]] = []
        for m in range(N_CANDIDATES):
            k = int(self.rng.integers(1, n_free + 1))
            which = sorted(int(w) for w in self.rng.choice(n_free, size=k, replace=False,
                                                           p=weights))
            for w in which:
                points[m, 3 * w: 3 * w + 3] += self.rng.uniform(-self.lengths[w],
                                                                self.lengths[w], 3)
            moved.append(which)
        return np.clip(points, -1.0, 1.0), moved

    def _segment_shares(self, points: np.ndarray) -> np.ndarray:
        """(m, S) each segment's share of the path length at the box points (m, dim): the
        positions BoxSpace.path gives them, computed for all points at once."""
        positions = np.repeat(self.initial_path.positions[None], len(points), axis=0)
        for k, i in enumerate(self.space.free):
            wp = self.initial_path.waypoints[i]
            moved = np.asarray(wp.centre) + wp.bound * points[:, 3 * k: 3 * k + 3]
            positions[:, i] = np.clip(moved, wp.lower, wp.upper)
        seg = np.linalg.norm(np.diff(positions, axis=1), axis=2)
        return seg / np.maximum(seg.sum(axis=1, keepdims=True), 1e-12)

    def _magnitude_draws(self, points: np.ndarray, n: int) -> np.ndarray:
        """(n, m) joint Thompson draws of |S| at points, composed from draws of every
        segment's ln m_k, ln(r_k² − m_k²) and ln p_k (uniform noise without profiles)."""
        x, profiles = [], []
        for rec in self._records:
            for r in rec.runs:
                if r.ok and r.segments is not None:
                    x.append(self.space.z(rec.path))
                    profiles.append(r.segments)
        if not profiles:
            return self.rng.random((n, len(points)))
        x_all = np.array(x)
        mean = np.array([p.mean for p in profiles])
        var = np.array([np.maximum(p.rms ** 2 - p.mean ** 2, 0.0) for p in profiles])
        peak = np.array([p.peak for p in profiles])
        targets = (np.log(mean + FLOOR), np.log(var + FLOOR), np.log(peak + FLOOR))
        draws = [np.empty((n, len(points), self.n_segments)) for _ in targets]
        for k in range(self.n_segments):
            cols = self._inputs[k]
            for t, y in enumerate(targets):
                if cols.size == 0 or len(profiles) < 2:
                    draws[t][:, :, k] = float(np.mean(y[:, k]))
                    continue
                gp = GaussianProcess.fit(x_all[:, cols], y[:, k], self._lengthscales(cols.size),
                                         NOISES)
                draws[t][:, :, k] = gp.sample(points[:, cols], self.rng, n)
        m_k = np.exp(draws[0]) - FLOOR
        v_k = np.maximum(np.exp(draws[1]) - FLOOR, 0.0)
        p_k = np.exp(draws[2]) - FLOOR
        shares = self._segment_shares(points)
        out = np.empty((n, len(points)))
        for s in range(n):
            out[s] = [composed_magnitude(self.config.score_kind, shares[j], m_k[s, j],
                                         m_k[s, j] ** 2 + v_k[s, j], p_k[s, j])
                      for j in range(len(points))]
        return out

    def success_probability(self, points: np.ndarray) -> np.ndarray:
        """(m,) P(success) at box points (m, dim): the product over the segments that ever
        failed of a GP on ±1 of their causal inputs (1 where nothing failed)."""
        p = np.ones(len(points))
        for k in range(self.n_segments):
            x, label = [], []
            for rec in self._records:
                z = self.space.z(rec.path)
                for r in rec.runs:
                    if r.ok or (r.failed_segment is not None and r.failed_segment > k):
                        x.append(z)
                        label.append(1.0)
                    elif r.failed_segment == k:
                        x.append(z)
                        label.append(-1.0)
            if -1.0 not in label:
                continue
            cols = self._inputs[k]
            if cols.size == 0:
                p *= float(np.mean(np.array(label) > 0.0))
                continue
            gp = GaussianProcess.fit(np.array(x)[:, cols], np.array(label),
                                     self._lengthscales(cols.size), FEASIBILITY_NOISES,
                                     standardise=False)
            mean, var = gp.predict(points[:, cols])
            z = mean / np.sqrt(var)
            p *= 0.5 * (1.0 + np.vectorize(math.erf)(z / math.sqrt(2.0)))
        return p

    @staticmethod
    def _lengthscales(dim: int) -> np.ndarray:
        """Grid of Matérn length-scales [box units] from 0.05 to the boxes' diagonal."""
        return np.geomspace(0.05, 2.0 * math.sqrt(dim), 12)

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
            "lengths": self.lengths.tolist(),
            "improving": self._improving,
            "stalled": self._stalled,
            "centre_score": self._centre_score,
            "candidates": [p.to_dict() for p in self._candidates],
            "moved": [list(m) for m in self._moved],
            "told": list(self._told),
        }

    def _load(self, s: Mapping[str, Any]) -> None:
        self.rng = rng_from_state(s["rng"])
        self._generation = int(s["generation"])
        self._trials = int(s["trials"])
        self._records = [ProfiledRuns.from_dict(d) for d in s["records"]]
        self.best_history = [float(v) for v in s["best_history"]]
        self.events = [dict(e) for e in s["events"]]
        self.lengths = np.asarray(s["lengths"], dtype=float)
        if self.lengths.size != len(self.space.free):
            raise ValueError(f"profile learner state has {self.lengths.size} trust regions, "
                             f"the path {len(self.space.free)} free waypoints")
        self._improving = int(s["improving"])
        self._stalled = int(s["stalled"])
        self._centre_score = None if s["centre_score"] is None else float(s["centre_score"])
        self._candidates = [Path.from_dict(d) for d in s["candidates"]]
        self._moved = [[int(m) for m in ms] for ms in s["moved"]]
        self._told = [bool(t) for t in s["told"]]
