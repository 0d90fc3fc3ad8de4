"""Benchmarks of the C++ core, measured side by side in one run.

1. Force resampling (DESIGN §7) of 10 k and 100 k samples to N_r = 1000: core.resample_forces
   against a vectorised numpy implementation (reshape + mean), with the time ratio.
2. Inverse kinematics: median time per solve and success rate over random reachable TCP poses
   (FK of random joint vectors within the limits), each solve seeded from the ready pose of
   config/robot.yaml, not from the answer.

Run: python bench/core_bench.py [--ik-poses 10000]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import yaml

from harness_learning import core

ROBOT_YAML = Path(__file__).resolve().parents[1] / "config" / "robot.yaml"


def numpy_resample(forces: np.ndarray, n_r: int = 1000) -> np.ndarray:
    """Vectorised numpy reference of DESIGN §7 for N_s ≥ N_r [N]: equal bins, bin j the mean
    of samples ⌊j·N_s/N_r⌋ … ⌊(j+1)·N_s/N_r⌋ − 1."""
    edges = np.arange(n_r + 1) * len(forces) // n_r
    return np.add.reduceat(forces, edges[:-1]) / np.diff(edges)


def per_call(fn, arg: np.ndarray, repeats: int = 7, min_time: float = 0.2) -> float:
    """Best-of-`repeats` time per call [s], each repeat looping for ≥ min_time."""
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn(arg)
        if time.perf_counter() - t0 >= min_time / 10:
            break
        n *= 2
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn(arg)
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def bench_resampling(rng: np.random.Generator) -> None:
    print("== resample_forces to N_r = 1000 (best of 7, per call)")
    print(f"{'N_s':>8} {'C++ [us]':>10} {'numpy [us]':>11} {'numpy/C++':>10}")
    for n_s in (10_000, 100_000):
        forces = rng.uniform(0.0, 20.0, size=n_s)
        np.testing.assert_allclose(core.resample_forces(forces), numpy_resample(forces), rtol=1e-12)
        t_cpp = per_call(core.resample_forces, forces)
        t_np = per_call(numpy_resample, forces)
        print(f"{n_s:>8} {t_cpp * 1e6:>10.1f} {t_np * 1e6:>11.1f} {t_np / t_cpp:>10.2f}")


def rotation_error(a: np.ndarray, b: np.ndarray) -> float:
    """Angle [rad] of the rotation between the rotation parts of two 4x4 poses."""
    c = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def bench_ik(rng: np.random.Generator, n_poses: int) -> None:
    print(f"== PandaKinematics.inverse over {n_poses} random reachable poses")
    try:
        from harness_learning.robot_description import urdf_xml

        kin = core.PandaKinematics(urdf_xml())
    except (AttributeError, ImportError) as e:
        print(f"unavailable: {e}")
        return
    ready = np.array(yaml.safe_load(ROBOT_YAML.read_text())["robot"]["ready_pose"])
    lower, upper = np.asarray(kin.lower), np.asarray(kin.upper)
    times = np.empty(n_poses)
    ok = 0
    worst_pos = worst_rot = 0.0
    for i in range(n_poses):
        target = kin.forward(rng.uniform(lower, upper))
        t0 = time.perf_counter()
        try:
            q = kin.inverse(target, ready)
        except ValueError:
            times[i] = time.perf_counter() - t0
            continue
        times[i] = time.perf_counter() - t0
        reached = kin.forward(q)
        pos = float(np.linalg.norm(reached[:3, 3] - target[:3, 3]))
        rot = rotation_error(reached, target)
        within = bool(np.all(q >= lower - 1e-9) and np.all(q <= upper + 1e-9))
        if pos < 1e-4 and rot < 1e-3 and within:
            ok += 1
            worst_pos, worst_rot = max(worst_pos, pos), max(worst_rot, rot)
    print(f"success rate        {100.0 * ok / n_poses:.2f} % ({ok}/{n_poses})")
    print(f"median per solve    {np.median(times) * 1e3:.3f} ms")
    print(f"90th pct per solve  {np.percentile(times, 90) * 1e3:.3f} ms")
    print(f"max per solve       {times.max() * 1e3:.3f} ms")
    print(f"worst error (ok)    {worst_pos * 1e3:.4f} mm, {worst_rot:.2e} rad")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ik-poses", type=int, default=10_000, help="random poses for IK")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    bench_resampling(rng)
    bench_ik(rng, args.ik_poses)


if __name__ == "__main__":
    main()
