"""The harness and its sub-path tasks generated from the board file alone.

    rosrun harness_learning plan_board BOARD.yaml --out DIR [--robot-yaml robot.yaml]

writes ``DIR/harness.yaml`` (the cables in laying order, one sub-path per clip of each route),
``DIR/camera.yaml`` (config/camera.yaml with the clip regions of the board's clips in the top
camera image, computed from their geometry and board.yaml's ``top_camera``) and
``DIR/tasks/<task>.yaml`` in the task-file format of ``config/tasks`` (readable and
editable; harness_learning.tasks.task_file): for the ``k``-th clip of cable ``c``'s route the
task ``c<k>``. Its start is the grasp on the bundle near its connector (sub-path 1) or the
previous sub-path's end (fingers still closed, ``initial_state`` the previous task's
``_done``); its imposed points are the approach above the clip and the entry into its chamfer
(fixed), its end the bundle pressed into the channel; its mutable points are the lift-off (or
the exit out of the previous clip) and the transport point before the clip on its channel
axis, and the reconstructed points between (harness_learning.board.routing gives every point
and the fingers' orientation, turned to the channel).

Every interior point is imposed in the file, and every mutable point's box (half-side
``bound`` [m]) is as large as ``Settings.max_bound`` but stays in the reachable free space:
inside the board and the learning server's workspace, above the bundle's axis on the board,
clear of every clip and connector block (by the held bundle's radius and robot.yaml's
``planner.margin``) either above or beside it, and with all eight corners reachable by IK with
the task's orientation (halved until they are; below ``Settings.min_bound`` the point is
fixed). ``default_bound`` is the task's smallest box (for points a user adds by raising
n_points).

An invalid board (harness_learning.board.layout's checks at load, routing.check_reach_and_view's)
exits 2 with the field and the value named and nothing written. Deterministic (the same board
gives the same files byte for byte); about 0.1 s for the thesis' board.
Frames: panda_link0 (the board at its configured pose). Units: m, m/s, rad.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath

import numpy as np

from harness_learning.board.fields import BoardConfigError
from harness_learning.board.layout import Board, load_board
from harness_learning.board.routes import clip_footprint, connector_footprint, polygon_distance
from harness_learning.board.routing import (
    DEFAULT_SHAPE,
    REGION_MARGIN,
    PathShape,
    PinholeCamera,
    SubPathPoints,
    TopCamera,
    check_reach_and_view,
    load_top_camera,
    reachable,
    sub_path_points,
)
from harness_learning.board.scene import clip_box
from harness_learning.robot.config import RobotConfig, load_robot_config
from harness_learning.robot.description import panda_kinematics
from harness_learning.tasks.path import Task
from harness_learning.tasks.task_file import ImposedWaypoint, validate_task
from harness_learning.vision import clip_check

INVALID_BOARD = 2  # exit status of plan_board for a board it refuses
PLAN_DIR = "board_plan"  # RUN_DIR/board_plan: the harness a learning run generated from a board
DECIMALS = 5  # positions and bounds written to 0.01 mm


@dataclass(frozen=True)
class Settings:
    """The generated tasks' settings besides their points (harness_learning.board.routing
    .PathShape): speed [m/s]; max_bound [m] the largest half-side of a mutable point's box,
    min_bound [m] below which it is fixed; picture_position [m] where the fingers wait while
    the top camera looks (out of its view); between_first, between_later: mutable points
    between the transport point and the approach in sub-path 1 and in the later ones (the
    thesis' tasks: 2 and 0, N_p 8 and 6)."""

    speed: float = 0.05
    max_bound: float = 0.02
    min_bound: float = 0.002
    picture_position: tuple[float, float, float] = (0.25, 0.45, 0.35)
    between_first: int = 2
    between_later: int = 0


DEFAULT_SETTINGS = Settings()


@dataclass(frozen=True)
class GeneratedTask:
    """A task and what its file says beside it (a comment per point)."""

    task: Task
    points: SubPathPoints
    route_length: int  # clips in its cable's route
    notes: tuple[str, ...]  # a comment for each imposed waypoint, in index order


@dataclass(frozen=True)
class GeneratedHarness:
    """The cables in laying order with their tasks' names, and every task in harness order."""

    board_file: str
    cables: tuple[tuple[str, tuple[str, ...]], ...]
    tasks: tuple[GeneratedTask, ...]
    #: (clip, (x, y, width, height) [px]) in the top camera image, REGION_MARGIN beyond the clip
    clip_regions: tuple[tuple[str, tuple[int, int, int, int]], ...] = ()

    def task(self, name: str) -> Task:
        return next(t.task for t in self.tasks if t.task.name == name)


# --- boxes in the reachable free space -------------------------------------------------------


@dataclass(frozen=True)
class FreeSpace:
    """What a mutable point's box must stay in (see the module docstring); positions [m];
    clearance [m] kept from the parts besides the held bundle's radius (the transit planner's
    margin, robot.yaml planner.margin)."""

    board: Board
    robot: RobotConfig
    kinematics: object
    clearance: float

    def largest_bound(self, point: Sequence[float], orientation: Sequence[float], floor: float,
                      clearance: float, settings: Settings) -> float:
        """[m] the largest half-side <= settings.max_bound of a box around `point` inside the
        free space (`floor` [m] its lowest TCP height, `clearance` [m] from every clip and
        connector block beside or above it) with every corner reachable; 0 when below
        settings.min_bound."""
        x, y, z = (float(v) for v in point)
        a = self.board.area
        lo, hi = self.robot.server.workspace_min, self.robot.server.workspace_max
        bound = min(settings.max_bound, x - a.x_min, a.x_max - x, y - a.y_min, a.y_max - y,
                    z - floor, x - lo[0], hi[0] - x, y - lo[1], hi[1] - y, z - lo[2], hi[2] - z)
        parts = [(clip_footprint(c), 2 * clip_box(c).half_extents[2])
                 for c in self.board.clips.values()]
        parts += [(connector_footprint(c), c.connector_size[2])
                  for c in self.board.cables.values()]
        for footprint, height in parts:
            beside = (polygon_distance(((x, y),), footprint) - clearance) / math.sqrt(2.0)
            above = z - height - clearance
            bound = min(bound, max(beside, above))
        seed = np.asarray(self.robot.arm.ready_pose, dtype=float)
        while bound >= settings.min_bound:
            corners = [(x + sx * bound, y + sy * bound, z + sz * bound)
                       for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
            if not any(reachable(self.kinematics, c, orientation, seed) for c in corners):
                return round(bound, DECIMALS)
            bound *= 0.5
        return 0.0


def _round(p: Sequence[float]) -> tuple[float, float, float]:
    return tuple(round(float(v), DECIMALS) + 0.0 for v in p)  # type: ignore[return-value]


def _task(sp: SubPathPoints, route_length: int, previous: str | None, space: FreeSpace,
          settings: Settings) -> GeneratedTask:
    """The task of one sub-path (module docstring): every interior point imposed, the
    mutable ones with the box their place allows."""
    cable = space.board.cables[sp.cable]
    floor = 0.5 * cable.diameter  # the TCP never lower than the bundle's axis on the board
    clearance = 0.5 * cable.diameter + space.clearance  # the held bundle around the TCP
    first, transport = (np.asarray(p, dtype=float) for p in sp.free)
    free = [(first, "lift-off" if sp.first else "out of the clip it leaves, low"),
            (transport, "transport, before the clip on its channel axis")]
    k = settings.between_first if sp.first else settings.between_later
    free += [(transport + (i / (k + 1)) * (np.asarray(sp.approach) - transport),
              "on to the approach") for i in range(1, k + 1)]
    waypoints: list[ImposedWaypoint] = []
    notes: list[str] = []
    for index, (point, what) in enumerate(free, start=1):
        bound = space.largest_bound(point, sp.orientation, floor, clearance, settings)
        waypoints.append(ImposedWaypoint(index, _round(point), bound > 0.0, bound or None))
        notes.append(f"{what}, mutable in a {2e3 * bound:.0f} mm box" if bound else
                     f"{what} (fixed: no free box around it)")
    for point, what in ((sp.approach, f"above {sp.clip}"),
                        (sp.entry, f"into {sp.clip}'s chamfer")):
        waypoints.append(ImposedWaypoint(len(waypoints) + 1, _round(point), False, None))
        notes.append(what)
    bounds = [w.bound for w in waypoints if w.bound]
    default_bound = min(bounds) if bounds else 0.0
    fields = validate_task({
        "name": sp.name, "cable": sp.cable, "clip": sp.clip, "frame": space.robot.arm.base_frame,
        "orientation": [round(v, 9) for v in sp.orientation], "speed": settings.speed,
        "n_points": len(waypoints) + 2, "start": list(_round(sp.start)),
        "end": list(_round(sp.end)), "default_bound": default_bound,
        "reconstructed_mutable": default_bound > 0.0,
        "waypoints": [{"index": w.index, "position": list(w.position), "mutable": w.mutable,
                       **({"bound": w.bound} if w.bound is not None else {})}
                      for w in waypoints],
        "picture_position": list(settings.picture_position),
        "initial_state": None if previous is None else f"{previous}_done",
    }, source=f"generated task {sp.name}")
    return GeneratedTask(Task(**fields), sp, route_length, tuple(notes))


def generate(board: Board, robot: RobotConfig, camera: PinholeCamera,
             shape: PathShape = DEFAULT_SHAPE, settings: Settings = DEFAULT_SETTINGS,
             board_file: str = "board.yaml") -> GeneratedHarness:
    """The harness of `board` (validated at load) after check_reach_and_view; every task in
    harness order, chained. BoardConfigError naming the field and the value."""
    check_reach_and_view(board, robot, camera, shape, settings.picture_position)
    space = FreeSpace(board, robot, panda_kinematics(robot), robot.planner.margin)
    tasks: list[GeneratedTask] = []
    previous: str | None = None
    for sp in sub_path_points(board, shape):
        tasks.append(_task(sp, len(board.cables[sp.cable].route), previous, space, settings))
        previous = sp.name
    cables = tuple((c, tuple(t.task.name for t in tasks if t.task.cable == c))
                   for c in board.cables)
    top = TopCamera.of(camera)
    regions = tuple((name, top.clip_region_px(clip)) for name, clip in board.clips.items())
    return GeneratedHarness(board_file, cables, tuple(tasks), regions)


# --- the files ---------------------------------------------------------------------------------


def _flow(v: Sequence[float]) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def task_text(g: GeneratedTask, board_file: str) -> str:
    """The task file of `g`: the format of config/tasks, a comment on every line that needs one
    (harness_learning.tasks.path.load_task reads it back to the same Task)."""
    t, sp = g.task, g.points
    k = sp.index + 1
    if sp.first:
        what = (f"from where it lies (the fingers close on it near its connector block) into "
                f"{t.clip}")
        start = "fingers closed on the bundle lying on the board"
    else:
        what = f"on from {sp.cable}{k - 1}'s end (fingers still closed, no re-grasp) into {t.clip}"
        start = f"= {sp.cable}{k - 1}'s end"
    lines = [
        f"# {t.name}: cable {t.cable}, sub-path {k} of {g.route_length}, {what}.",
        f"# Generated by plan_board from {board_file}: edit freely (the board file is not read "
        "again). The",
        "# approach above the clip and the entry into its chamfer are imposed; the others learn.",
        f"# Frame {t.frame}; positions [m].",
        f"name: {t.name}",
        f"cable: {t.cable}",
        f"clip: {t.clip}",
        f"frame: {t.frame}",
        f"orientation: {_flow(t.orientation)}  # TCP x, y, z, w: fingers down, the held stretch "
        f"along {t.clip}'s channel",
        f"speed: {t.speed!r}  # [m/s]",
        f"n_points: {t.n_points}  # N_p, start and end included",
        f"start: {_flow(t.start)}  # [m] {start}",
        f"end: {_flow(t.end)}  # [m] bundle pressed into {t.clip}'s channel",
        f"default_bound: {t.default_bound!r}  # [m] half-side of the mutation box of "
        "reconstructed points",
        f"reconstructed_mutable: {'true' if t.reconstructed_mutable else 'false'}",
        "waypoints:",
    ]
    for w, note in zip(t.waypoints, g.notes, strict=True):
        bound = f", bound: {w.bound!r}" if w.bound is not None else ""
        lines.append(f"  - {{index: {w.index}, position: {_flow(w.position)}, mutable: "
                     f"{'true' if w.mutable else 'false'}{bound}}}  # {note}")
    lines += [f"picture_position: {_flow(t.picture_position)}  # [m] fingers out of the top "
              "camera's view",
              f"initial_state: {t.initial_state or 'null'}"]
    return "\n".join(lines) + "\n"


def harness_text(h: GeneratedHarness) -> str:
    """DIR/harness.yaml: the cables in laying order, each with its sub-paths (plan.load_plan)."""
    lines = [f"# The harness of {h.board_file}, generated by plan_board: the cables in the "
             "order they are laid,",
             "# each with one sub-path per clip of its route (tasks/<task>.yaml), learned in "
             "this order.",
             "tasks_dir: tasks",
             "cables:"]
    lines += [f"  - {{cable: {c}, sub_paths: [{', '.join(names)}]}}" for c, names in h.cables]
    return "\n".join(lines) + "\n"


def camera_text(h: GeneratedHarness, base: str | FsPath | None = None) -> str:
    """DIR/camera.yaml: the camera config `base` (default config/camera.yaml) with its
    clip_regions those of the board's clips, computed from their geometry and the top camera
    (TopCamera.clip_region_px: the same boxes as the simulation's World.clip_region_px)."""
    text = FsPath(base or clip_check.DEFAULT_CONFIG).read_text()
    for cut in ("# Pixel rectangles", "clip_regions:"):  # config/camera.yaml's regions
        text = text[:text.index(cut)] if cut in text else text
    lines = [text.rstrip("\n"),
             f"# Generated by plan_board from {h.board_file}: each clip's box in the top camera",
             f"# image, {REGION_MARGIN * 1e3:.0f} mm beyond the clip along its channel (x, y of "
             "the top-left corner, width, height [px]).",
             "clip_regions:"]
    lines += [f"  {name}: {{x: {x}, y: {y}, width: {w}, height: {ht}}}"
              for name, (x, y, w, ht) in h.clip_regions]
    return "\n".join(lines) + "\n"


def plan_files(h: GeneratedHarness) -> dict[str, str]:
    """{path relative to DIR: text} of the harness: harness.yaml, camera.yaml, tasks/*.yaml."""
    files = {"harness.yaml": harness_text(h), "camera.yaml": camera_text(h)}
    files |= {f"tasks/{g.task.name}.yaml": task_text(g, h.board_file) for g in h.tasks}
    return files


def write_harness(h: GeneratedHarness, out_dir: str | FsPath) -> list[FsPath]:
    """Write DIR/harness.yaml, DIR/camera.yaml and DIR/tasks/<task>.yaml; the files written."""
    out = FsPath(out_dir)
    (out / "tasks").mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in plan_files(h).items():
        written.append(out / name)
        written[-1].write_text(text)
    return written


def changed_files(h: GeneratedHarness, out_dir: str | FsPath) -> list[FsPath]:
    """The files of DIR that exist and differ from what `h` writes (a run in DIR learns them:
    a resume must not change them)."""
    out = FsPath(out_dir)
    return [out / name for name, text in plan_files(h).items()
            if (out / name).exists() and (out / name).read_text() != text]


def plan_board(board_file: str | FsPath, robot_yaml: str | FsPath | None = None,
               shape: PathShape = DEFAULT_SHAPE, settings: Settings = DEFAULT_SETTINGS
               ) -> GeneratedHarness:
    """Read the board file (its board, cables, clips, routing and top_camera) and generate its
    harness; BoardConfigError naming the field and the value."""
    board = load_board(board_file)
    return generate(board, load_robot_config(robot_yaml), load_top_camera(board_file), shape,
                    settings, board_file=str(board_file))


def main(argv: list[str] | None = None) -> int:
    """plan_board BOARD.yaml --out DIR: 0 written, 2 an invalid board (nothing written)."""
    parser = argparse.ArgumentParser(
        prog="plan_board", description="Generate the harness (harness.yaml) and its sub-path "
        "tasks (tasks/*.yaml) from a board file.")
    parser.add_argument("board", help="the board file (as config/board.yaml)")
    parser.add_argument("--out", required=True, help="directory to write harness.yaml and "
                        "tasks/ into")
    parser.add_argument("--robot-yaml", default=None, help="robot config (default "
                        "config/robot.yaml)")
    args, _ = parser.parse_known_args(argv)  # rosrun may append __name:= arguments
    try:
        harness = plan_board(args.board, args.robot_yaml)
    except (BoardConfigError, OSError) as error:
        print(f"plan_board: {args.board}: {error}", file=sys.stderr)
        return INVALID_BOARD
    for file in write_harness(harness, args.out):
        print(file)
    return 0
