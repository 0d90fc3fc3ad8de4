"""Real-time factor of the simulated harness board and the cost of each part of a step.

Executes spc1's initial path several times in one process, side by side:
  * "physics + sensor": the pure runner (steps, wrench, contact force), what tests use;
  * "sim_node ...": sim_node's own stepping code (`SimNode.step_once`) with publishers that
    serialise every message as rospy would (no socket, no master), one thread on one core:
    /ft_sensor/wrench at 1 kHz, /joint_states and /clock at 250 Hz, and the cameras as the
    row says — by default the top camera renders only at rest (none while the arm moves) and
    the wrist camera only while subscribed (here: not);
  * the same with the wrist camera subscribed (1 Hz), and with the earlier policy (top camera
    at 2 Hz also while moving, wrist at 1 Hz).
Each sim_node row is run --repeat times (the least CPU time is shown) and holds the arm at
rest afterwards for one top-camera period (the picture the learning loop takes). Real-time
factor = simulated s / wall s, and simulated s / CPU s of this process (higher is faster).

    python bench/sim_bench.py [--task spc1] [--frames 10] [--repeat 2] [--quick]
    python bench/sim_bench.py --task all [--repeat 1]   # one row per task, all six

--task all: for each of the six tasks, its initial path through the runner and through
sim_node's loop; prints the CPU real-time factor of sim_node's loop per task.
Every run counts the simulation faults it met (sim.fault.SimulationFault: a diverged physics
step, which fails a runner trial with the fault's message and makes sim_node restore the
trial's start state): a "faults" column per task, a line for the single-task rows; a run that
faulted is no real-time factor of the board.
The tables are printed in markdown. --quick: the same rows, each sim_node row run once and
QUICK_FRAMES renders timed per camera (about 10 s).
"""

from __future__ import annotations

import argparse
import io
import os
import time
from types import SimpleNamespace
from typing import ClassVar

import numpy as np

os.environ.setdefault("MUJOCO_GL", "osmesa")

from harness_learning import core
from harness_learning.learning.memory import SIMULATION_FAULT
from harness_learning.ros.sim_node import Rates, SimNode
from harness_learning.sim import World, load_board_config
from harness_learning.sim.runner import PACKAGE_ROOT, TASK_ORDER, Runner, task_positions

QUICK_FRAMES = 2  # renders timed per camera with --quick (each sim_node row runs once)


def print_table(header: list[str], rows: list[list[str]]) -> None:
    """A markdown table: header, separator, one line per row."""
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


class Sink:
    """A subscriber connection that takes the bytes (rospy's transport has write_data)."""

    def __init__(self) -> None:
        self.bytes = 0

    def write_data(self, data: bytes) -> None:
        self.bytes += len(data)


class SerialisingPublisher:
    """Stands in for rospy.Publisher: serialises each message; `subscribed` topics report one
    connection. `impl` mimics rospy's publisher implementation (sequence number, connections)
    for sim_node's batched streams."""

    subscribed: ClassVar[set[str]] = set()

    def __init__(self, topic: str, kind, queue_size: int | None = 1) -> None:
        self.topic = topic
        self.bytes = 0
        self.impl = SimpleNamespace(seq=0, connections=[Sink()])

    def get_num_connections(self) -> int:
        return int(self.topic in self.subscribed)

    def publish(self, msg) -> None:
        buffer = io.BytesIO()
        msg.serialize(buffer)
        self.bytes += buffer.tell()


def runner_faults(result) -> int:
    """1 if a simulation fault ended the runner's trial (RunResult: its message), else 0."""
    return int(not result.success and result.message.startswith(SIMULATION_FAULT))


def run_as_node(runner: Runner, task, rates: Rates, subscribed: set[str]) -> dict[str, float]:
    """Resets to the task's start, executes its initial path through SimNode.step_once, then
    rests for one top-camera period: wall and simulated seconds of the motion and of the rest,
    the wall seconds per part and the simulation faults sim_node recovered from."""
    SerialisingPublisher.subscribed = subscribed
    node = SimNode(runner.world, runner, task.name, rates, make_publisher=SerialisingPublisher)
    node.reset_world()
    world = runner.world
    plan = runner.plan(task_positions(task), task.orientation, task.speed)
    node.command(world.time, plan.times, plan.joints)
    sim0, wall0, cpu0 = world.time, time.perf_counter(), time.process_time()
    node.step_once()  # the world, held still since the reset, starts the trial
    while node.moving:
        node.step_once()
    sim1, wall1, cpu1 = world.time, time.perf_counter(), time.process_time()
    rest = round(1.0 / rates.top_camera / world.dt)
    for _ in range(rest):
        node.step_once()
    out = {"sim motion": sim1 - sim0, "wall motion": wall1 - wall0, "cpu motion": cpu1 - cpu0,
           "sim total": world.time - sim0, "wall total": time.perf_counter() - wall0,
           "cpu total": time.process_time() - cpu0, "simulation faults": float(node.faults)}
    out.update(node.timing)
    return out


def mean_time(fn, n: int) -> float:
    """[s] mean wall time of fn() over n calls."""
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def all_tasks(repeat: int) -> None:
    """One row per task of TASK_ORDER: its initial path through the runner and through
    sim_node's loop (top camera at rest only, wrist off), real-time factors by CPU and wall."""
    world = World(load_board_config(PACKAGE_ROOT / "config" / "board.yaml"), seed=0)
    runner = Runner(world)
    world.render_top()  # the first frame builds the GL context
    print("real-time factor = simulated s / CPU s of this process (cpu) or / wall s (wall);")
    print("sim_node: its step loop with serialising publishers, top camera at rest, wrist off")
    top = "/top_camera/image_raw"
    rows = []
    for name in TASK_ORDER:
        task = runner.task(name)
        runner.prepare(name)  # its start state built (earlier tasks, grasp) before timing
        c0 = time.process_time()
        result = runner.run_task(name, settle=0.0)
        cpu_runner = time.process_time() - c0
        tries = [run_as_node(runner, task, Rates(), {top}) for _ in range(repeat)]
        r = min(tries, key=lambda x: x["cpu total"])
        faults = runner_faults(result) + sum(int(x["simulation faults"]) for x in tries)
        peak = result.raw_forces.max() if result.raw_forces.size else float("nan")
        rows.append([name, "yes" if result.success else "no", str(faults),
                     f"{r['sim motion']:.2f}",
                     f"{peak:.1f}", f"{result.duration / cpu_runner:.2f}",
                     f"{r['sim motion'] / r['cpu motion']:.2f}",
                     f"{r['sim motion'] / r['wall motion']:.2f}",
                     f"{r['sim total'] / r['cpu total']:.2f}"])
    print_table(["task", "ok", "faults", "sim s", "peak N", "runner cpu", "sim_node cpu", "wall",
                 "+ rest cpu"], rows)
    print("faults: simulation faults met by the task's runner trial and its sim_node runs "
          f"({sum(int(r[2]) for r in rows)} in all)")
    print(f"\nmachine load (1, 5, 15 min): {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"on {os.cpu_count()} cores")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="spc1", help="a task, or 'all': one row per task")
    parser.add_argument("--frames", type=int, default=None,
                        help=f"renders timed per camera (default 10; {QUICK_FRAMES} with --quick)")
    parser.add_argument("--repeat", type=int, default=None,
                        help="runs per sim_node row, the best shown (default 2; 1 with --quick)")
    parser.add_argument("--quick", action="store_true",
                        help="the same rows, each run once, fewer renders timed")
    args = parser.parse_args()
    args.frames = args.frames or (QUICK_FRAMES if args.quick else 10)
    args.repeat = args.repeat or (1 if args.quick else 2)
    if args.task == "all":
        all_tasks(args.repeat)
        return

    t0 = time.perf_counter()
    world = World(load_board_config(PACKAGE_ROOT / "config" / "board.yaml"), seed=0)
    runner = Runner(world)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim0 = world.time
    runner.prepare(args.task)
    t_prepare, sim_prepare = time.perf_counter() - t0, world.time - sim0
    task = runner.task(args.task)

    sim0, t0, c0 = world.time, time.perf_counter(), time.process_time()
    result = runner.run_task(args.task, settle=0.0)
    wall_pure, cpu_pure = time.perf_counter() - t0, time.process_time() - c0
    sim_pure = world.time - sim0
    top = "/top_camera/image_raw"
    wrist = {"/wrist_camera/image_raw", "/wrist_camera/camera_info"}
    rows = [("sim_node: top at rest only, wrist off", Rates(), {top}),
            ("sim_node: top at rest only, wrist 1 Hz", Rates(), {top} | wrist),
            ("sim_node: top 2 Hz moving, wrist 1 Hz", Rates(top_camera_moving=2.0),
             {top} | wrist)]
    world.render_top(), world.render_wrist()  # the first frames build the GL contexts
    runs = []
    node_faults = 0
    for label, rates, subs in rows:  # best of --repeat: the machine is shared
        tries = [run_as_node(runner, task, rates, subs) for _ in range(args.repeat)]
        node_faults += sum(int(r["simulation faults"]) for r in tries)
        runs.append((label, min(tries, key=lambda r: r["cpu total"])))

    print(f"world built in {t_build:.2f} s; start state of {args.task} prepared in "
          f"{t_prepare:.2f} s wall for {sim_prepare:.2f} s simulated")
    print(f"{args.task} initial path: success {result.success}, {sim_pure:.2f} s simulated, "
          f"peak {result.raw_forces.max():.2f} N, mean {result.raw_forces.mean():.2f} N, "
          f"dt {world.dt * 1e3:.2f} ms, {sim_pure / world.dt:.0f} steps")
    print(f"simulation faults: {runner_faults(result) + node_faults} (runner trial "
          f"{runner_faults(result)}, sim_node runs {node_faults})")
    print()
    print("real-time factor = simulated s / wall s (wall) or / CPU s of this process (cpu: what")
    print("one undisturbed core would give); motion = the path, + rest = one picture after it")
    print_table(["", "wall motion", "cpu motion", "wall + rest", "cpu + rest"],
                [["physics + sensor + contact force", f"{sim_pure / wall_pure:.2f}",
                  f"{sim_pure / cpu_pure:.2f}", "", ""]]
                + [[label, f"{r['sim motion'] / r['wall motion']:.2f}",
                    f"{r['sim motion'] / r['cpu motion']:.2f}",
                    f"{r['sim total'] / r['wall total']:.2f}",
                    f"{r['sim total'] / r['cpu total']:.2f}"] for label, r in runs])
    print()
    print("share of each sim_node row's wall time (motion + rest)")
    parts = [k for k in runs[0][1] if " " not in k or k in ("top camera", "wrist camera")]
    print_table(["part", *(f"row {i + 1}" for i in range(len(runs)))],
                [[part, *(f"{100 * r[part] / r['wall total']:.1f} %" for _, r in runs)]
                 for part in parts])

    q = world.joint_positions
    n = 2000
    step = mean_time(lambda: world.step(q), n)
    wrench = mean_time(world.wrench, n)
    fk = mean_time(lambda: runner.kinematics.forward_link(q, "ft_sensor"), n)
    force = mean_time(lambda: core.contact_force(np.ones(6), 0.09), n)
    top_ms = mean_time(world.render_top, args.frames)
    wrist_ms = mean_time(world.render_wrist, args.frames)
    print()
    print_table(["per-call cost", "[ms]"],
                [[name, f"{seconds * 1e3:.3f}"] for name, seconds in (
                    ("world.step (physics + FK/mocap)", step), ("world.wrench", wrench),
                    ("PandaKinematics.forward_link (FK alone)", fk),
                    ("core.contact_force", force), ("render_top", top_ms),
                    ("render_wrist", wrist_ms))])
    print(f"\nmachine load (1, 5, 15 min): {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
