"""The task-file format (``config/tasks/<name>.yaml``, fixed in the contract), validated.

:func:`validate_task` checks a parsed task mapping and returns the fields of
:class:`harness_learning.tasks.path.Task` (which builds itself from them in ``task_from_dict``);
:class:`ImposedWaypoint` is one user-imposed waypoint. Positions [m] in the task's frame
(panda_link0), orientation a unit quaternion (x, y, z, w), speed [m/s], bounds [m]. Errors name
the source, the key and the value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class ImposedWaypoint:
    """A waypoint the user imposes in a task file: index in 1..n_points-2."""

    index: int
    position: Vec3
    mutable: bool
    bound: float | None = None  # [m]; None: the task's default_bound


_TASK_KEYS = ("name", "cable", "clip", "frame", "orientation", "speed", "n_points", "start",
              "end", "default_bound", "reconstructed_mutable", "waypoints", "picture_position",
              "initial_state")
_OPTIONAL = {"waypoints": [], "initial_state": None}
_WAYPOINT_KEYS = ("index", "position", "mutable", "bound")


def validate_task(d: Any, source: str = "task") -> dict[str, Any]:
    """The fields of a task mapping (the keys of ``harness_learning.tasks.path.Task``), validated;
    errors name the source, the key and the offending value."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{source}: expected a mapping, got {type(d).__name__}")
    unknown = [k for k in d if k not in _TASK_KEYS]
    if unknown:
        raise ValueError(f"{source}: unknown key {unknown[0]!r} (known: {', '.join(_TASK_KEYS)})")
    missing = [k for k in _TASK_KEYS if k not in d and k not in _OPTIONAL]
    if missing:
        raise ValueError(f"{source}: missing key {missing[0]!r}")
    g = {**_OPTIONAL, **d}
    n = g["n_points"]
    if isinstance(n, bool) or not isinstance(n, int) or n < 3:
        raise ValueError(f"{source}: n_points must be an integer >= 3 (start, end and at "
                         f"least one waypoint), got {n!r}")
    orientation = _vector(g["orientation"], 4, f"{source}: orientation")
    norm = math.sqrt(sum(v * v for v in orientation))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"{source}: orientation must be a unit quaternion, got "
                         f"{list(orientation)} (norm {norm:.4f})")
    speed = _number(g["speed"], f"{source}: speed")
    if speed <= 0.0:
        raise ValueError(f"{source}: speed must be > 0 m/s, got {speed!r}")
    default_bound = _number(g["default_bound"], f"{source}: default_bound")
    if default_bound < 0.0:
        raise ValueError(f"{source}: default_bound must be >= 0 m, got {default_bound!r}")
    for key in ("name", "cable", "clip", "frame"):
        if not isinstance(g[key], str) or not g[key]:
            raise ValueError(f"{source}: {key} must be a non-empty string, got {g[key]!r}")
    if not isinstance(g["reconstructed_mutable"], bool):
        raise ValueError(f"{source}: reconstructed_mutable must be true or false, "
                         f"got {g['reconstructed_mutable']!r}")
    if g["initial_state"] is not None and not isinstance(g["initial_state"], str):
        raise ValueError(f"{source}: initial_state must be a name or null, "
                         f"got {g['initial_state']!r}")
    if not isinstance(g["waypoints"], list):
        raise ValueError(f"{source}: waypoints must be a list, got {g['waypoints']!r}")
    waypoints: list[ImposedWaypoint] = []
    for k, w in enumerate(g["waypoints"]):
        waypoints.append(_waypoint(w, n, f"{source}: waypoints[{k}]"))
    seen: dict[int, int] = {}
    for k, w in enumerate(waypoints):
        if w.index in seen:
            raise ValueError(f"{source}: waypoints[{k}].index {w.index} repeats "
                             f"waypoints[{seen[w.index]}].index")
        seen[w.index] = k
    return {
        "name": g["name"], "cable": g["cable"], "clip": g["clip"], "frame": g["frame"],
        "orientation": orientation, "speed": speed, "n_points": n,
        "start": _vector(g["start"], 3, f"{source}: start"),
        "end": _vector(g["end"], 3, f"{source}: end"),
        "default_bound": default_bound, "reconstructed_mutable": g["reconstructed_mutable"],
        "picture_position": _vector(g["picture_position"], 3, f"{source}: picture_position"),
        "waypoints": tuple(sorted(waypoints, key=lambda w: w.index)),
        "initial_state": g["initial_state"],
    }


def _waypoint(w: Any, n: int, where: str) -> ImposedWaypoint:
    if not isinstance(w, Mapping):
        raise ValueError(f"{where}: expected a mapping, got {w!r}")
    unknown = [k for k in w if k not in _WAYPOINT_KEYS]
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r} "
                         f"(known: {', '.join(_WAYPOINT_KEYS)})")
    for key in ("index", "position", "mutable"):
        if key not in w:
            raise ValueError(f"{where}: missing key {key!r}")
    index, mutable = w["index"], w["mutable"]
    if isinstance(index, bool) or not isinstance(index, int):
        raise ValueError(f"{where}.index must be an integer, got {index!r}")
    if not isinstance(mutable, bool):
        raise ValueError(f"{where}.mutable must be true or false, got {mutable!r}")
    if index in (0, n - 1):
        what = "start" if index == 0 else "end"
        raise ValueError(f"{where}.index {index} is the {what}, which is fixed: imposed "
                         f"waypoints have index in 1..{n - 2}")
    if not 1 <= index <= n - 2:
        raise ValueError(f"{where}.index {index} out of range 1..{n - 2} (n_points {n})")
    bound = None
    if "bound" in w:
        bound = _number(w["bound"], f"{where}.bound")
        if bound < 0.0:
            raise ValueError(f"{where}.bound must be >= 0 m, got {bound!r}")
    return ImposedWaypoint(index, _vector(w["position"], 3, f"{where}.position"), mutable, bound)


def _number(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{where} must be a finite number, got {v!r}")
    return float(v)


def _vector(v: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(v, list | tuple) or len(v) != n:
        raise ValueError(f"{where} must be a list of {n} numbers, got {v!r}")
    return tuple(_number(x, f"{where}[{i}]") for i, x in enumerate(v))
