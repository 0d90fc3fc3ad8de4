"""The ask/tell interface every learner implements (after pycma's ``cma/interfaces.py``).

The supervisor only ever sees this interface::

    learner = GeneticLearner(task.initial_path, config)
    while not learner.stop():
        for path in learner.ask():          # the candidates still to run this generation
            result = run_trial(path)        # -> TrialResult
            learner.tell([result])          # partial tells are fine
            memory.save_checkpoint(learner.state(), ...)

``ask()`` returns the candidates of the current generation that have no result yet (the same
list again until they are told), so a run can be checkpointed after every trial and resumed
in the middle of a generation. When the last candidate of a generation has been told the
learner moves to the next generation. ``state()`` is JSON-serialisable; ``from_state(state)``
rebuilds a learner whose next ``ask()`` is identical.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from harness_learning.learning.learners.config import LearnerConfig
from harness_learning.learning.scoring import (
    FAILURE_SCORE,
    saturated,
    waypoint_samples_from_length,
)
from harness_learning.tasks.path import Path

__all__ = [
    "FAILURE_KINDS", "FAILURE_SCORE", "FORCE_LIMIT_TEXT", "Learner", "LearnerResult",
    "SegmentForces", "TrialResult", "failure_kind_of", "path_fraction_at", "rng_from_state",
    "rng_state",
]

#: A trial's failure kinds: "" (no failure), a force-limit stop, a motion that ended but left
#: the cable out of the clip, any other failure (unreachable goal, timeout, sensor fault, ...).
FAILURE_KINDS = ("", "force_limit", "not_inserted", "other")
#: The words of the force recorder's stop message (execution.force_recording.ForceRecorder.add:
#: "force limit exceeded: F N > limit N"), on the robot and in the simulator alike.
FORCE_LIMIT_TEXT = "force limit exceeded"


def failure_kind_of(success: bool, insertion: bool, message: str) -> str:
    """The FAILURE_KINDS entry of a trial: "" when it moved to the end and inserted, else
    "force_limit" when its message holds FORCE_LIMIT_TEXT, "not_inserted" when the motion
    succeeded, "other" otherwise."""
    if success and insertion:
        return ""
    if FORCE_LIMIT_TEXT in message:
        return "force_limit"
    return "not_inserted" if success else "other"


def path_fraction_at(path: Path, time: float) -> float:
    """Share of the path's polyline length [0, 1] travelled after ``time`` [s] from the
    trajectory's start at the path's constant speed [m/s] (an estimate: the planner ramps the
    speed up and down, so early in the motion the arm is a little behind it)."""
    length = path.length
    if not length > 0.0 or not path.speed > 0.0:
        return 0.0
    return float(min(1.0, max(0.0, float(time) * path.speed / length)))


@dataclass(frozen=True)
class SegmentForces:
    """The force profile split by waypoint segment: segment k runs from the sample at which
    the trajectory passes point k to the one before point k + 1's (the last one to the end).

    counts (N_p − 1,) samples in each segment; mean, rms, peak (N_p − 1,) [N] the mean, root
    mean square and largest contact force of its samples (0 for an empty segment).
    """

    counts: np.ndarray
    mean: np.ndarray
    rms: np.ndarray
    peak: np.ndarray

    @classmethod
    def of(cls, forces: np.ndarray, waypoint_samples: np.ndarray) -> SegmentForces:
        """Split forces (N_r,) [N] at waypoint_samples (N_p,) (sample index of each point)."""
        forces = np.asarray(forces, dtype=float).reshape(-1)
        edges = np.clip(np.asarray(waypoint_samples, dtype=int).reshape(-1), 0, forces.size)
        edges = np.maximum.accumulate(edges)
        n = max(edges.size - 1, 0)
        stops = edges[1:].copy()
        if n:
            stops[-1] = forces.size  # the last segment holds the last point's sample
        counts, mean, rms, peak = (np.zeros(n, dtype=int), np.zeros(n), np.zeros(n), np.zeros(n))
        for k in range(n):
            seg = forces[edges[k]: stops[k]]
            counts[k] = seg.size
            if seg.size:
                mean[k], rms[k], peak[k] = seg.mean(), np.sqrt(np.mean(seg * seg)), seg.max()
        return cls(counts, mean, rms, peak)

    def to_dict(self) -> dict[str, Any]:
        return {"counts": self.counts.tolist(), "mean": self.mean.tolist(),
                "rms": self.rms.tolist(), "peak": self.peak.tolist()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SegmentForces:
        return cls(np.asarray(d["counts"], dtype=int), np.asarray(d["mean"], dtype=float),
                   np.asarray(d["rms"], dtype=float), np.asarray(d["peak"], dtype=float))


@dataclass
class TrialResult:
    """The outcome of executing one candidate path.

    success:          the motion reached the end (ExecutePath result.success).
    insertion:        the camera found the cable in the clip (False when not checked).
    forces:           (N_r,) contact-force module [N] resampled along the path; empty on failure.
    score:            S (DESIGN §8), FAILURE_SCORE when not ``ok``.
    penalties:        (N_r,) per-sample f(F_i) of the score function; empty on failure.
    waypoint_samples: (N_p,) index of the force sample at which the trajectory passes each
                      point (DESIGN §9); None: the learner estimates it from the path length.
    duration:         execution time of the path [s] (ExecutePath result.duration).
    message:          why the trial failed ("" on success).
    timing:           free-form wall-clock timings [s], e.g. {"trial": 31.2, "overhead": 0.05}.
    failure_kind:     FAILURE_KINDS entry ("" on success; None: from success, insertion and
                      message, :func:`failure_kind_of`).
    failure_time:     [s] from the trajectory's start at which the trial failed: where the
                      motion was stopped (force limit, fault) or, not inserted, its end (its
                      duration); None on success or when the cell did not say.
    failure_fraction: share [0, 1] of the path's length travelled at failure_time
                      (:func:`path_fraction_at`; None: derived from failure_time; stays None
                      when that is None).
    segments:         the force profile split by waypoint segment (:class:`SegmentForces`,
                      at waypoint_samples, else at the samples estimated from the path length);
                      None on failure (no forces). Derived from forces and waypoint_samples
                      (so not written by to_dict: a trial line's forces give it back).
    """

    path: Path
    success: bool
    insertion: bool
    forces: np.ndarray
    score: float
    penalties: np.ndarray = field(default_factory=lambda: np.zeros(0))
    waypoint_samples: np.ndarray | None = None
    duration: float = 0.0
    message: str = ""
    timing: dict[str, float] = field(default_factory=dict)
    failure_kind: str | None = None
    failure_time: float | None = None
    failure_fraction: float | None = None
    segments: SegmentForces | None = None

    def __post_init__(self) -> None:
        self.forces = np.asarray(self.forces, dtype=float).reshape(-1)
        self.penalties = np.asarray(self.penalties, dtype=float).reshape(-1)
        if self.waypoint_samples is not None:
            self.waypoint_samples = np.asarray(self.waypoint_samples, dtype=int).reshape(-1)
            if self.waypoint_samples.size != len(self.path):
                raise ValueError(f"waypoint_samples has {self.waypoint_samples.size} entries, "
                                 f"the path {len(self.path)} points")
        self.score = float(self.score)
        if self.failure_kind is None:
            self.failure_kind = failure_kind_of(self.success, self.insertion, self.message)
        if self.failure_kind not in FAILURE_KINDS:
            raise ValueError(f"failure_kind {self.failure_kind!r} unknown "
                             f"(known: {', '.join(repr(k) for k in FAILURE_KINDS)})")
        if self.failure_time is not None:
            self.failure_time = float(self.failure_time)
            if self.failure_fraction is None:
                self.failure_fraction = path_fraction_at(self.path, self.failure_time)
        if self.failure_fraction is not None:
            self.failure_fraction = float(self.failure_fraction)
        if self.segments is None and self.forces.size and len(self.path) > 1:
            samples = (self.waypoint_samples if self.waypoint_samples is not None
                       else waypoint_samples_from_length(self.path, self.forces.size))
            self.segments = SegmentForces.of(self.forces, samples)

    @property
    def ok(self) -> bool:
        """Motion succeeded and the cable was inserted: the path may breed."""
        return bool(self.success and self.insertion and self.score > FAILURE_SCORE)

    def to_dict(self, with_penalties: bool = False) -> dict[str, Any]:
        """JSON-serialisable form; penalties are omitted unless asked (they follow from the
        forces and the score kind, see harness_learning.learning.scoring.penalties)."""
        d: dict[str, Any] = {
            "path": self.path.to_dict(),
            "success": bool(self.success),
            "insertion": bool(self.insertion),
            "forces": self.forces.tolist(),
            "score": self.score,
            "waypoint_samples": (None if self.waypoint_samples is None
                                 else self.waypoint_samples.tolist()),
            "duration": float(self.duration),
            "message": self.message,
            "timing": dict(self.timing),
            "failure_kind": self.failure_kind,
            "failure_time": self.failure_time,
            "failure_fraction": self.failure_fraction,
        }
        if with_penalties:
            d["penalties"] = self.penalties.tolist()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TrialResult:
        return cls(
            path=Path.from_dict(d["path"]),
            success=bool(d["success"]),
            insertion=bool(d["insertion"]),
            forces=np.asarray(d["forces"], dtype=float),
            score=float(d["score"]),
            penalties=np.asarray(d.get("penalties", []), dtype=float),
            waypoint_samples=d.get("waypoint_samples"),
            duration=float(d.get("duration", 0.0)),
            message=str(d.get("message", "")),
            timing=dict(d.get("timing", {})),
            failure_kind=d.get("failure_kind"),  # absent in older trials.jsonl: derived
            failure_time=d.get("failure_time"),
            failure_fraction=d.get("failure_fraction"),
        )


@dataclass(frozen=True)
class LearnerResult:
    """The best path found so far: ``path``, its ``mean_score`` over ``runs`` executions,
    found in ``generation``; ``trials`` results told in total."""

    path: Path
    mean_score: float
    runs: int
    generation: int
    trials: int


class Learner(ABC):
    """Ask/tell optimiser over paths. Subclasses set ``kind`` (the name in config and state)
    and ``config`` (the LearnerConfig they were built with: budget, score_kind, ...)."""

    kind: str = ""
    config: LearnerConfig

    @abstractmethod
    def ask(self) -> list[Path]:
        """Candidates of the current generation that have no result yet, in run order."""

    @abstractmethod
    def tell(self, results: Sequence[TrialResult]) -> None:
        """Take results of candidates returned by ask() (any subset, any order). A result
        whose path is not an open candidate raises ValueError."""

    @abstractmethod
    def stop(self) -> dict[str, Any]:
        """Reasons to stop, e.g. {"budget": 240} or {"saturation": ...}; empty to go on."""

    def _open_candidate(self, candidates: Sequence[Path], outcomes: Sequence[Any],
                        result: TrialResult) -> int:
        """Index of the candidate the result is for: equal path, no outcome yet.

        Raises ValueError naming the generation and the path's positions [m] otherwise.
        """
        for j, (path, outcome) in enumerate(zip(candidates, outcomes, strict=True)):
            if outcome is None and path == result.path:
                return j
        raise ValueError(f"result for a path that is not an open candidate of generation "
                         f"{self.generation} (positions "
                         f"{result.path.positions.round(4).tolist()})")

    def _budget_and_saturation(self, trials: int, best_history: Sequence[float]) -> dict[str, Any]:
        """The stop reasons every learner shares: the trial budget and score saturation."""
        reasons: dict[str, Any] = {}
        if trials >= self.config.budget:
            reasons["budget"] = self.config.budget
        epsilon, generations = self.config.saturation_epsilon, self.config.saturation_generations
        if saturated(best_history, epsilon, generations):
            reasons["saturation"] = {"epsilon": epsilon, "generations": generations,
                                     "best": best_history[-1]}
        return reasons

    @abstractmethod
    def state(self) -> dict[str, Any]:
        """JSON-serialisable state; ``from_state(state)`` continues exactly from here."""

    @classmethod
    @abstractmethod
    def from_state(cls, state: Mapping[str, Any]) -> Learner:
        """Rebuild a learner from ``state()``."""

    @property
    @abstractmethod
    def result(self) -> LearnerResult | None:
        """Best path so far (None before any successful trial)."""

    @property
    @abstractmethod
    def generation(self) -> int:
        """Index of the current generation (0 for the first)."""

    @property
    @abstractmethod
    def trials(self) -> int:
        """Number of results told so far."""


class GenerationalLearner(Learner):
    """A learner that counts its trials (`_trials`) and generations (`_generation`) and keeps
    the best score of each finished generation (`best_history`): the stop test (budget,
    saturation) and the counters every kind here shares."""

    _trials: int
    _generation: int
    best_history: list[float]

    def stop(self) -> dict[str, Any]:
        return self._budget_and_saturation(self._trials, self.best_history)

    @property
    def generation(self) -> int:
        return self._generation

    @property
    def trials(self) -> int:
        return self._trials

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> Learner:
        """The learner of ``state()``: its kind checked (ValueError naming both), built from
        its initial path and config, the rest restored by the subclass's ``_restore``."""
        if state.get("kind") != cls.kind:
            raise ValueError(f"learner state of kind {state.get('kind')!r}, expected {cls.kind!r}")
        return cls(Path.from_dict(state["initial_path"]),  # type: ignore[call-arg]
                   LearnerConfig.from_dict(state["config"]), _restore=state)


class BestRunLearner(GenerationalLearner):
    """A generational learner whose best is its best successful single run (`_best`: path,
    score, generation; CMA-ES and random search, whose candidates are all new paths): kept by
    ``_note_best``, reported by ``result`` with runs = 1, saved by ``_best_state``."""

    _best: tuple[Path, float, int] | None

    def _note_best(self, result: TrialResult, score: float) -> None:
        """Keep `result` as the best when it succeeded with a higher score than the best."""
        if result.ok and (self._best is None or score > self._best[1]):
            self._best = (result.path, float(score), self._generation)

    @property
    def result(self) -> LearnerResult | None:
        if self._best is None:
            return None
        return LearnerResult(self._best[0], self._best[1], 1, self._best[2], self._trials)

    def _best_state(self) -> dict[str, Any] | None:
        if self._best is None:
            return None
        return {"path": self._best[0].to_dict(), "score": self._best[1],
                "generation": self._best[2]}

    @staticmethod
    def _best_from_state(b: Mapping[str, Any] | None) -> tuple[Path, float, int] | None:
        return None if b is None else (Path.from_dict(b["path"]), float(b["score"]),
                                       int(b["generation"]))


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """JSON-serialisable state of a numpy Generator (its bit generator's state)."""
    return _jsonable(rng.bit_generator.state)


def rng_from_state(state: Mapping[str, Any]) -> np.random.Generator:
    """Rebuild the Generator saved by :func:`rng_state`."""
    bit_generator = getattr(np.random, state["bit_generator"])()
    bit_generator.state = dict(state)
    return np.random.Generator(bit_generator)


def _jsonable(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.integer):
        return int(v)
    return v
