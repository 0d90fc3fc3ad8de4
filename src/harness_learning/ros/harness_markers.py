"""The harness's paths as an rviz MarkerArray (/harness/harness_paths).

For every sub-path of the harness plan: its initial path (red, from its task file) and, once it
is learned, its learned path (green, ``DIR/<task>/best_path.yaml``), and a text label above its
start; all in namespace ``<task>`` (ids :data:`INITIAL_ID`, :data:`LEARNED_ID`,
:data:`LABEL_ID`), so rviz can show or hide each sub-path. The sub-paths being worked on (the
one being learned; in the final run the two of the cable being routed) are highlighted (thicker,
opaque), the others dimmed (thin, translucent); with nothing highlighted (the harness done) all
are drawn highlighted. As on /harness/paths the learned line is a little wider than the initial
one and drawn after it, so it stays visible where the two coincide. The colours are those of
/harness/paths (:mod:`harness_learning.ros.path_markers`: initial red, best/learned green).
Every message holds the whole harness after a DELETEALL, so a late or a restarted rviz sees all
of it. Positions [m] in each task's frame (panda_link0).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from harness_learning.harness import directory as harness_dir
from harness_learning.harness import plan as harness_plan
from harness_learning.ros.path_markers import GREEN, RED, line_strip

INITIAL_ID, LEARNED_ID, LABEL_ID = 0, 1, 2
HIGHLIGHT_WIDTH = 0.004  # [m] initial path's line width of the highlighted sub-paths
DIM_WIDTH = 0.0015  # [m] initial path's line width of the others
LEARNED_SCALE = 1.5  # the learned path's line this much wider (drawn after: on top)
DIM_ALPHA = 0.3  # opacity of the others' lines and labels
LABEL_HEIGHT = 0.018  # [m] text height (highlighted; dimmed: 0.7 of it)
LABEL_LIFT = 0.03  # [m] the label above the sub-path's start
HIGHLIGHT_LABEL = ColorRGBA(1.0, 1.0, 0.6, 1.0)
LABEL = ColorRGBA(0.9, 0.9, 0.9, DIM_ALPHA)


@dataclass(frozen=True)
class SubPathLines:
    """What is drawn of one sub-path: its initial path, its learned path (None while not
    learned), both (M, 3) [m] in `frame`, and its label's text."""

    name: str
    initial: np.ndarray
    learned: np.ndarray | None
    frame: str
    label: str


def _colour(base: ColorRGBA, alpha: float) -> ColorRGBA:
    return ColorRGBA(base.r, base.g, base.b, alpha)


def sub_path_markers(sub: SubPathLines, highlighted: bool) -> list[Marker]:
    """The initial path, the learned path (when there is one) and the label of `sub`."""
    width = HIGHLIGHT_WIDTH if highlighted else DIM_WIDTH
    alpha = 1.0 if highlighted else DIM_ALPHA
    markers = [line_strip(sub.initial, sub.name, INITIAL_ID, _colour(RED, alpha), width,
                          sub.frame)]
    if sub.learned is not None:
        markers.append(line_strip(sub.learned, sub.name, LEARNED_ID, _colour(GREEN, alpha),
                                  LEARNED_SCALE * width, sub.frame))
    label = Marker()
    label.header.frame_id = sub.frame
    label.ns, label.id = sub.name, LABEL_ID
    label.type, label.action = Marker.TEXT_VIEW_FACING, Marker.ADD
    start = np.asarray(sub.initial, dtype=float)[0]
    label.pose.position.x, label.pose.position.y = float(start[0]), float(start[1])
    label.pose.position.z = float(start[2]) + LABEL_LIFT
    label.pose.orientation.w = 1.0
    label.scale.z = LABEL_HEIGHT if highlighted else 0.7 * LABEL_HEIGHT
    label.color = HIGHLIGHT_LABEL if highlighted else LABEL
    label.text = sub.label
    markers.append(label)
    return markers


def harness_marker_array(subs: Sequence[SubPathLines],
                         highlight: Collection[str] = ()) -> MarkerArray:
    """A DELETEALL, then :func:`sub_path_markers` of every sub-path, the ones named in
    `highlight` highlighted (none named: all). An unknown name in `highlight` is refused."""
    names = [s.name for s in subs]
    unknown = sorted(set(highlight) - set(names))
    if unknown:
        raise ValueError(f"harness markers: highlight {unknown[0]!r} is not a sub-path "
                         f"(known: {names})")
    clear = Marker()
    clear.action = Marker.DELETEALL
    markers = [clear]
    for sub in subs:
        markers += sub_path_markers(sub, not highlight or sub.name in highlight)
    return MarkerArray(markers=markers)


def sub_path_label(index: int, name: str, learned: bool, current: bool) -> str:
    """'3 tpc1', with ' (learning)' for the one being learned, ' (learned)' once learned."""
    state = " (learning)" if current else " (learned)" if learned else ""
    return f"{index + 1} {name}{state}"


def harness_lines(plan: harness_plan.HarnessPlan, hdir: harness_dir.HarnessDir,
                  state: harness_dir.HarnessState, current: str | None = None
                  ) -> list[SubPathLines]:
    """Every sub-path of `plan` in learning order: its task's initial path and, when `state`
    has it finished, its learned path (:meth:`HarnessDir.learned_path`); `current`: the one
    being learned (its label says so)."""
    lines = []
    for sub in plan.sub_paths:
        learned = sub.name in state.finished
        lines.append(SubPathLines(
            sub.name, sub.task.initial_path.positions,
            hdir.learned_path(sub.name).positions if learned else None, sub.task.frame,
            sub_path_label(sub.index, sub.name, learned, sub.name == current)))
    return lines
