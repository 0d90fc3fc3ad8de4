#!/usr/bin/env python3
"""Is the simulated board a problem worth learning? Scores of random paths in the mutation boxes.

For each task, `--paths` paths with every mutable waypoint of its initial path moved to a
uniformly random point of its box (seeded) are executed from the task's start state in the
MuJoCo world (harness_learning.sim.Runner, no ROS). A path fails when the force limit stops it
or its bundle is not in the task's clip afterwards (a second sub-path: or no longer in clip1).
Prints per task the |score| range among the successful paths, their spread max/min and the
failures (a markdown table, the failures' reasons after it); the board must give a spread >= 2
and at least one failure over 20 paths. A path a simulation fault ended (sim.fault: a diverged
physics step) is a failure of the simulation, not of the path: counted in its own column and
in no other. --quick: the same for spc1 with QUICK_PATHS paths.

    python bench/sim_spread.py [--tasks spc1,spc2] [--paths 20] [--seed 0] [--json out.json]
                               [--robot robot.yaml] [--quick]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from harness_learning import core
from harness_learning.learning.memory import SIMULATION_FAULT
from harness_learning.robot.config import load_robot_config
from harness_learning.sim import World, load_board_config
from harness_learning.sim.runner import PACKAGE_ROOT, TASK_ORDER, Runner

SCORE = "peak_mean_variance"
QUICK_TASKS = ("spc1",)  # --quick's tasks
QUICK_PATHS = 3  # --quick's paths per task


def random_path(task: Any, rng: np.random.Generator) -> Any:
    """The task's initial path with each mutable point at a random point of its box."""
    path = task.initial_path
    for i in path.mutable_indices:
        wp = path.waypoints[i]
        path = path.moved(i, tuple(rng.uniform(wp.lower, wp.upper).tolist()))
    return path


def trial(runner: Runner, name: str, positions: np.ndarray) -> dict[str, Any]:
    """One execution of positions (M, 3) [m] from task name's start: success, why, score."""
    task = runner.task(name)
    result = runner.run_task(name, positions=positions)
    world = runner.world
    if not result.success:
        return {"success": False, "why": result.message,
                "fault": result.message.startswith(SIMULATION_FAULT)}
    if not world.cable_in_clip(task.cable, task.clip):
        return {"success": False, "why": f"not inserted in {task.clip}"}
    if task.clip != "clip1" and not world.cable_in_clip(task.cable, "clip1"):
        return {"success": False, "why": "pulled out of clip1"}
    f = result.forces
    return {"success": True, "score": float(core.score(f, SCORE)), "peak": float(f.max()),
            "mean": float(f.mean())}


def spread(runner: Runner, name: str, n_paths: int, seed: int) -> dict[str, Any]:
    """n_paths random box paths of task name: their trials and the |score| spread."""
    rng = np.random.default_rng(seed)
    task = runner.task(name)
    trials = [trial(runner, name, random_path(task, rng).positions) for _ in range(n_paths)]
    scores = [abs(t["score"]) for t in trials if t["success"]]
    faults = sum(bool(t.get("fault")) for t in trials)
    ratio = max(scores) / min(scores) if len(scores) >= 2 and min(scores) > 0 else float("nan")
    return {"trials": trials, "successful": len(scores), "faults": faults,
            "failed": n_paths - len(scores) - faults,
            "abs_score_min": min(scores, default=float("nan")),
            "abs_score_max": max(scores, default=float("nan")), "spread": ratio}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=None,
                        help=f"comma-separated (default all six; {','.join(QUICK_TASKS)} with "
                        "--quick)")
    parser.add_argument("--paths", type=int, default=None,
                        help=f"random paths per task (default 20; {QUICK_PATHS} with --quick)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default="")
    parser.add_argument("--robot", default="", help="robot.yaml (default: the package's)")
    parser.add_argument("--quick", action="store_true",
                        help=f"{QUICK_PATHS} paths of {','.join(QUICK_TASKS)} (a few seconds)")
    args = parser.parse_args()
    tasks = (args.tasks.split(",") if args.tasks
             else list(QUICK_TASKS if args.quick else TASK_ORDER))
    n_paths = args.paths or (QUICK_PATHS if args.quick else 20)
    robot = load_robot_config(args.robot) if args.robot else None
    runner = Runner(World(load_board_config(PACKAGE_ROOT / "config" / "board.yaml"),
                          robot=robot, noise=False))
    out = {}
    print("| task | paths | ok | failed | sim faults | min abs score | max abs score | spread "
          "| CPU s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in tasks:
        t0 = time.process_time()
        out[name] = r = spread(runner, name, n_paths, args.seed)
        print(f"| {name} | {n_paths} | {r['successful']} | {r['failed']} | {r['faults']} "
              f"| {r['abs_score_min']:.1f} | {r['abs_score_max']:.1f} | {r['spread']:.1f}x "
              f"| {time.process_time() - t0:.0f} |", flush=True)
    for name, r in out.items():
        for t in r["trials"]:
            if not t["success"]:
                print(f"{name} failed: {t['why']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
