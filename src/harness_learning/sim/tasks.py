"""Checks of a task (config/tasks/*.yaml) against the simulated board, done when it is loaded.

The thesis' sub-paths (ch. 6): sub-path 1 of a bundle starts with the fingers closed on it where
it lies, near its connector block; sub-path 2 starts exactly where sub-path 1 ended (fingers
still closed, no re-grasp). A task breaking either is refused with the field and value named.
Frames: panda_link0 (the board at its configured pose). Units: m.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from harness_learning.common.quoting import quote_repr
from harness_learning.tasks import path as hl_path

from .config import BoardConfig

#: [m] farthest a first sub-path's start may lie from its bundle's axis (as it lies at rest).
START_ON_CABLE = 0.003


class TaskBoardError(ValueError):
    """A task does not fit the board; the message names the task file's field and value."""


def lying_axis(board: BoardConfig, cable: str) -> tuple[np.ndarray, np.ndarray]:
    """(a, b) [m]: the bundle's axis at rest, from its connector to its free end, straight
    along connector_yaw at its radius above the board."""
    c = board.cables[cable]
    r = 0.5 * c.diameter
    a = np.array([*c.connector_position, r])
    direction = np.array([np.cos(c.connector_yaw), np.sin(c.connector_yaw), 0.0])
    return a, a + c.length * direction


def distance_to_axis(board: BoardConfig, cable: str, point: np.ndarray) -> float:
    """[m] from point (3,) to the bundle's axis at rest."""
    a, b = lying_axis(board, cable)
    t = float(np.clip(np.dot(point - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0))
    return float(np.linalg.norm(a + t * (b - a) - point))


def check_task(task: Any, board: BoardConfig, task_named: Callable[[str], Any]) -> None:
    """Refuse `task` (a harness_learning.tasks.path.Task) that does not fit the board: unknown cable
    or clip; a first sub-path whose start is not on its bundle's axis; a second sub-path
    (initial_state "<t>_done" of a task t with the same cable) whose start is not t's end.
    task_named(name) gives the task called name (for the previous sub-path)."""
    where = f"task {task.name!r}"
    if task.cable not in board.cables:
        raise TaskBoardError(f"{where}: cable = {quote_repr(task.cable)} is not on the board "
                             f"(known: {sorted(board.cables)})")
    if task.clip not in board.clips:
        raise TaskBoardError(f"{where}: clip = {quote_repr(task.clip)} is not on the board "
                             f"(known: {sorted(board.clips)})")
    start = np.asarray(task.start, dtype=float)
    previous = _previous_sub_path(task, task_named)
    if previous is None:
        gap = distance_to_axis(board, task.cable, start)
        if gap > START_ON_CABLE:
            raise TaskBoardError(
                f"{where}: start = {list(task.start)} is {gap * 1e3:.1f} mm from cable "
                f"{task.cable!r} where it lies (at most {START_ON_CABLE * 1e3:.0f} mm): the "
                "fingers must close on the bundle")
        return
    gap = float(np.linalg.norm(start - np.asarray(previous.end, dtype=float)))
    if gap > hl_path.JOIN_TOLERANCE:
        raise TaskBoardError(
            f"{where}: start = {list(task.start)} is not where sub-path {previous.name!r} "
            f"ends ({list(previous.end)}, {gap * 1e3:.2f} mm away): sub-path 2 goes on from "
            "there with the fingers closed")


def _previous_sub_path(task: Any, task_named: Callable[[str], Any]) -> Any | None:
    """The task whose end this one continues from (its initial_state "<t>_done" with the
    same cable), or None for a first sub-path."""
    state = task.initial_state
    if state is None or not state.endswith("_done"):
        return None
    previous = task_named(state[: -len("_done")])
    return previous if previous.cable == task.cable else None
