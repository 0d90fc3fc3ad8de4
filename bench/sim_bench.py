"""Real-time factor of the simulated harness board and the cost of each part of a step.

Executes spc1's initial path twice in one process, side by side:
  * "physics + sensor": the pure runner (steps, wrench, contact force), what tests use;
  * "as sim_node": the same, plus what sim_node does per step at its default rates — the
    /clock, /ft_sensor/wrench (1 kHz) and /joint_states (250 Hz) messages built and serialised,
    the top camera rendered and converted at 2 Hz and the wrist camera at 1 Hz — all in one
    thread on one core, as the node runs. Publishing over a socket is not included (no master).
Then times each component alone. Real-time factor = simulated s / wall s (higher is faster).

    python bench/sim_bench.py [--task spc1] [--frames 10]
"""

from __future__ import annotations

import argparse
import io
import os
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "osmesa")

from harness_learning import core
from harness_learning.sim import World, load_board_config
from harness_learning.sim.runner import (
    PACKAGE_ROOT,
    SENSOR_PERIOD,
    Runner,
    TrajectoryFollower,
    task_positions,
)


def serialise(msg) -> int:
    buffer = io.BytesIO()
    msg.serialize(buffer)
    return buffer.tell()


def run_as_node(runner: Runner, task, top_rate: float, wrist_rate: float,
                joint_rate: float) -> tuple[float, float, dict[str, float]]:
    """Executes the task's initial path with sim_node's per-step work; (sim s, wall s, parts)."""
    import rospy
    from rosgraph_msgs.msg import Clock

    from harness_learning.ros import convert
    from harness_learning.ros.sim_node import JOINT_NAMES, camera_info_msg, image_msg

    world = runner.world
    times, joints, _ = runner.plan(task_positions(task)[1:], task.orientation, task.speed)
    follower = TrajectoryFollower(joints[0])
    follower.command(world.time, times, joints)
    dt = world.dt
    every_sample = max(1, round(SENSOR_PERIOD / dt))
    every_joint = max(1, round(1.0 / joint_rate / dt))
    every_top = max(1, round(1.0 / top_rate / dt))
    every_wrist = max(1, round(1.0 / wrist_rate / dt))
    parts = {"physics": 0.0, "messages": 0.0, "top camera": 0.0, "wrist camera": 0.0}
    n_steps = int(np.ceil(times[-1] / dt))
    sim0, wall0 = world.time, time.perf_counter()
    for k in range(1, n_steps + 1):
        t0 = time.perf_counter()
        world.step(follower.sample(world.time + dt))
        t1 = time.perf_counter()
        parts["physics"] += t1 - t0
        if k % every_sample:
            continue
        stamp = rospy.Time.from_sec(world.time)
        serialise(Clock(clock=stamp))
        wrench = world.wrench()
        core.contact_force(wrench, runner.params.d_sc)
        serialise(convert.array_to_wrench(wrench, "ft_sensor", stamp))
        if k % every_joint == 0:
            serialise(convert.joint_state_msg(JOINT_NAMES, world.joint_positions, stamp))
        t2 = time.perf_counter()
        parts["messages"] += t2 - t1
        if k % every_top == 0:
            serialise(image_msg(world.render_top(), "top_camera", stamp))
            parts["top camera"] += time.perf_counter() - t2
        if k % every_wrist == 0:
            t3 = time.perf_counter()
            info = world.camera_info("wrist")
            serialise(image_msg(world.render_wrist(), info["frame_id"], stamp))
            serialise(camera_info_msg(info, stamp))
            parts["wrist camera"] += time.perf_counter() - t3
    return world.time - sim0, time.perf_counter() - wall0, parts


def mean_time(fn, n: int) -> float:
    """[s] mean wall time of fn() over n calls."""
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="spc1")
    parser.add_argument("--frames", type=int, default=10, help="renders timed per camera")
    args = parser.parse_args()

    t0 = time.perf_counter()
    world = World(load_board_config(PACKAGE_ROOT / "config" / "board.yaml"), seed=0)
    runner = Runner(world)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim0 = world.time
    runner.prepare(args.task)
    t_prepare, sim_prepare = time.perf_counter() - t0, world.time - sim0
    task = runner.task(args.task)

    sim0, t0 = world.time, time.perf_counter()
    result = runner.run_task(args.task, settle=0.0)
    wall_pure, sim_pure = time.perf_counter() - t0, world.time - sim0
    runner.prepare(args.task)
    sim_node, wall_node, parts = run_as_node(runner, task, 2.0, 1.0, 250.0)

    print(f"world built in {t_build:.2f} s; start state of {args.task} prepared in "
          f"{t_prepare:.2f} s wall for {sim_prepare:.2f} s simulated")
    print(f"{args.task} initial path: success {result.success}, {sim_pure:.2f} s simulated, "
          f"peak {result.raw_forces.max():.2f} N, mean {result.raw_forces.mean():.2f} N, "
          f"dt {world.dt * 1e3:.2f} ms, {sim_pure / world.dt:.0f} steps")
    print()
    print(f"{'real-time factor (sim s / wall s)':<46}{'RTF':>8}{'wall [s]':>10}")
    print(f"{'  physics + sensor + contact force':<46}{sim_pure / wall_pure:>8.2f}"
          f"{wall_pure:>10.2f}")
    print(f"{'  as sim_node (messages, cameras 2 Hz + 1 Hz)':<46}{sim_node / wall_node:>8.2f}"
          f"{wall_node:>10.2f}")
    print()
    print("share of the as-sim_node wall time")
    for name, seconds in parts.items():
        print(f"  {name:<20}{seconds:>8.3f} s {100 * seconds / wall_node:>6.1f} %")

    q = world.joint_positions
    n = 2000
    step = mean_time(lambda: world.step(q), n)
    wrench = mean_time(world.wrench, n)
    fk = mean_time(lambda: runner.kinematics.forward_link(q, "ft_sensor"), n)
    force = mean_time(lambda: core.contact_force(np.ones(6), 0.09), n)
    top = mean_time(world.render_top, args.frames)
    wrist = mean_time(world.render_wrist, args.frames)
    print()
    print(f"{'per-call cost':<40}{'[ms]':>10}")
    for name, seconds in (("world.step (physics + FK/mocap)", step), ("world.wrench", wrench),
                          ("PandaKinematics.forward_link (FK alone)", fk),
                          ("core.contact_force", force), ("render_top", top),
                          ("render_wrist", wrist)):
        print(f"  {name:<38}{seconds * 1e3:>10.3f}")


if __name__ == "__main__":
    main()
