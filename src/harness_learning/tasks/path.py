"""Tool paths and sub-path tasks (thesis 5.1.1–5.1.2, fig. 5.1–5.2).

A :class:`Path` is an ordered set of N_p TCP points joined by straight segments: a fixed
start, waypoints, a fixed end. Each point is mutable or not; a mutable point may move inside
a box of half-side ``bound`` [m] centred on its initial position (``centre``). Positions are
in ``frame`` (panda_link0) [m]; the TCP orientation (x, y, z, w) is constant along the path.

A :class:`Task` is the user's description of one sub-path (``config/tasks/<name>.yaml``, format
fixed in the contract and validated by :mod:`.task_file`). Points the user does
not impose are reconstructed by equidistant linear interpolation between the imposed ones
(:func:`reconstruct`).

Conversion to and from ``harness_learning/Path`` messages lives in
:mod:`harness_learning.ros.convert` (``tool_path_to_msg``, ``tool_path_from_msg``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path as FsPath
from typing import Any

import numpy as np
import yaml

from harness_learning.tasks.task_file import ImposedWaypoint, Vec3, validate_task

#: Largest gap [m] accepted between one sub-path's end and the next one's start.
JOIN_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Waypoint:
    """One point of a path.

    position: TCP position [m] in the path frame.
    mutable:  the learner may move it.
    bound:    half-side [m] of the mutation box around ``centre`` (0 for fixed points).
    centre:   initial position [m]; the box is centre ± bound on each axis.
    imposed:  given by the user (False: reconstructed by interpolation).
    """

    position: Vec3
    mutable: bool = False
    bound: float = 0.0
    centre: Vec3 | None = None
    imposed: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vec3(self.position, "position"))
        centre = self.position if self.centre is None else _vec3(self.centre, "centre")
        object.__setattr__(self, "centre", centre)
        if not math.isfinite(self.bound) or self.bound < 0.0:
            raise ValueError(f"waypoint bound must be a finite value >= 0 m, got {self.bound!r}")

    @property
    def lower(self) -> np.ndarray:
        """(3,) lower corner [m] of the mutation box."""
        return np.asarray(self.centre) - self.bound

    @property
    def upper(self) -> np.ndarray:
        """(3,) upper corner [m] of the mutation box."""
        return np.asarray(self.centre) + self.bound

    def to_dict(self) -> dict[str, Any]:
        return {
            "position": list(self.position),
            "mutable": self.mutable,
            "bound": self.bound,
            "centre": list(self.centre),
            "imposed": self.imposed,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Waypoint:
        return cls(
            position=tuple(d["position"]),
            mutable=bool(d["mutable"]),
            bound=float(d["bound"]),
            centre=tuple(d["centre"]),
            imposed=bool(d.get("imposed", True)),
        )


@dataclass(frozen=True)
class Path:
    """A tool path of N_p >= 2 points; ``waypoints[0]`` is the start, ``[-1]`` the end.

    Paths are immutable values: :meth:`moved` returns a new path. Two paths are equal when
    all their fields are equal (positions compared exactly).
    """

    waypoints: tuple[Waypoint, ...]
    name: str = ""
    frame: str = "panda_link0"
    orientation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    speed: float = 0.05  # [m/s]

    def __post_init__(self) -> None:
        object.__setattr__(self, "waypoints", tuple(self.waypoints))
        object.__setattr__(self, "orientation", tuple(float(v) for v in self.orientation))
        if len(self.waypoints) < 2:
            raise ValueError(f"a path needs at least 2 points, got {len(self.waypoints)}")
        for end, wp in (("start", self.waypoints[0]), ("end", self.waypoints[-1])):
            if wp.mutable:
                raise ValueError(f"the {end} of path {self.name!r} must be fixed, got mutable")

    def __len__(self) -> int:
        return len(self.waypoints)

    @property
    def positions(self) -> np.ndarray:
        """(N_p, 3) positions [m]."""
        return np.array([wp.position for wp in self.waypoints], dtype=float)

    @property
    def mutable_indices(self) -> tuple[int, ...]:
        """Indices of the mutable points, in path order."""
        return tuple(i for i, wp in enumerate(self.waypoints) if wp.mutable)

    @property
    def length(self) -> float:
        """Length [m] of the polyline."""
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())

    def moved(self, index: int, position: Sequence[float]) -> Path:
        """Return a copy with point ``index`` at ``position`` [m].

        Raises ValueError if the point is fixed or the position leaves its mutation box.
        """
        if not 0 <= index < len(self.waypoints):
            raise ValueError(f"waypoint index {index} out of range 0..{len(self) - 1}")
        wp = self.waypoints[index]
        if not wp.mutable:
            raise ValueError(f"waypoint {index} of path {self.name!r} is fixed")
        pos = np.asarray(_vec3(position, "position"))
        if np.any(pos < wp.lower - 1e-12) or np.any(pos > wp.upper + 1e-12):
            raise ValueError(
                f"position {pos.tolist()} of waypoint {index} is outside its box "
                f"{wp.lower.tolist()}..{wp.upper.tolist()} m"
            )
        wps = list(self.waypoints)
        wps[index] = replace(wp, position=tuple(pos.tolist()))
        return replace(self, waypoints=tuple(wps))

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (every field, exact floats)."""
        return {
            "name": self.name,
            "frame": self.frame,
            "orientation": list(self.orientation),
            "speed": self.speed,
            "waypoints": [wp.to_dict() for wp in self.waypoints],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Path:
        return cls(
            waypoints=tuple(Waypoint.from_dict(w) for w in d["waypoints"]),
            name=str(d["name"]),
            frame=str(d["frame"]),
            orientation=tuple(d["orientation"]),
            speed=float(d["speed"]),
        )


@dataclass(frozen=True)
class Task:
    """One sub-path to learn, as in ``config/tasks/<name>.yaml`` (see the contract)."""

    name: str
    cable: str
    clip: str
    frame: str
    orientation: tuple[float, float, float, float]  # x, y, z, w
    speed: float  # [m/s]
    n_points: int  # N_p, including start and end
    start: Vec3  # [m]
    end: Vec3  # [m]
    default_bound: float  # [m]
    reconstructed_mutable: bool
    picture_position: Vec3  # [m] TCP position out of the top camera's view
    waypoints: tuple[ImposedWaypoint, ...] = field(default_factory=tuple)
    initial_state: str | None = None

    @property
    def initial_path(self) -> Path:
        """The user's path with the non-imposed points reconstructed (thesis fig. 5.2)."""
        return reconstruct(self)

    def with_path(self, path: Path) -> Task:
        """This task with every interior point of ``path`` imposed (e.g. the learned path)."""
        if len(path) != self.n_points:
            raise ValueError(f"path has {len(path)} points, task {self.name!r} {self.n_points}")
        imposed = tuple(
            ImposedWaypoint(i, wp.position, wp.mutable, wp.bound if wp.mutable else None)
            for i, wp in enumerate(path.waypoints[1:-1], start=1)
        )
        return replace(self, start=path.waypoints[0].position,
                       end=path.waypoints[-1].position, waypoints=imposed)

    def to_dict(self) -> dict[str, Any]:
        """The task-file mapping (keys in the contract's order)."""
        wps = []
        for w in self.waypoints:
            d: dict[str, Any] = {"index": w.index, "position": list(w.position),
                                 "mutable": w.mutable}
            if w.bound is not None:
                d["bound"] = w.bound
            wps.append(d)
        return {
            "name": self.name, "cable": self.cable, "clip": self.clip, "frame": self.frame,
            "orientation": list(self.orientation), "speed": self.speed,
            "n_points": self.n_points, "start": list(self.start), "end": list(self.end),
            "default_bound": self.default_bound,
            "reconstructed_mutable": self.reconstructed_mutable,
            "waypoints": wps, "picture_position": list(self.picture_position),
            "initial_state": self.initial_state,
        }


def reconstruct(task: Task) -> Path:
    """Build the task's initial path: imposed points where given, the others equidistant on
    the straight segment between the neighbouring imposed points (thesis 5.1.2)."""
    n = task.n_points
    imposed: dict[int, ImposedWaypoint] = {w.index: w for w in task.waypoints}
    anchors = [0, *sorted(imposed), n - 1]
    anchor_pos = {0: np.asarray(task.start), n - 1: np.asarray(task.end)}
    anchor_pos.update({i: np.asarray(w.position) for i, w in imposed.items()})
    points: list[Waypoint] = []
    for i in range(n):
        if i in (0, n - 1):
            points.append(Waypoint(tuple(anchor_pos[i].tolist()), mutable=False))
        elif i in imposed:
            w = imposed[i]
            bound = (task.default_bound if w.bound is None else w.bound) if w.mutable else 0.0
            points.append(Waypoint(w.position, mutable=w.mutable, bound=bound))
        else:
            k = next(k for k in range(len(anchors) - 1) if anchors[k] < i < anchors[k + 1])
            a, b = anchors[k], anchors[k + 1]
            pos = anchor_pos[a] + (i - a) / (b - a) * (anchor_pos[b] - anchor_pos[a])
            mutable = task.reconstructed_mutable
            points.append(Waypoint(tuple(pos.tolist()), mutable=mutable,
                                   bound=task.default_bound if mutable else 0.0, imposed=False))
    return Path(tuple(points), name=task.name, frame=task.frame,
                orientation=task.orientation, speed=task.speed)


def concatenate(paths: Sequence[Path], name: str | None = None) -> Path:
    """Join a cable's sub-paths into its whole path: each end must equal the next start
    (within JOIN_TOLERANCE m); the shared point appears once. Frames and orientations must
    agree; the speed is the slowest of the sub-paths'."""
    if not paths:
        raise ValueError("concatenate needs at least one path, got none")
    first = paths[0]
    points = list(first.waypoints)
    for k, p in enumerate(paths[1:], start=1):
        if p.frame != first.frame:
            raise ValueError(f"sub-path {k} ({p.name!r}) is in frame {p.frame!r}, "
                             f"not {first.frame!r}")
        if not np.allclose(p.orientation, first.orientation, atol=1e-9):
            raise ValueError(f"sub-path {k} ({p.name!r}) has orientation {list(p.orientation)}, "
                             f"not {list(first.orientation)}")
        gap = float(np.linalg.norm(np.subtract(points[-1].position, p.waypoints[0].position)))
        if gap > JOIN_TOLERANCE:
            raise ValueError(f"sub-path {k} ({p.name!r}) starts {gap:.6f} m away from the end "
                             f"of sub-path {k - 1}")
        points.extend(p.waypoints[1:])
    return Path(tuple(points), name=name or "+".join(p.name for p in paths), frame=first.frame,
                orientation=first.orientation, speed=min(p.speed for p in paths))


# --- task files ---------------------------------------------------------------------------


def task_from_dict(d: Any, source: str = "task") -> Task:
    """Validate a task mapping (:func:`harness_learning.tasks.task_file.validate_task`); errors name
    the key and the offending value."""
    return Task(**validate_task(d, source))


def load_task(filename: str | FsPath) -> Task:
    """Read and validate a task YAML file (errors name the file, the key and the value)."""
    filename = FsPath(filename)
    with filename.open() as f:
        data = yaml.safe_load(f)
    return task_from_dict(data, source=str(filename))


def save_task(task: Task, filename: str | FsPath) -> None:
    """Write ``task`` in the task-file format (loadable by :func:`load_task`)."""
    text = yaml.safe_dump(task.to_dict(), sort_keys=False, default_flow_style=None)
    FsPath(filename).write_text(text)


def _vec3(v: Any, where: str) -> Vec3:
    arr = np.asarray(v, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{where} must be 3 finite numbers [m], got {v!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))
