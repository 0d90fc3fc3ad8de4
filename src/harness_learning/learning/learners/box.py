"""Box coordinates of a path's free waypoints, shared by the learners that search a vector space.

A free waypoint is a mutable one with a bound > 0. Its coordinates are z = (p − centre)/bound
∈ [−1, 1] per axis; z (3·n_free,) lists the free waypoints in path order. Fixed points (and
mutable ones with a zero bound) are never moved, and every path built from z lies in its
boxes (z is clipped to [−1, 1]).
"""

from __future__ import annotations

import numpy as np

from harness_learning.tasks.path import Path


class BoxSpace:
    """``BoxSpace(initial_path)``: z ↔ path around ``initial_path`` (whose boxes it uses)."""

    def __init__(self, initial_path: Path) -> None:
        self.initial_path = initial_path
        self.free = [i for i in initial_path.mutable_indices
                     if initial_path.waypoints[i].bound > 0.0]
        if not self.free:
            raise ValueError(f"path {initial_path.name!r} has no mutable waypoint with a "
                             f"bound > 0 to learn")
        self.bounds = np.array([initial_path.waypoints[i].bound for i in self.free])

    @property
    def dim(self) -> int:
        return 3 * len(self.free)

    def z(self, path: Path) -> np.ndarray:
        """(3·n_free,) the free waypoints of ``path`` in box coordinates, clipped to [−1, 1]."""
        z = [(np.asarray(path.waypoints[i].position) - np.asarray(path.waypoints[i].centre))
             / path.waypoints[i].bound for i in self.free]
        return np.clip(np.concatenate(z), -1.0, 1.0)

    def path(self, z: np.ndarray) -> Path:
        """The initial path with its free waypoints at box coordinates z (clipped to the box)."""
        path = self.initial_path
        for k, i in enumerate(self.free):
            wp = self.initial_path.waypoints[i]
            pos = np.clip(np.asarray(wp.centre) + wp.bound * np.asarray(z[3 * k: 3 * k + 3]),
                          wp.lower, wp.upper)
            path = path.moved(i, pos)
        return path
