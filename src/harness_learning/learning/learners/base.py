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
from harness_learning.learning.scoring import FAILURE_SCORE, saturated
from harness_learning.tasks.path import Path

__all__ = [
    "FAILURE_SCORE", "Learner", "LearnerResult", "TrialResult", "rng_from_state", "rng_state",
]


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

    def __post_init__(self) -> None:
        self.forces = np.asarray(self.forces, dtype=float).reshape(-1)
        self.penalties = np.asarray(self.penalties, dtype=float).reshape(-1)
        if self.waypoint_samples is not None:
            self.waypoint_samples = np.asarray(self.waypoint_samples, dtype=int).reshape(-1)
            if self.waypoint_samples.size != len(self.path):
                raise ValueError(f"waypoint_samples has {self.waypoint_samples.size} entries, "
                                 f"the path {len(self.path)} points")
        self.score = float(self.score)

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
