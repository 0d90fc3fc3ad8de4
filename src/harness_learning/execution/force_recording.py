"""The tare and the contact-force record of one execution (DESIGN §6), against the force limit.

Wrenches [N, N·m] in the F/T sensor frame; stamps [s] on the node's clock.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from harness_learning.execution.validation import WRENCH_COMPONENTS, GoalError, nonfinite_component


def tare_bias(wrenches: np.ndarray) -> np.ndarray:
    """(6,) [N, N·m] mean of the wrenches (N, 6) taken at rest: the sensor bias.

    GoalError when none came or one has a non-finite component.
    """
    samples = np.asarray(wrenches, dtype=float).reshape(-1, 6)
    if samples.shape[0] == 0:
        raise GoalError("tare: no wrench sample came during the tare window")
    for sample in samples:
        bad = nonfinite_component(sample, WRENCH_COMPONENTS)
        if bad is not None:
            raise GoalError(f"tare: non-finite wrench {bad}")
    return samples.mean(axis=0)


EDGE_STALL = 1.5  # sample intervals: a longer wait for the first (last) sample is a stall


def _time_grid(stamps: np.ndarray, start: float | None, end: float | None) -> np.ndarray:
    """Uniform grid [s] for stamps (rising, ≥ 2) inside [start, end]: as many points as
    samples, from the first to the last, extended to start (end) at the median sample
    interval where the first (last) sample came more than EDGE_STALL intervals after (before)
    it. Within that the offset is the sampling's own resolution, not a stall."""
    step = float(np.median(np.diff(stamps)))  # [s] the stream's sample interval
    first, last, extra = float(stamps[0]), float(stamps[-1]), 0
    if start is not None and first - start > EDGE_STALL * step:
        extra += round((first - start) / step)
        first = float(start)
    if end is not None and end - last > EDGE_STALL * step:
        extra += round((end - last) / step)
        last = float(end)
    return np.linspace(first, last, stamps.size + extra)


class ForceRecorder:
    """Contact-force samples of one execution (DESIGN §6), checked against the force limit.

    bias (6,) [N, N·m]: the tare, subtracted from every wrench before the contact force
    (None: zero). Not thread-safe by itself: the server calls it under its own lock.
    """

    def __init__(self, d_sc: float, force_limit: float, core: Any,
                 bias: np.ndarray | None = None) -> None:
        self._d_sc = d_sc
        self._limit = force_limit
        self._core = core
        self._forces: list[float] = []
        self._stamps: list[float] = []
        self.bias = np.zeros(6) if bias is None else np.asarray(bias, dtype=float).reshape(6)
        self.latest = 0.0  # [N] last contact force

    def add(self, wrench: np.ndarray, stamp: float | None = None) -> str | None:
        """Records one wrench (6,) [N, N·m] in the sensor frame, minus the bias, measured at
        stamp [s] (None: unknown).

        Returns the failure text when a component is not finite (the sample is not recorded)
        or the contact force exceeds the limit, else None.
        """
        wrench = np.asarray(wrench, dtype=float)
        bad = nonfinite_component(wrench, WRENCH_COMPONENTS)
        if bad is not None:
            return f"non-finite wrench: {bad}"
        force = float(self._core.contact_force(wrench - self.bias, self._d_sc))
        self._forces.append(force)
        self._stamps.append(math.nan if stamp is None else float(stamp))
        self.latest = force
        if force > self._limit:
            return f"force limit exceeded: {force:.1f} N > {self._limit:.1f} N"
        return None

    def __len__(self) -> int:
        return len(self._forces)

    @property
    def forces(self) -> np.ndarray:
        """(N_s,) [N] the contact forces recorded so far, one per wrench sample (the sim
        runner's raw forces)."""
        return np.asarray(self._forces, dtype=float)

    def resampled(self, n_r: int, start: float | None = None,
                  end: float | None = None) -> np.ndarray:
        """(n_r,) [N] the recorded forces resampled (DESIGN §7); GoalError when none came.

        start, end [s]: only the samples stamped within [start, end] (the motion itself, not
        the wait before it or the rest after it). When every sample has a stamp, the forces
        are first put on a uniform time grid (linear interpolation), so a stream with gaps or
        jitter is binned by time, as DESIGN §7 assumes of the sensor. The grid runs from the
        first sample to the last, unless the stream stalled at an edge of [start, end] (no
        sample within EDGE_STALL sample intervals of it): then it runs to that edge, bridged
        to the sample just outside (held where none came), so the motion keeps its time axis
        (the waypoint bins'), not one stretched over the samples that came.
        """
        forces = np.asarray(self._forces, dtype=float)
        stamps = np.asarray(self._stamps, dtype=float)
        lo = -math.inf if start is None else start
        hi = math.inf if end is None else end
        window = (np.arange(stamps.size) if start is None and end is None
                  else np.flatnonzero((stamps >= lo) & (stamps <= hi)))
        if window.size == 0:
            raise GoalError("no wrench sample was received while moving")
        around = slice(max(int(window[0]) - 1, 0), int(window[-1]) + 2)  # and one either side
        timed = np.all(np.isfinite(stamps[around])) and np.all(np.diff(stamps[around]) > 0.0)
        if window.size > 1 and timed:
            grid = _time_grid(stamps[window], start, end)
            forces = np.interp(grid, stamps[around], forces[around])
        else:
            forces = forces[window]
        return np.asarray(self._core.resample_forces(forces, n_r), dtype=float)
