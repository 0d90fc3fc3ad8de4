#!/usr/bin/env python3
"""The learning server's own time per trial as a fraction of the path's duration.

A 10-waypoint path whose trajectory lasts 10 s; per trial the server validates the goal,
plans it (core cartesian_path + time_parametrize), builds the JointTrajectory message and
serialises it (as the arm channel does before publishing), tares (the mean of 0.2 s of
wrenches), turns every wrench sample of the motion (1 kHz, the real sensor's rate) into
tared contact force, times the waypoint passes from the joint states (1 kHz, the Panda's
rate) and resamples to N_r. The same pure functions the node calls; no roscore needed.
Target: total <= 1 % of the path duration. Prints a markdown table; --quick: 3 trials.

    python bench/server_bench.py [--trials 20] [--rate 1000] [--quick]
"""

from __future__ import annotations

import argparse
import io
import time
from pathlib import Path

import numpy as np

from harness_learning import core
from harness_learning.execution.force_recording import ForceRecorder, tare_bias
from harness_learning.execution.planning import interpolate_joints, plan_path
from harness_learning.execution.validation import PathRequest, validate_path
from harness_learning.execution.waypoint_timing import measured_waypoint_times
from harness_learning.robot.config import default_robot_config
from harness_learning.robot.description import urdf_xml
from harness_learning.ros import convert

ROOT = Path(__file__).resolve().parents[1]
TARGET_DURATION = 10.0  # [s]
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])  # [rad]
DOWN = np.array([1.0, 0.0, 0.0, 0.0])
# 10 waypoints of a cable-routing-like zigzag over the board [m] in panda_link0.
WAYPOINTS = np.array([[0.45, 0.20, 0.10], [0.47, 0.15, 0.06], [0.50, 0.10, 0.05],
                      [0.52, 0.05, 0.07], [0.50, 0.00, 0.05], [0.53, -0.03, 0.04],
                      [0.55, -0.06, 0.06], [0.52, -0.10, 0.05], [0.55, -0.14, 0.03],
                      [0.56, -0.18, 0.03]])
QUICK_TRIALS = 3  # trials with --quick


def timed(fn, *args, **kwargs):
    start = time.perf_counter()
    value = fn(*args, **kwargs)
    return value, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=None,
                        help=f"trials (default 20; {QUICK_TRIALS} with --quick)")
    parser.add_argument("--rate", type=float, default=1000.0, help="wrench rate [Hz]")
    parser.add_argument("--quick", action="store_true",
                        help=f"the same trial, {QUICK_TRIALS} times (a few seconds)")
    args = parser.parse_args()
    args.trials = args.trials or (QUICK_TRIALS if args.quick else 20)
    config = default_robot_config().server
    kinematics = core.PandaKinematics(urdf_xml(), config.base_frame, config.tip_frame)

    # Pick the speed that makes the trajectory last 10 s (joint limits do not bind here).
    probe = PathRequest(config.base_frame, WAYPOINTS, DOWN, 0.05)
    plan = plan_path(kinematics, READY, probe, config.cartesian_step)
    speed = 0.05 * plan.duration / TARGET_DURATION
    request = PathRequest(config.base_frame, WAYPOINTS, DOWN, speed)
    plan = plan_path(kinematics, READY, request, config.cartesian_step)
    duration = plan.duration
    n_samples = round(duration * args.rate)
    rng = np.random.default_rng(0)
    wrench_msgs = [convert.array_to_wrench(w, "ft_sensor")
                   for w in rng.normal(0.0, 2.0, (n_samples, 6))]
    tare_samples = rng.normal(0.0, 2.0, (round(config.tare_window * args.rate), 6))
    joint_times = np.arange(0.0, duration, 1e-3)
    joint_samples = np.array([interpolate_joints(plan.times, plan.joints, t)
                              for t in joint_times])
    waypoint_joints = plan.joints[plan.waypoint_indices]

    rows = {"validate": [], "plan": [], "message": [], "tare": [], "forces": [],
            "waypoints": [], "resample": []}
    for _ in range(args.trials):
        checked, t = timed(validate_path, request, config)
        rows["validate"].append(t)
        trial_plan, t = timed(plan_path, kinematics, READY, checked, config.cartesian_step)
        rows["plan"].append(t)
        start = time.perf_counter()
        trajectory = convert.joint_trajectory(config.joint_names, trial_plan.times,
                                              trial_plan.joints)
        trajectory.serialize(io.BytesIO())
        rows["message"].append(time.perf_counter() - start)
        bias, t = timed(tare_bias, tare_samples)
        rows["tare"].append(t)
        recorder = ForceRecorder(config.d_sc, config.force_limit, core, bias=bias)
        start = time.perf_counter()
        for index, msg in enumerate(wrench_msgs):  # the wrench callback's work, one by one
            recorder.add(convert.wrench_to_array(msg), index / args.rate)
        rows["forces"].append(time.perf_counter() - start)
        _, t = timed(measured_waypoint_times, joint_times, joint_samples, waypoint_joints)
        rows["waypoints"].append(t)
        _, t = timed(recorder.resampled, config.n_r, 0.0, duration)
        rows["resample"].append(t)

    print(f"path: {len(WAYPOINTS)} waypoints, {len(plan.times)} trajectory points, "
          f"speed {speed:.4f} m/s, duration {duration:.2f} s, {n_samples} wrench samples "
          f"at {args.rate:.0f} Hz; median of {args.trials} trials")
    print("| part | time [ms] | of duration |")
    print("|---|---|---|")
    total = 0.0
    for name, times in rows.items():
        median = float(np.median(times))
        total += median
        print(f"| {name} | {1e3 * median:.3f} | {100 * median / duration:.4f} % |")
    print(f"| total | {1e3 * total:.3f} | {100 * total / duration:.4f} % |")
    print(f"target <= 1 % of the duration: {'met' if total / duration <= 0.01 else 'NOT met'}")


if __name__ == "__main__":
    main()
