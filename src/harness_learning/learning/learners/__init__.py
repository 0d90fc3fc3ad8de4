"""Ask/tell learners over paths (DESIGN "The learning loop").

``make_learner(initial_path, config)`` builds the learner named by ``config.kind``;
``from_state(state)`` rebuilds any learner from its ``state()``. The supervisor only uses the
:class:`~harness_learning.learning.learners.base.Learner` interface.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from harness_learning.learning.learners.base import Learner, LearnerResult, TrialResult
from harness_learning.learning.learners.bo import TrustRegionLearner
from harness_learning.learning.learners.config import LearnerConfig, load_learner_config
from harness_learning.learning.learners.ga import GeneticLearner
from harness_learning.learning.learners.profile import ProfileLearner
from harness_learning.learning.learners.random_search import RandomSearchLearner
from harness_learning.tasks.path import Path

__all__ = [
    "GeneticLearner", "Learner", "LearnerConfig", "LearnerResult", "ProfileLearner",
    "RandomSearchLearner", "TrialResult", "TrustRegionLearner",
    "from_state", "load_learner_config", "make_learner",
]


def _kinds() -> dict[str, type[Learner]]:
    kinds: dict[str, type[Learner]] = {"ga": GeneticLearner}
    from harness_learning.learning.learners.cmaes import CmaesLearner

    kinds["cmaes"] = CmaesLearner
    kinds["bo"] = TrustRegionLearner
    kinds["profile"] = ProfileLearner
    kinds["random"] = RandomSearchLearner
    return kinds


def make_learner(initial_path: Path, config: LearnerConfig) -> Learner:
    """A fresh learner of kind ``config.kind`` starting from ``initial_path``."""
    return _kinds()[config.kind](initial_path, config)


def from_state(state: Mapping[str, Any]) -> Learner:
    """The learner saved as ``state`` (its "kind" selects the class)."""
    kinds = _kinds()
    kind = state.get("kind")
    if kind not in kinds:
        raise ValueError(f"learner state of unknown kind {kind!r} (known: {', '.join(kinds)})")
    return kinds[kind].from_state(state)
