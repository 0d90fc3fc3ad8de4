"""Scores, improvement and saturation (thesis 5.1.4, 5.2.2, 6.1; DESIGN §8–10).

The force math is the C++ core's (``harness_learning.core``); this module adds the −10⁶ gate
for failed trials, the waypoint sample indices and mutation probabilities of a trial, the
improvement functions and the saturation test. Forces are contact-force modules [N]
resampled to N_r values; scores are in [N²] (squared, variance) or [N⁴] (peak_mean_variance).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from harness_learning import core
from harness_learning.tasks.path import Path

#: Score of a path whose motion failed or whose cable was not inserted (thesis Algorithm 3).
FAILURE_SCORE = -1.0e6

#: Score function names accepted in config/learner.yaml (DESIGN §8).
SCORE_KINDS = ("squared", "variance", "peak_mean_variance")


def check_kind(kind: str) -> str:
    """Return ``kind`` if it names a score function, else raise ValueError naming it."""
    if kind not in SCORE_KINDS:
        raise ValueError(f"score kind {kind!r} unknown (known: {', '.join(SCORE_KINDS)})")
    return kind


def penalties(forces: Sequence[float] | np.ndarray, kind: str) -> np.ndarray:
    """(N_r,) per-sample penalties f(F_i) of score function ``kind``."""
    return np.asarray(core.penalties(np.asarray(forces, dtype=float), check_kind(kind)))


def force_score(forces: Sequence[float] | np.ndarray, kind: str) -> float:
    """S(F) = −mean f(F_i) of score function ``kind`` (DESIGN §8)."""
    return float(core.score(np.asarray(forces, dtype=float), check_kind(kind)))


def trial_score(success: bool, inserted: bool, forces: Sequence[float] | np.ndarray,
                kind: str) -> tuple[float, np.ndarray]:
    """(score, penalties) of a trial: the force score when the motion succeeded and the cable
    is in the clip, otherwise (FAILURE_SCORE, empty) — Algorithm 3's −10⁶ gate."""
    forces = np.asarray(forces, dtype=float).reshape(-1)
    if not (success and inserted) or forces.size == 0:
        return FAILURE_SCORE, np.zeros(0)
    return force_score(forces, kind), penalties(forces, kind)


def waypoint_samples_from_times(times: Sequence[float], duration: float,
                                n_r: int) -> np.ndarray:
    """(N_p,) sample index min(⌊t_i/T·N_r⌋, N_r−1) (the equal bin holding t_i, DESIGN §7)
    for waypoint times t_i [s], duration T [s]."""
    return np.array([core.waypoint_sample_index(float(t), float(duration), int(n_r))
                     for t in times], dtype=int)


def waypoint_samples_from_length(path: Path, n_r: int) -> np.ndarray:
    """(N_p,) sample indices estimated for constant speed along the polyline: waypoint i is
    passed at the fraction (arc length to i)/(total length) of the trajectory."""
    seg = np.linalg.norm(np.diff(path.positions, axis=0), axis=1)
    total = float(seg.sum())
    frac = (np.concatenate([[0.0], np.cumsum(seg)]) / total if total > 0.0
            else np.linspace(0.0, 1.0, len(path)))
    return np.rint(frac * (n_r - 1)).astype(int)


def mutation_probabilities(path: Path, penalties_: np.ndarray,
                           waypoint_samples: np.ndarray | None = None) -> np.ndarray:
    """P_i (DESIGN §9) over ``path.mutable_indices``: W_i sums the penalties in a window of
    half-width ⌊N_r/(2N_p)⌋ around the sample where waypoint i is passed; empty penalties
    (no force feedback yet) give the uniform distribution."""
    mutable = path.mutable_indices
    if not mutable:
        raise ValueError(f"path {path.name!r} has no mutable waypoint")
    penalties_ = np.asarray(penalties_, dtype=float).reshape(-1)
    if penalties_.size == 0:
        return np.full(len(mutable), 1.0 / len(mutable))
    n_r = penalties_.size
    samples = (waypoint_samples_from_length(path, n_r) if waypoint_samples is None
               else np.asarray(waypoint_samples, dtype=int))
    centres = np.clip(samples[list(mutable)], 0, n_r - 1).astype(np.int32)
    half_width = int(core.mutation_half_width(n_r, len(path)))
    weights = np.asarray(core.mutation_weights(penalties_, centres, half_width))
    return np.asarray(core.mutation_probabilities(weights))


def improvement(scores: Sequence[float] | np.ndarray) -> np.ndarray:
    """(5.8) I_i = (|1/S_i| − |1/S_1|)/|1/S_1| against the first (initial) score: 0 for the
    initial path, > 0 when |S| is lower. Scores must be non-zero."""
    s = _nonzero(scores)
    return (np.abs(1.0 / s) - abs(1.0 / s[0])) / abs(1.0 / s[0])


def stage_improvement(scores: Sequence[float] | np.ndarray, s_ps: float,
                      i_ps: float) -> np.ndarray:
    """(6.1) I_i = 100·(|1/S_i| − |1/S_PS|)/|1/S_PS| + I_PS [%]: against the score S_PS of the
    previous stage's winning path in this stage, offset by its improvement I_PS [%]."""
    s = _nonzero(scores)
    ref = abs(1.0 / float(_nonzero([s_ps])[0]))
    return 100.0 * (np.abs(1.0 / s) - ref) / ref + float(i_ps)


def saturated(best_scores: Sequence[float], epsilon: float, generations: int) -> bool:
    """Saturation: the best mean score of the last generation improved by less than
    ``epsilon`` (relative, e.g. 0.01 = 1 % of |S|) over the last ``generations`` (G)
    generations. ``best_scores`` holds the best mean score at the end of each generation.
    False while fewer than G + 1 generations are done."""
    if generations < 1:
        raise ValueError(f"saturation generations must be >= 1, got {generations!r}")
    if epsilon < 0.0:
        raise ValueError(f"saturation epsilon must be >= 0, got {epsilon!r}")
    if len(best_scores) <= generations:
        return False
    old, new = float(best_scores[-1 - generations]), float(best_scores[-1])
    if old <= FAILURE_SCORE:
        return False
    return (new - old) < epsilon * abs(old)


def _nonzero(scores: Sequence[float] | np.ndarray) -> np.ndarray:
    s = np.asarray(scores, dtype=float).reshape(-1)
    if s.size == 0:
        raise ValueError("improvement needs at least one score, got none")
    bad = np.flatnonzero((s == 0.0) | ~np.isfinite(s))
    if bad.size:
        raise ValueError(f"score {s[bad[0]]!r} at index {int(bad[0])} must be finite and "
                         f"non-zero for the improvement 1/S")
    return s
