"""Transit planner benchmark: planning time and success over random start/goal pairs.

Three sets of collision-free pairs in the board scene (config/board.yaml, planner settings of
config/robot.yaml `planner:`), side by side in one run:
  joint space    - configurations drawn uniformly within the joint limits;
  over board     - TCP poses over the board (fingers down, random yaw, 2-25 cm above the table)
                   solved by IK, i.e. the transits the supervisor asks for;
  across object  - TCP poses on opposite sides of one board object (a clip or a connector
                   block, chosen at random): each end 3-12 cm from the object's centre, the
                   goal's direction within ±0.5 rad of opposite the start's, from 5 mm above
                   the table to 4 cm above the object's top, fingers down, random yaw at each
                   end. Most of their straight joint-space segments hit the object, so the
                   planner has to plan (the other two sets are mostly direct: their straight
                   segment is already free). The run prints the share of direct pairs; the set
                   is meant to stay below DIRECT_LIMIT.
Every returned path is re-checked densely (clearance sampled every 0.002 rad) against the margin.
Per set: success, planning time (all pairs; and the planned ones alone, i.e. not direct), the
share of direct pairs, path vertices, and the path clearance (median over the paths of each
path's minimum, and the worst path's).
Run: python bench/plan_bench.py [--pairs 200] [--seed 0] [--quick]
"""

from __future__ import annotations

import argparse
import itertools
import math
import time
from dataclasses import dataclass

import numpy as np

from harness_learning.board import scene
from harness_learning.board.layout import Board, load_board
from harness_learning.robot.config import default_robot_config
from harness_learning.robot.description import panda_kinematics, urdf_xml
from harness_learning.robot.transit import make_planner

QUICK_PAIRS = 20  # pairs per set with --quick
ACROSS_RADIUS = (0.03, 0.12)  # [m] TCP distance from the object's centre, in the table plane
ACROSS_SPREAD = 0.5  # [rad] the goal's direction: opposite the start's, within ± this
ACROSS_LOW = 0.005  # [m] lowest TCP height above the table
ACROSS_ABOVE_TOP = 0.04  # [m] highest TCP height above the object's top
DIRECT_LIMIT = 0.5  # the across-object set is to have fewer direct pairs than this share
Pairs = list[tuple[np.ndarray, np.ndarray]]


def dense_clearance(model, path: np.ndarray, step: float = 0.002) -> float:
    """Smallest clearance [m] sampled every `step` [rad] (joint-space norm) along path."""
    best = model.clearance(path[0])
    for a, b in itertools.pairwise(path):
        n = max(1, math.ceil(np.linalg.norm(b - a) / step))
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            best = min(best, model.clearance(a + s * (b - a)))
    return best


def fingers_down(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """(4, 4) TCP pose in panda_link0 at (x, y, z) [m], fingers pointing down, turned by yaw
    [rad] about z."""
    t = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    t[:3, :3] = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])
    t[:3, 3] = [x, y, z]
    return t


def valid_ik(planner, kin, pose: np.ndarray) -> np.ndarray | None:
    """Joints [rad] of `pose` solved from the rest posture, None when out of reach or not
    collision-free."""
    try:
        q = kin.inverse(pose, np.asarray(kin.rest_posture))
    except ValueError:
        return None
    return q if planner.is_valid(q) else None


def joint_space_pairs(planner, model, rng, count: int) -> Pairs:
    lo, hi = np.asarray(model.lower), np.asarray(model.upper)
    valid: list[np.ndarray] = []
    while len(valid) < 2 * count:
        q = lo + rng.random(7) * (hi - lo)
        if planner.is_valid(q):
            valid.append(q)
    return [(valid[2 * i], valid[2 * i + 1]) for i in range(count)]


def over_board_pairs(planner, kin, board: Board, rng, count: int) -> Pairs:
    a = board.area
    valid: list[np.ndarray] = []
    while len(valid) < 2 * count:
        yaw = rng.uniform(-math.pi / 2, math.pi / 2)
        q = valid_ik(planner, kin, fingers_down(rng.uniform(a.x_min, a.x_max),
                                                rng.uniform(a.y_min, a.y_max),
                                                rng.uniform(0.02, 0.25), yaw))
        if q is not None:
            valid.append(q)
    return [(valid[2 * i], valid[2 * i + 1]) for i in range(count)]


def across_object_pairs(planner, kin, board: Board, rng, count: int) -> tuple[Pairs, int]:
    """`count` pairs on opposite sides of a board object (module docstring) and how many
    pairs were drawn to find them (an end out of reach or in collision rejects the pair)."""
    objects = [b for b in scene.scene_boxes(board) if b.name != "table"]
    pairs: Pairs = []
    drawn = 0
    while len(pairs) < count:
        drawn += 1
        box = objects[rng.integers(len(objects))]
        top = 2.0 * box.half_extents[2]  # [m] the box stands on the table
        start_dir = rng.uniform(0.0, 2.0 * math.pi)
        ends = []
        for direction in (start_dir, start_dir + math.pi + rng.uniform(-ACROSS_SPREAD,
                                                                        ACROSS_SPREAD)):
            r = rng.uniform(*ACROSS_RADIUS)
            ends.append(valid_ik(planner, kin, fingers_down(
                box.centre[0] + r * math.cos(direction), box.centre[1] + r * math.sin(direction),
                rng.uniform(ACROSS_LOW, top + ACROSS_ABOVE_TOP),
                rng.uniform(-math.pi / 2, math.pi / 2))))
        if ends[0] is not None and ends[1] is not None:
            pairs.append((ends[0], ends[1]))
    return pairs, drawn


@dataclass
class SetResult:
    """One set's outcome: planning times [s] of every solved pair and whether it was direct,
    failures, path vertices and each path's dense minimum clearance [m]."""

    name: str
    pairs: int
    times: list[float]
    direct: list[bool]
    failures: int
    vertices: list[int]
    clearances: list[float]

    def row(self) -> list[str]:
        t = np.asarray(self.times) * 1e3
        planned = t[~np.asarray(self.direct, dtype=bool)] if t.size else t
        ok = len(self.times)

        def ms(values: np.ndarray, q: float) -> str:
            return f"{np.percentile(values, q):.2f}" if values.size else "—"

        return [self.name, str(self.pairs), f"{100.0 * ok / self.pairs:.1f} %", ms(t, 50),
                ms(t, 95), f"{t.max():.2f}" if t.size else "—",
                f"{100.0 * sum(self.direct) / max(ok, 1):.1f} %", ms(planned, 50),
                ms(planned, 95), f"{np.mean(self.vertices):.1f}" if ok else "—",
                f"{np.median(self.clearances) * 1e3:.2f}" if ok else "—",
                f"{min(self.clearances) * 1e3:.2f}" if ok else "—"]


HEADER = ["set", "pairs", "success", "median ms", "p95 ms", "max ms", "direct",
          "planned median ms", "planned p95 ms", "vertices", "median clr mm", "min clr mm"]


def run(name: str, planner, model, pairs: Pairs, seed: int) -> SetResult:
    out = SetResult(name, len(pairs), [], [], 0, [], [])
    for i, (start, goal) in enumerate(pairs):
        try:
            result = planner.plan(start, goal, seed=seed + i)
        except RuntimeError:
            out.failures += 1
            continue
        out.times.append(result.planning_time)
        out.direct.append(bool(result.direct))
        out.vertices.append(len(result.path))
        out.clearances.append(dense_clearance(model, np.asarray(result.path)))
    return out


def print_table(header: list[str], rows: list[list[str]]) -> None:
    """A markdown table: header, separator, one line per row."""
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=None,
                        help=f"pairs per set (default 200; {QUICK_PAIRS} with --quick)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true",
                        help=f"the same sets with {QUICK_PAIRS} pairs each (a few seconds)")
    args = parser.parse_args()
    n = args.pairs or (QUICK_PAIRS if args.quick else 200)
    config = default_robot_config().planner
    board = load_board()
    model = scene.collision_model(urdf_xml(), scene.scene_boxes(board))
    planner = make_planner(model, config)
    kin = panda_kinematics()
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    sets = {"joint space": joint_space_pairs(planner, model, rng, n),
            "over board": over_board_pairs(planner, kin, board, rng, n)}
    sets["across object"], drawn = across_object_pairs(planner, kin, board, rng, n)
    print(f"{n} collision-free pairs per set drawn in {time.perf_counter() - t0:.1f} s "
          f"(across object: {drawn} drawn for {n} with both ends reachable and free); "
          f"margin {config.margin * 1e3:.1f} mm, time limit {config.time_limit:g} s, "
          f"{model.pair_count} checked pairs per state")
    results = [run(name, planner, model, pairs, args.seed) for name, pairs in sets.items()]
    print_table(HEADER, [r.row() for r in results])
    print("direct: the straight joint-space segment was already free (no planning); planned: "
          "the pairs that were not direct; clr: each path's smallest clearance sampled every "
          "0.002 rad (median over the paths, and the worst path's)")
    hard = results[-1]
    share = sum(hard.direct) / max(len(hard.direct), 1)
    if share >= DIRECT_LIMIT:
        print(f"note: {100 * share:.0f} % of the across-object pairs were direct "
              f"(meant: < {100 * DIRECT_LIMIT:.0f} %); the set no longer tests planning")


if __name__ == "__main__":
    main()
