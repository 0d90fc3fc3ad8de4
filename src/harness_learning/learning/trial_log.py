"""The learning loop's per-trial bookkeeping: wall-clock laps and the two log lines.

Pure Python (no rospy) so the benchmark and the tests use exactly what the node uses.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from harness_learning.learning import scoring
from harness_learning.learning.learners.base import LearnerResult, TrialResult


class TrialClock:
    """Wall-clock laps [s] of one trial. ``lap(name, own)`` closes the lap since the last one;
    ``own`` laps are the supervisor's own work (ask, scoring, memory, markers), the others
    wait on other nodes (execution, picture, restore)."""

    def __init__(self) -> None:
        self._start = self._last = time.monotonic()
        self.laps: dict[str, float] = {}
        self.own: float = 0.0

    def lap(self, name: str, own: bool = True) -> float:
        now = time.monotonic()
        elapsed = now - self._last
        self._last = now
        self.laps[name] = self.laps.get(name, 0.0) + elapsed
        if own:
            self.own += elapsed
        return elapsed

    def absorb(self, laps: dict[str, float]) -> None:
        """Adds the laps [s] another part timed (a cell: waits on other nodes, not own time)
        and closes the time since the last lap, which they cover."""
        for name, elapsed in laps.items():
            self.laps[name] = self.laps.get(name, 0.0) + float(elapsed)
        self._last = time.monotonic()

    @property
    def total(self) -> float:
        """[s] since the clock was made."""
        return time.monotonic() - self._start


def initial_score(results: Sequence[TrialResult]) -> float | None:
    """S_1 of the improvement (5.8): the score of the first trial, the initial path."""
    return results[0].score if results else None


def best_score(best: LearnerResult | None, results: Sequence[TrialResult] = ()) -> float | None:
    """The learner's best mean score; before its first generation ends, the best score of a
    successful trial so far (None while there is none)."""
    if best is not None:
        return best.mean_score
    ok = [r.score for r in results if r.ok]
    return max(ok) if ok else None


def improvement_percent(initial: float | None, best: float | None) -> float | None:
    """100·I of (5.8) for the best score against the initial one; None when undefined
    (no score yet, or the initial path failed)."""
    if initial is None or best is None:
        return None
    if initial <= scoring.FAILURE_SCORE or best <= scoring.FAILURE_SCORE:
        return None
    if initial == 0.0 or best == 0.0:
        return None
    return 100.0 * float(scoring.improvement(np.array([initial, best]))[1])


def _fmt(value: float | None, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def trial_line(k: int, budget: int, generation: int, score: float, best: float | None,
               initial: float | None) -> str:
    """"trial 17/120 gen 3 score -171.0 best -48.2 improvement 254.5 %" (k from 1)."""
    gain = improvement_percent(initial, best)
    return (f"trial {k}/{budget} gen {generation} score {score:.1f} best {_fmt(best, '.1f')} "
            f"improvement {_fmt(gain, '.1f')} %")


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m{s:02d}s" if h else f"{m}m{s:02d}s"


def progress_line(k: int, budget: int, done_here: int, elapsed: float, clock: TrialClock) -> str:
    """Progress after trial k of `budget`: elapsed wall time [s] of this session, the mean
    trial time over its `done_here` trials, the ETA of the budget, the supervisor's own time
    in the last trial as a share of it."""
    mean = elapsed / max(done_here, 1)
    eta = mean * max(budget - k, 0)
    share = 100.0 * clock.own / clock.total if clock.total > 0 else 0.0
    return (f"progress {k}/{budget} ({100.0 * k / budget:.0f} %): elapsed {_duration(elapsed)}, "
            f"{mean:.1f} s/trial, ETA {_duration(eta)}, supervisor overhead {share:.2f} %")


def evaluation_line(records: Sequence[Any]) -> str:
    """"initial -345.1 (2/2 ok), result -140.3 (2/2 ok): |score| lowered by 59.3 %": the
    means over the successful evaluation runs (memory.TrialRecord, extra["role"])."""
    means: dict[str, float | None] = {}
    parts = []
    for role in ("initial", "result"):
        runs = [r.result for r in records if r.extra.get("role") == role]
        ok = [r.score for r in runs if r.ok]
        means[role] = float(np.mean(ok)) if ok else None
        parts.append(f"{role} {_fmt(means[role], '.1f')} ({len(ok)}/{len(runs)} ok)")
    first, last = means["initial"], means["result"]
    cut = None if first is None or last is None or first == 0.0 else 100.0 * (1.0 - last / first)
    return ", ".join(parts) + f": |score| lowered by {_fmt(cut, '.1f')} %"


def stop_line(reasons: dict[str, Any]) -> str:
    """Why learning stopped, in words: "budget of 120 trials used", "saturated: the best
    score -91.42 changed by less than 1 % of |S| over 8 generations", "shut down"; a reason
    this module does not know is given as key=value."""
    parts = []
    for key, value in reasons.items():
        if key == "budget":
            parts.append(f"budget of {value} trials used")
        elif key == "saturation" and isinstance(value, dict):
            parts.append(f"saturated: the best score {value['best']:.2f} changed by less than "
                         f"{100.0 * value['epsilon']:g} % of |S| over {value['generations']} "
                         f"generations")
        elif key == "shutdown":
            parts.append("shut down")
        else:
            parts.append(f"{key}={value}")
    return "; ".join(parts) if parts else "no reason given"
