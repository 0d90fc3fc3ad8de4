"""board_check: a board's generated tasks run in the simulation, without ROS.

    rosrun harness_learning board_check BOARD.yaml [--json OUT] [--tasks-out DIR] [--no-camera]

Generates the harness of BOARD.yaml (harness_learning.harness.generation, as plan_board does),
then, in one simulated world of that board:

1. every sub-path's initial path in harness order, each from the state the earlier ones leave
   (Runner's chain: a later sub-path of a cable from the previous one's ``_done`` state, the
   fingers still closed; a new cable's sub-path 1 with the fingers let go and closed on its
   bundle at its start). After each path the bundle is released and left to settle
   (world_cell.SETTLE_TIME) and checked: ``inserted`` is the world's truth
   (World.cable_in_clip), ``camera_inserted`` the top camera's check (harness_learning.vision
   .clip_check with config/camera.yaml's thresholds) of the frame with the fingers at the
   task's picture position against the static frame of the sub-path's start state taken the
   same way, in the region World.clip_region_px gives (25 mm beyond the clip along its
   channel); ``peak, mean, variance`` [N, N, N²] of the resampled contact force and its
   ``score`` (config/learner.yaml's score_kind); ``earlier_kept`` whether every insertion
   before it still holds;
2. the final run: from the harness start, each cable's sub-paths joined (harness.plan
   .join_sub_paths: one path for a route whose clips keep the fingers' orientation) and
   executed, the bundle released and settled, the next cable grasped at its start; then
   ``final_run: {cable: {clip: inserted}}`` of every cable's clips (the world's truth).

Prints a table and (``--json``) writes it. Exit 0 only when every sub-path and every final
insertion was confirmed (world and camera); 1 otherwise; 2 with the reason and nothing run for
an invalid board. Sub-path k's sensor noise is that of seed k; the final run's cable k of
seed 1000 + k: the same board gives the same table.
Frames: panda_link0. Units: m, N, s.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from harness_learning.board.fields import BoardConfigError
from harness_learning.harness import generation
from harness_learning.harness.plan import join_sub_paths
from harness_learning.learning.learners import load_learner_config
from harness_learning.learning.scoring import FAILURE_SCORE, force_score
from harness_learning.robot.config import load_robot_config
from harness_learning.sim.offline.world_cell import SETTLE_TIME
from harness_learning.vision import clip_check

PACKAGE_ROOT = FsPath(__file__).resolve().parents[4]
LEARNER_YAML = PACKAGE_ROOT / "config" / "learner.yaml"
REGION_MARGIN = 0.025  # [m] the camera regions' reach beyond a clip (config/camera.yaml's)
PICTURE_LIFT = 0.06  # [m] straight up from the release before moving to the picture position
PATH_SETTLE = 0.2  # [s] holding a path's last point before the release (Runner.run_task's)
FINAL_SEED = 1000  # the final run's cable k: sensor noise seed FINAL_SEED + k
INVALID_BOARD = generation.INVALID_BOARD


@dataclass(frozen=True)
class SubPathCheck:
    """One sub-path's row: inserted (world), camera_inserted (None: not looked), forces [N]."""

    task: str
    cable: str
    clip: str
    success: bool
    inserted: bool
    camera_inserted: bool | None
    peak: float
    mean: float
    variance: float
    score: float
    message: str = ""
    earlier_kept: bool = True  # every insertion made before it still holds (the world's truth)


def _picture(runner: Any, task: Any) -> np.ndarray:
    """The top frame with the fingers released, lifted and at the task's picture position."""
    world = runner.world
    if world.grasped is not None:
        world.release()
    up = runner.tcp_position() + np.array([0.0, 0.0, PICTURE_LIFT])
    runner.move_free(np.array([up, task.picture_position]), task.orientation)
    return world.render_top()


def _settle(world: Any) -> None:
    world.step(world.joint_positions, n=max(1, round(SETTLE_TIME / world.dt)))


class BoardCheck:
    """The checks of one board file (module docstring); `run` fills `rows` and `final_run`."""

    def __init__(self, board_file: str | FsPath, tasks_dir: str | FsPath,
                 robot_yaml: str | FsPath | None = None, camera: bool = True) -> None:
        from harness_learning.sim import World, load_board_config
        from harness_learning.sim.runner import Runner

        self.board_file = str(board_file)
        self.robot = load_robot_config(robot_yaml)
        self.harness = generation.plan_board(board_file, robot_yaml)  # BoardConfigError
        board = load_board_config(board_file)
        generation.write_harness(self.harness, tasks_dir)
        self.names = [g.task.name for g in self.harness.tasks]
        self.world = World(board, robot=self.robot, seed=0, noise=True)
        self.runner = Runner(self.world, robot=self.robot, tasks_dir=FsPath(tasks_dir) / "tasks",
                             task_order=self.names)
        self.camera = camera
        self.vision = clip_check.load_camera_config()
        self.score_kind = load_learner_config(LEARNER_YAML).score_kind
        self.rows: list[SubPathCheck] = []
        self.final_run: dict[str, dict[str, bool]] = {}
        self.final_messages: list[str] = []

    def _camera_sees(self, static: np.ndarray, dynamic: np.ndarray, clip: str) -> bool:
        v = self.vision
        mask = clip_check.binarize(static, dynamic, v.threshold, v.blur_kernel, v.blur_sigma)
        region = self.world.clip_region_px(clip, margin=REGION_MARGIN)
        return clip_check.insertion_detected(mask, region, v.opening_kernel,
                                             v.min_blob_area).inserted

    def check_sub_path(self, k: int, name: str) -> SubPathCheck:
        """Sub-path `name` (the k-th) from the state the earlier ones leave."""
        runner, world = self.runner, self.world
        task = runner.task(name)
        runner.prepare(name)
        static = _picture(runner, task) if self.camera else None
        result = runner.run_task(name, settle=PATH_SETTLE, noise_seed=k)
        if not result.success:
            return SubPathCheck(name, task.cable, task.clip, False, False, None, 0.0, 0.0, 0.0,
                                FAILURE_SCORE, result.message)
        world.release()
        _settle(world)
        inserted = bool(world.cable_in_clip(task.cable, task.clip))
        seen = (self._camera_sees(static, _picture(runner, task), task.clip)
                if static is not None else None)
        f = np.asarray(result.forces, dtype=float)
        lost = [f"{r.cable}/{r.clip}" for r in self.rows
                if r.inserted and not world.cable_in_clip(r.cable, r.clip)]
        return SubPathCheck(name, task.cable, task.clip, True, inserted, seen, float(f.max()),
                            float(f.mean()), float(f.var()), force_score(f, self.score_kind),
                            f"lost {', '.join(lost)}" if lost else "", not lost)

    def run(self) -> None:
        """Every sub-path in harness order (stopping at the first whose path fails: the later
        ones start from its end), then the final run."""
        for k, name in enumerate(self.names):
            row = self.check_sub_path(k, name)
            self.rows.append(row)
            print(format_row(row), flush=True)
            if not row.success:
                break
        self.run_final()

    def run_final(self) -> None:
        """Each cable's sub-paths joined and executed, cable after cable, from the harness
        start; then every cable's clips checked."""
        runner, world = self.runner, self.world
        for k, (cable, names) in enumerate(self.harness.cables):
            if k == 0:
                runner.prepare(names[0])
            else:
                runner.approach_and_grasp(runner.task(names[0]))
            pieces = join_sub_paths([runner.task(n).initial_path for n in names], cable)
            for j, path in enumerate(pieces):
                result = runner.execute(path.positions, path.orientation, path.speed,
                                        settle=PATH_SETTLE, noise_seed=FINAL_SEED + k + 100 * j)
                if not result.success:
                    self.final_messages.append(f"{path.name}: {result.message}")
                    break
            world.release()
            _settle(world)
        for cable, names in self.harness.cables:
            self.final_run[cable] = {runner.task(n).clip: bool(world.cable_in_clip(
                cable, runner.task(n).clip)) for n in names}

    @property
    def passed(self) -> bool:
        """Every sub-path checked, inserted and seen, and every final insertion."""
        return (len(self.rows) == len(self.names)
                and all(r.inserted and r.camera_inserted is not False and r.earlier_kept
                        for r in self.rows)
                and all(all(c.values()) for c in self.final_run.values())
                and not self.final_messages)

    def to_dict(self) -> dict[str, Any]:
        return {"board": self.board_file, "sub_paths": [asdict(r) for r in self.rows],
                "not_run": self.names[len(self.rows):], "final_run": self.final_run,
                "final_run_failures": self.final_messages, "passed": self.passed}


HEADER = (f"{'task':<8} {'cable':<6} {'clip':<8} {'inserted':<9} {'camera':<7} {'kept':<6}"
          f"{'peak N':>7} {'mean N':>7} {'var N²':>7} {'score':>9}")


def format_row(r: SubPathCheck) -> str:
    camera = "-" if r.camera_inserted is None else str(r.camera_inserted)
    line = (f"{r.task:<8} {r.cable:<6} {r.clip:<8} {r.inserted!s:<9} {camera:<7} "
            f"{r.earlier_kept!s:<6}{r.peak:7.2f} {r.mean:7.2f} {r.variance:7.2f} {r.score:9.1f}")
    return line + (f"  ({r.message})" if r.message else "")


def main(argv: list[str] | None = None) -> int:
    """board_check BOARD.yaml [--json OUT]: 0 all inserted, 1 not, 2 an invalid board."""
    parser = argparse.ArgumentParser(
        prog="board_check", description="Generate a board's harness and tasks and run them in "
        "the simulation: every sub-path's insertion, then the final run.")
    parser.add_argument("board", help="the board file (as config/board.yaml)")
    parser.add_argument("--json", default=None, help="write the table to this file")
    parser.add_argument("--tasks-out", default=None, help="keep the generated harness.yaml "
                        "and tasks/ here (default: a temporary directory)")
    parser.add_argument("--robot-yaml", default=None, help="robot config (default "
                        "config/robot.yaml)")
    parser.add_argument("--no-camera", action="store_true", help="skip the top camera's "
                        "check (no rendering)")
    args, _ = parser.parse_known_args(argv)
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="board_check_") as tmp:
        try:
            check = BoardCheck(args.board, args.tasks_out or tmp, args.robot_yaml,
                               camera=not args.no_camera)
        except (BoardConfigError, OSError) as error:
            print(f"board_check: {args.board}: {error}", file=sys.stderr)
            return INVALID_BOARD
        print(f"board_check: {args.board}: {len(check.names)} sub-paths "
              f"{check.names}", flush=True)
        print(HEADER, flush=True)
        check.run()
    out = check.to_dict()
    out["wall_time"] = time.monotonic() - started
    print(f"final_run: {json.dumps(check.final_run)}"
          + (f" (failed: {'; '.join(check.final_messages)})" if check.final_messages else ""))
    print(f"board_check: {'passed' if check.passed else 'NOT passed'} in "
          f"{out['wall_time']:.0f} s", flush=True)
    if args.json:
        FsPath(args.json).write_text(json.dumps(out, indent=1, allow_nan=False,
                                                default=float) + "\n")
    return 0 if check.passed else 1
