"""Typed learner configuration (config/learner.yaml), validated at load."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path as FsPath
from typing import Any

import yaml

from harness_learning.learning.scoring import check_kind

LEARNER_KINDS = ("ga", "cmaes", "bo", "profile", "random")
_QUOTE = 200  # characters of a bad value quoted in an error


def _q(v: Any) -> str:
    """repr(v), at most _QUOTE characters."""
    r = repr(v)
    return r if len(r) <= _QUOTE else r[: _QUOTE - 3] + "..."


@dataclass(frozen=True)
class LearnerConfig:
    """kind: "ga", "cmaes", "bo", "profile" or "random"; population: paths per generation
    (ga, cmaes, random); elite: best
    paths kept and re-executed (ga); step [m]: largest change of one coordinate per mutation
    (ga) or initial sigma (cmaes); batch: paths per generation (bo, profile), of which at most
    ``reruns`` re-run the best paths; trust_region: initial half-side of bo's trust region
    (profile: of each waypoint's) as a share of each box's half-side (1: the whole box around
    the path); score_kind:
    DESIGN §8 name; saturation_epsilon (relative) and saturation_generations (G): stop when
    the best mean score improves less than ε·|S| over G generations; budget: largest number
    of trials; seed: of the random source."""

    kind: str = "ga"
    population: int = 8
    elite: int = 4
    step: float = 0.01
    score_kind: str = "peak_mean_variance"
    saturation_epsilon: float = 0.01
    saturation_generations: int = 8
    budget: int = 240
    seed: int = 0
    batch: int = 4
    reruns: int = 1
    trust_region: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in LEARNER_KINDS:
            raise ValueError(f"learner kind {_q(self.kind)} unknown "
                             f"(known: {', '.join(LEARNER_KINDS)})")
        for name in ("population", "elite", "saturation_generations", "budget", "seed", "batch",
                     "reruns"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int):
                raise ValueError(f"learner {name} must be an integer, got {_q(v)}")
        if self.population < 2:
            raise ValueError(f"learner population must be >= 2, got {self.population}")
        if not 1 <= self.elite < self.population:
            raise ValueError(f"learner elite must be in 1..population-1 "
                             f"({self.population - 1}), got {self.elite}")
        if self.saturation_generations < 1:
            raise ValueError(f"learner saturation_generations must be >= 1, "
                             f"got {self.saturation_generations}")
        if self.budget < 1:
            raise ValueError(f"learner budget must be >= 1 trial, got {self.budget}")
        if self.batch < 2:
            raise ValueError(f"learner batch must be >= 2, got {self.batch}")
        if not 1 <= self.reruns < self.batch:
            raise ValueError(f"learner reruns must be in 1..batch-1 ({self.batch - 1}), "
                             f"got {self.reruns}")
        for name in ("step", "saturation_epsilon", "trust_region"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"learner {name} must be a finite number, got {_q(v)}")
        if self.step <= 0.0:
            raise ValueError(f"learner step must be > 0 m, got {self.step}")
        if not 0.0 < self.trust_region <= 1.0:
            raise ValueError(f"learner trust_region must be in (0, 1] (share of a box), "
                             f"got {self.trust_region}")
        if self.saturation_epsilon < 0.0:
            raise ValueError(f"learner saturation_epsilon must be >= 0, "
                             f"got {self.saturation_epsilon}")
        check_kind(self.score_kind)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "learner config") -> LearnerConfig:
        known = [f.name for f in fields(cls)]
        if not isinstance(d, Mapping):
            raise ValueError(f"{source}: expected a mapping, got {_q(d)}")
        unknown = [k for k in d if k not in known]
        if unknown:
            raise ValueError(f"{source}: unknown key {_q(unknown[0])} "
                             f"(known: {', '.join(known)})")
        try:
            return cls(**dict(d))
        except ValueError as e:
            raise ValueError(f"{source}: {e}") from e


def load_learner_config(filename: str | FsPath, **overrides: Any) -> LearnerConfig:
    """Read config/learner.yaml; ``overrides`` (e.g. budget=40, seed=1) replace file values."""
    with FsPath(filename).open() as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, Mapping):
        raise ValueError(f"{filename}: expected a mapping, got {_q(data)}")
    data = {**data, **{k: v for k, v in overrides.items() if v is not None}}
    return LearnerConfig.from_dict(data, source=str(filename))
