"""Carrying task paths along with a moved board (thesis 5.1.5, DESIGN §11).

The marker poses come from :mod:`harness_learning.alignment.marker`; here the board's motion between
two marker poses is computed (optionally constrained to a slide on the table) and applied to
``harness_learning.tasks.path`` tasks and paths. Frames: world = panda_link0; lengths [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path as FsPath
from typing import Any

import numpy as np
import yaml

from harness_learning.common.rotations import (
    invert_pose,
    matrix_to_quaternion,
    quaternion_to_matrix,
)

__all__ = [
    "AlignmentRecord",
    "board_shift",
    "marker_frame_points",
    "realign_path",
    "realign_task",
    "shift_parameters",
]


def board_shift(
    T_world_marker_old: np.ndarray, T_world_marker_new: np.ndarray, planar: bool = True
) -> np.ndarray:
    """The rigid motion S (4×4, world frame) that carried the board: S · T_old = T_new.

    planar: the board slides on the table (x, y and a rotation about the world z axis only);
    S is then the closest such motion — the rotation's best in-plane angle, the marker
    centre's horizontal displacement, no vertical part. This keeps the marker's small tilt
    errors (least well determined in a near-frontal view) out of the realigned path, where a
    0.2° tilt would move a point 0.3 m away by 1 mm. planar=False: the full S = T_new · T_old⁻¹.
    """
    old = np.asarray(T_world_marker_old, dtype=np.float64)
    new = np.asarray(T_world_marker_new, dtype=np.float64)
    full = new @ invert_pose(old)
    if not planar:
        return full
    yaw = _yaw(full[:3, :3])
    shift = np.eye(4)
    shift[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    shift[:2, 3] = new[:2, 3] - shift[:2, :2] @ old[:2, 3]
    return shift


def _yaw(rotation: np.ndarray) -> float:
    """[rad] the best angle about the world z axis of a 3×3 rotation (its in-plane part)."""
    return float(np.arctan2(rotation[1, 0] - rotation[0, 1], rotation[0, 0] + rotation[1, 1]))


def shift_parameters(shift: np.ndarray) -> dict[str, float]:
    """x, y, z [m] translation and yaw, tilt [deg] of a board shift (4×4) for logs and replies;
    tilt is the angle between the shifted and the original world z axis."""
    shift = np.asarray(shift, dtype=np.float64)
    m = shift[:3, :3]
    yaw = math.degrees(_yaw(m))
    tilt = float(np.degrees(np.arccos(np.clip(m[2, 2], -1.0, 1.0))))
    x, y, z = (float(v) for v in shift[:3, 3])
    return {"x": x, "y": y, "z": z, "yaw_deg": yaw, "tilt_deg": tilt}


def _moved_point(shift: np.ndarray, point: Any) -> tuple[float, float, float]:
    moved = shift[:3, :3] @ np.asarray(point, dtype=np.float64) + shift[:3, 3]
    return (float(moved[0]), float(moved[1]), float(moved[2]))


def _moved_orientation(shift: np.ndarray, quat_xyzw: Any) -> tuple[float, float, float, float]:
    x, y, z, w = matrix_to_quaternion(shift[:3, :3] @ quaternion_to_matrix(quat_xyzw))
    return (float(x), float(y), float(z), float(w))


def realign_path(path: Any, shift: np.ndarray) -> Any:
    """A ``harness_learning.tasks.path.Path`` (frame panda_link0) carried along with the board:
    every position and mutation-box centre moved by ``shift`` (4×4), the TCP orientation
    rotated with it; bounds, mutability and speed unchanged."""
    shift = np.asarray(shift, dtype=np.float64)
    waypoints = tuple(
        replace(
            wp,
            position=_moved_point(shift, wp.position),
            centre=None if wp.centre is None else _moved_point(shift, wp.centre),
        )
        for wp in path.waypoints
    )
    return replace(
        path, waypoints=waypoints, orientation=_moved_orientation(shift, path.orientation)
    )


def realign_task(task: Any, shift: np.ndarray) -> Any:
    """A ``harness_learning.tasks.path.Task`` (frame panda_link0) carried along with the board: its
    start, end and imposed waypoints moved by ``shift`` (4×4, e.g. :func:`board_shift`) and its
    TCP orientation rotated with it — P_W' = T_W^A' · (T_W^A)⁻¹ · P_W (DESIGN §11). The
    picture position is kept: it is a pose out of the top camera's view, not on the board."""
    shift = np.asarray(shift, dtype=np.float64)
    if shift.shape != (4, 4) or not np.all(np.isfinite(shift)):
        raise ValueError(f"realign_task: shift must be a finite 4×4 transform, got {shift!r}")
    waypoints = tuple(replace(w, position=_moved_point(shift, w.position)) for w in task.waypoints)
    return replace(
        task,
        start=_moved_point(shift, task.start),
        end=_moved_point(shift, task.end),
        waypoints=waypoints,
        orientation=_moved_orientation(shift, task.orientation),
    )


def _matrix(values: Any, where: str) -> np.ndarray:
    m = np.asarray(values, dtype=np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise ValueError(f"{where} must be a finite 4×4 matrix, got {values!r}")
    return m


def marker_frame_points(task: Any, T_world_marker: np.ndarray) -> dict[str, Any]:
    """The task's start, imposed waypoints and end in the marker frame, P_A = (T_W^A)⁻¹ P_W [m]."""
    inverse = invert_pose(np.asarray(T_world_marker, dtype=np.float64))

    def p(point: Any) -> list[float]:
        return [float(v) for v in inverse[:3, :3] @ np.asarray(point, float) + inverse[:3, 3]]

    return {
        "frame": "marker",
        "start": p(task.start),
        "end": p(task.end),
        "waypoints": [{"index": w.index, "position": p(w.position)} for w in task.waypoints],
    }


@dataclass
class AlignmentRecord:
    """What calibration stored with the task data (``alignment.yaml`` in the store directory).

    calibrated: T_world_marker [4×4, m] at calibration; current: the latest detected one;
    tasks: the tasks as they were at calibration (panda_link0), by name; planar: how shifts
    are computed (see :func:`board_shift`).
    """

    calibrated: np.ndarray
    current: np.ndarray
    tasks: dict[str, Any]
    planar: bool = True

    @property
    def shift(self) -> np.ndarray:
        """Board motion (4×4) from the calibrated to the current marker pose."""
        return board_shift(self.calibrated, self.current, self.planar)

    def realigned_tasks(self) -> dict[str, Any]:
        """Every task carried to where the board is now (DESIGN §11)."""
        shift = self.shift
        return {name: realign_task(task, shift) for name, task in self.tasks.items()}

    def to_dict(self) -> dict[str, Any]:
        return {
            "planar": self.planar,
            "T_world_marker_calibrated": self.calibrated.tolist(),
            "T_world_marker_current": self.current.tolist(),
            "shift": shift_parameters(self.shift),
            "tasks": {
                name: {"task": task.to_dict(), "marker_frame": marker_frame_points(
                    task, self.calibrated)}
                for name, task in self.tasks.items()
            },
        }

    def save(self, filename: str | FsPath) -> None:
        """Write atomically (a temporary file renamed over the old one)."""
        filename = FsPath(filename)
        filename.parent.mkdir(parents=True, exist_ok=True)
        tmp = filename.with_suffix(".yaml.tmp")
        tmp.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False), encoding="utf-8")
        tmp.replace(filename)

    @classmethod
    def load(cls, filename: str | FsPath) -> AlignmentRecord:
        from harness_learning.tasks.path import task_from_dict

        data = yaml.safe_load(FsPath(filename).read_text(encoding="utf-8"))
        if not isinstance(data, dict):
            raise ValueError(f"{filename}: not an alignment record")
        tasks = {
            name: task_from_dict(entry["task"], source=f"{filename}: tasks.{name}")
            for name, entry in (data.get("tasks") or {}).items()
        }
        return cls(
            calibrated=_matrix(data.get("T_world_marker_calibrated"),
                               f"{filename}: T_world_marker_calibrated"),
            current=_matrix(data.get("T_world_marker_current"),
                            f"{filename}: T_world_marker_current"),
            tasks=tasks,
            planar=bool(data.get("planar", True)),
        )
