#!/usr/bin/env python3
"""Which board parameter moves which force statistic: the six initial paths at ±30 %.

For each parameter (pad preload, pad friction, board friction = contact.friction[0], bending
stiffness and mass of every bundle) at 70 % and 130 % of its config/board.yaml value, one world
runs the chain spc1 → … → epc2 of initial paths (harness_learning.sim.Runner, no noise, no
ROS); prints per task the median, mean, peak and variance of the resampled contact force and
the score, and the mean relative change against the unchanged board (docs/sim_parameters.md),
both as markdown tables. --quick: the same measurement for pad_preload only, on the chain's
first QUICK_TASKS tasks.

    python bench/sim_sensitivity.py [--params pad_preload,mass] [--json out.json] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from typing import Any

import numpy as np

from harness_learning import core
from harness_learning.sim import World, load_board_config
from harness_learning.sim.runner import PACKAGE_ROOT, TASK_ORDER, Runner

PARAMS = ("pad_preload", "pad_friction", "board_friction", "bend_stiffness", "mass")
STATS = ("median", "mean", "peak", "var", "score")
QUICK_PARAMS = ("pad_preload",)  # --quick's parameters
QUICK_TASKS = 2  # --quick: the first this many tasks of the chain


def print_table(header: list[str], rows: list[list[str]]) -> None:
    """A markdown table: header, separator, one line per row."""
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


def scaled(board: Any, key: str, s: float) -> Any:
    """board with parameter key multiplied by s."""
    if key in ("pad_preload", "pad_friction"):
        f = dataclasses.replace(board.fingers, **{key: getattr(board.fingers, key) * s})
        return dataclasses.replace(board, fingers=f)
    if key == "board_friction":
        fr = board.contact.friction
        return dataclasses.replace(board, contact=dataclasses.replace(
            board.contact, friction=(fr[0] * s, fr[1], fr[2])))
    cables = {n: dataclasses.replace(c, **{key: getattr(c, key) * s})
              for n, c in board.cables.items()}
    return dataclasses.replace(board, cables=cables)


def chain_statistics(board: Any, tasks: int = len(TASK_ORDER)) -> dict[str, dict[str, float]]:
    """Force statistics [N, N², score] of each task's initial path, in the chain's order (its
    first `tasks` tasks)."""
    runner = Runner(World(board, noise=False))
    out: dict[str, dict[str, float]] = {}
    for name in TASK_ORDER[:tasks]:
        result = runner.run_task(name)
        if not result.success:
            out[name] = {"error": result.message}  # type: ignore[dict-item]
            break
        f = result.forces
        out[name] = {"median": float(np.median(f)), "mean": float(f.mean()),
                     "peak": float(f.max()), "var": float(f.var()),
                     "score": float(core.score(f, "peak_mean_variance"))}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=None,
                        help=f"comma-separated (default all: {','.join(PARAMS)}; "
                        f"{','.join(QUICK_PARAMS)} with --quick)")
    parser.add_argument("--json", default="")
    parser.add_argument("--quick", action="store_true",
                        help=f"{','.join(QUICK_PARAMS)} only, the chain's first {QUICK_TASKS} "
                        "tasks")
    args = parser.parse_args()
    params = (args.params.split(",") if args.params
              else list(QUICK_PARAMS if args.quick else PARAMS))
    tasks = QUICK_TASKS if args.quick else len(TASK_ORDER)
    board = load_board_config(PACKAGE_ROOT / "config" / "board.yaml")
    base = chain_statistics(board, tasks)
    results = {"base": base}
    print("unchanged board, each task's initial path:")
    print_table(["task", *STATS],
                [[t, *(f"{v[st]:.4g}" for st in STATS)] if "error" not in v
                 else [t, f"failed: {v['error']}", *[""] * (len(STATS) - 1)]
                 for t, v in base.items()])
    print("\nmean relative change over the tasks against the unchanged board:", flush=True)
    print("| parameter | scale | " + " | ".join(STATS) + " | failed |")
    print("|---|---|" + "---|" * len(STATS) + "---|")
    for key in params:
        for s in (0.7, 1.3):
            stats = chain_statistics(scaled(board, key, s), tasks)
            results[f"{key}x{s}"] = stats
            ok = [t for t in stats if "error" not in stats[t] and "error" not in base[t]]
            change = {st: np.mean([abs(stats[t][st]) / abs(base[t][st]) - 1 for t in ok]) * 100
                      for st in STATS}
            failed = "; ".join(f"{t}: {stats[t]['error']}" for t in stats if "error" in stats[t])
            print(f"| {key} | {s:g} | " + " | ".join(f"{v:+.0f} %" for v in change.values())
                  + f" | {failed or 'none'} |", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)


if __name__ == "__main__":
    main()
