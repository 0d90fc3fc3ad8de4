"""Transit planner benchmark: planning time and success over random start/goal pairs.

Two sets of 200 collision-free pairs in the board scene (config/board.yaml, planner settings of
config/robot.yaml `planner:`), side by side in one run:
  joint space  - configurations drawn uniformly within the joint limits;
  over board   - TCP poses over the board (fingers down, random yaw, 2-25 cm above the table)
                 solved by IK, i.e. the transits the supervisor asks for.
Every returned path is re-checked densely (clearance sampled every 0.002 rad) against the margin.
Run: python bench/plan_bench.py [--pairs 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import itertools
import math
import time

import numpy as np

from harness_learning.board import scene
from harness_learning.robot.config import default_robot_config
from harness_learning.robot.description import panda_kinematics, urdf_xml
from harness_learning.robot.transit import make_planner


def dense_clearance(model, path: np.ndarray, step: float = 0.002) -> float:
    """Smallest clearance [m] sampled every `step` [rad] (joint-space norm) along path."""
    best = model.clearance(path[0])
    for a, b in itertools.pairwise(path):
        n = max(1, math.ceil(np.linalg.norm(b - a) / step))
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            best = min(best, model.clearance(a + s * (b - a)))
    return best


def joint_space_pairs(planner, model, rng, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    lo, hi = np.asarray(model.lower), np.asarray(model.upper)
    valid: list[np.ndarray] = []
    while len(valid) < 2 * count:
        q = lo + rng.random(7) * (hi - lo)
        if planner.is_valid(q):
            valid.append(q)
    return [(valid[2 * i], valid[2 * i + 1]) for i in range(count)]


def over_board_pairs(planner, kin, board, rng, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    a = board.area
    ready = np.asarray(kin.rest_posture)
    valid: list[np.ndarray] = []
    while len(valid) < 2 * count:
        yaw = rng.uniform(-math.pi / 2, math.pi / 2)
        t = np.eye(4)
        c, s = math.cos(yaw), math.sin(yaw)
        t[:3, :3] = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])  # fingers down
        t[:3, 3] = [rng.uniform(a.x_min, a.x_max), rng.uniform(a.y_min, a.y_max),
                    rng.uniform(0.02, 0.25)]
        try:
            q = kin.inverse(t, ready)
        except ValueError:
            continue
        if planner.is_valid(q):
            valid.append(q)
    return [(valid[2 * i], valid[2 * i + 1]) for i in range(count)]


def run(name: str, planner, model, pairs, seed: int) -> None:
    times, failures, direct, vertices, worst = [], 0, 0, [], math.inf
    for i, (start, goal) in enumerate(pairs):
        try:
            result = planner.plan(start, goal, seed=seed + i)
        except RuntimeError:
            failures += 1
            continue
        times.append(result.planning_time)
        direct += int(result.direct)
        vertices.append(len(result.path))
        worst = min(worst, dense_clearance(model, np.asarray(result.path)))
    t = np.asarray(times) * 1e3
    ok = len(pairs) - failures
    print(f"{name:12s} {ok / len(pairs) * 100:8.1f} % {np.median(t):9.2f}"
          f" {np.percentile(t, 95):9.2f} {t.max():9.2f} {direct / max(ok, 1) * 100:8.1f} %"
          f" {np.mean(vertices):8.1f}"
          f" {worst * 1e3:10.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    config = default_robot_config().planner
    board = scene.load_board_config(scene.default_board_yaml())
    model = scene.collision_model(urdf_xml(), scene.scene_boxes(board))
    planner = make_planner(model, config)
    kin = panda_kinematics()
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    sets = {"joint space": joint_space_pairs(planner, model, rng, args.pairs),
            "over board": over_board_pairs(planner, kin, board, rng, args.pairs)}
    print(f"{args.pairs} collision-free pairs per set drawn in {time.perf_counter() - t0:.1f} s; "
          f"margin {config.margin * 1e3:.1f} mm, time limit {config.time_limit:g} s, "
          f"{model.pair_count} checked pairs per state")
    print(f"{'set':12s} {'success':>10s} {'median ms':>9s} {'p95 ms':>9s} {'max ms':>9s}"
          f" {'direct':>10s} {'vertices':>8s} {'min clr mm':>10s}")
    for name, pairs in sets.items():
        run(name, planner, model, pairs, args.seed)


if __name__ == "__main__":
    main()
