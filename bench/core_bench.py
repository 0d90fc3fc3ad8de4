"""Benchmarks of the C++ core, measured side by side in one run.

1. Force resampling (DESIGN §7, equal bins) of N_s samples to N_r = 1000: core.resample_forces
   against a vectorised numpy implementation (np.add.reduceat over the bin edges).
2. Inverse kinematics on TRAC-IK's protocol (trac_ik_examples/src/ik_tests.cpp): random reachable
   poses (FK of uniformly random joints within the limits), every solve seeded at the
   joint-limit midpoint, a 5 ms budget per solve, success at 1e-5 m and 1e-5 rad. Two solvers
   on the same poses in the same run:
   - core: PandaKinematics.inverse with config/robot.yaml's kinematics settings;
   - KDL: PyKDL's ChainIkSolverPos_NR_JL (pinv velocity solver, eps = 1e-5, one Newton step per
     call, called again from its last answer until it converges or the budget is spent, as
     TRAC-IK's test does), on a KDL chain built from the modified DH table of DESIGN.md and
     the tool offsets of robot.yaml (its FK is checked against the core's first).
   Success is not the solver's own claim: every answer is checked by an independent numpy FK
   of the same DH table (position error norm [m], rotation angle [rad]) and must be within the
   joint limits. Times are wall clock around the Python call (the KDL loop's Python overhead,
   about 1 us per step, is inside its time).

Each comparison prints a markdown table. --quick: the same code path with 200 IK poses, 100 FK
checks and shorter timing loops (a few seconds).

Run: python bench/core_bench.py [--ik-poses 10000] [--seed 0] [--quick]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field

import numpy as np

from harness_learning import core
from harness_learning.robot.config import ToolConfig, default_robot_config
from harness_learning.robot.description import panda_kinematics

# Modified (Craig) DH table of the Panda (DESIGN.md "Robot facts") and the flange offset [m, rad].
DH_A = (0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088)
DH_D = (0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0)
DH_ALPHA = (0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2)
FLANGE_D = 0.107
POSITION_TOLERANCE = 1e-5  # [m]
ORIENTATION_TOLERANCE = 1e-5  # [rad]
TIME_LIMIT = 0.005  # [s] per solve (TRAC-IK's protocol)
QUICK_IK_POSES = 200  # IK poses with --quick
QUICK_FK_CHECKS = 100  # random joint vectors of the FK agreement check with --quick
QUICK_MIN_TIME = 0.02  # [s] timing loop of one resampling measurement with --quick (else 0.2)


def print_table(header: list[str], rows: list[list[str]]) -> None:
    """A markdown table: header, separator, one line per row."""
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


def numpy_resample(forces: np.ndarray, n_r: int = 1000) -> np.ndarray:
    """Vectorised numpy reference of DESIGN §7 for N_s ≥ N_r [N]: equal bins, bin j the mean
    of samples ⌊j·N_s/N_r⌋ … ⌊(j+1)·N_s/N_r⌋ − 1."""
    edges = np.arange(n_r + 1) * len(forces) // n_r
    return np.add.reduceat(forces, edges[:-1]) / np.diff(edges)


def per_call(fn, arg: np.ndarray, repeats: int = 7, min_time: float = 0.2) -> float:
    """Best-of-`repeats` time per call [s], each repeat looping for ≥ min_time / 10."""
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


def bench_resampling(rng: np.random.Generator, min_time: float = 0.2) -> None:
    """C++ against numpy resampling; each time the best of 7 loops of >= min_time / 10 [s]."""
    print("== resample_forces to N_r = 1000, equal bins (best of 7, per call)")
    rows = []
    for n_s in (2_999, 10_000, 100_000):
        forces = rng.uniform(0.0, 20.0, size=n_s)
        np.testing.assert_allclose(core.resample_forces(forces), numpy_resample(forces), rtol=1e-12)
        t_cpp = per_call(core.resample_forces, forces, min_time=min_time)
        t_np = per_call(numpy_resample, forces, min_time=min_time)
        rows.append([str(n_s), f"{t_cpp * 1e6:.1f}", f"{t_np * 1e6:.1f}", f"{t_np / t_cpp:.2f}"])
    print_table(["N_s", "C++ [us]", "numpy [us]", "numpy/C++"], rows)


def dh(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    """Craig's modified DH transform RotX(alpha) TransX(a) RotZ(theta) TransZ(d)."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st, 0.0, a],
                     [st * ca, ct * ca, -sa, -d * sa],
                     [st * sa, ct * sa, ca, d * ca],
                     [0.0, 0.0, 0.0, 1.0]])


def dh_fk(q: np.ndarray, tool: ToolConfig) -> np.ndarray:
    """(4, 4) TCP pose in panda_link0 from the DH table and the tool offsets: the checker."""
    t = np.eye(4)
    for i in range(7):
        t = t @ dh(DH_A[i], DH_D[i], DH_ALPHA[i], q[i])
    t = t @ dh(0.0, FLANGE_D, 0.0, 0.0)
    t = t @ dh(0.0, tool.ft_sensor_thickness, 0.0, tool.flange_to_sensor_yaw)
    return t @ dh(0.0, tool.tcp_depth, 0.0, 0.0)


def pose_errors(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(position error norm [m], rotation angle [rad]) between two 4x4 poses."""
    r = a[:3, :3].T @ b[:3, :3]
    sin = 0.5 * np.linalg.norm([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    angle = float(np.arctan2(sin, (np.trace(r) - 1.0) / 2.0))
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), angle


class KdlSolver:
    """ChainIkSolverPos_NR_JL on a chain built from the DH table, run as TRAC-IK's test does."""

    def __init__(self, tool: ToolConfig, lower: np.ndarray, upper: np.ndarray, eps: float):
        import PyKDL  # Debian python3-pykdl (scripts/apt-packages.txt)

        self.kdl = kdl = PyKDL
        chain = kdl.Chain()
        for i in range(7):  # RotX(alpha) TransX(a) fixed, then RotZ(q) TransZ(d)
            fixed = kdl.Frame(kdl.Rotation.RotX(DH_ALPHA[i]), kdl.Rotation.RotX(DH_ALPHA[i])
                              * kdl.Vector(DH_A[i], 0.0, 0.0))
            chain.addSegment(kdl.Segment(kdl.Joint(kdl.Joint.Fixed), fixed))
            chain.addSegment(kdl.Segment(kdl.Joint(kdl.Joint.RotZ),
                                         kdl.Frame(kdl.Vector(0.0, 0.0, DH_D[i]))))
        tool_z = FLANGE_D + tool.ft_sensor_thickness + tool.tcp_depth
        chain.addSegment(kdl.Segment(kdl.Joint(kdl.Joint.Fixed), kdl.Frame(
            kdl.Rotation.RotZ(tool.flange_to_sensor_yaw), kdl.Vector(0.0, 0.0, tool_z))))
        self.chain = chain
        self.lower, self.upper = self._array(lower), self._array(upper)
        self.fk = kdl.ChainFkSolverPos_recursive(chain)
        self.vel = kdl.ChainIkSolverVel_pinv(chain)
        self.ik = kdl.ChainIkSolverPos_NR_JL(chain, self.lower, self.upper, self.fk, self.vel,
                                             1, eps)

    def _array(self, values: np.ndarray):
        out = self.kdl.JntArray(len(values))
        for j, v in enumerate(values):
            out[j] = float(v)
        return out

    def _frame(self, t: np.ndarray):
        kdl = self.kdl
        rot = kdl.Rotation(*(float(v) for v in t[:3, :3].reshape(-1)))
        return kdl.Frame(rot, kdl.Vector(*(float(v) for v in t[:3, 3])))

    def forward(self, q: np.ndarray) -> np.ndarray:
        frame = self.kdl.Frame()
        self.fk.JntToCart(self._array(q), frame)
        t = np.eye(4)
        for r in range(3):
            t[r, 3] = frame.p[r]
            for c in range(3):
                t[r, c] = frame.M[r, c]
        return t

    def solve(self, target: np.ndarray, seed: np.ndarray, time_limit: float,
              clock=time.perf_counter) -> tuple[bool, np.ndarray]:
        """(claimed success, joints [rad]): one NR step per call from the last answer until
        `time_limit` [s] of `clock` (wall: perf_counter, CPU: thread_time) has passed."""
        goal = self._frame(target)
        q_in, q_out = self._array(seed), self._array(seed)
        t0 = clock()
        while True:
            rc = self.ik.CartToJnt(q_in, goal, q_out)
            if rc >= 0 or clock() - t0 >= time_limit:
                break
            q_in, q_out = q_out, q_in
        return rc >= 0, np.array([q_out[j] for j in range(q_out.rows())])


@dataclass
class IkTally:
    """Wall and CPU solve times [s], claimed and verified successes, worst verified errors
    [m, rad], and the failures' causes (the core's error messages)."""

    name: str
    times: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    claimed: int = 0
    verified: int = 0
    worst: tuple[float, float] = (0.0, 0.0)
    timed_out: int = 0
    ok: list[bool] = field(default_factory=list)

    def add(self, seconds: tuple[float, float], claimed: bool, q: np.ndarray | None,
            target: np.ndarray, tool: ToolConfig, lower: np.ndarray, upper: np.ndarray) -> None:
        self.times.append(seconds[0])
        self.cpu.append(seconds[1])
        self.ok.append(False)
        if not claimed or q is None:
            return
        self.claimed += 1
        pos, rot = pose_errors(dh_fk(q, tool), target)
        within = bool(np.all(q >= lower - 1e-12) and np.all(q <= upper + 1e-12))
        if pos <= POSITION_TOLERANCE and rot <= ORIENTATION_TOLERANCE and within:
            self.verified += 1
            self.ok[-1] = True
            self.worst = (max(self.worst[0], pos), max(self.worst[1], rot))

    def row(self, n: int) -> list[str]:
        t = np.asarray(self.times) * 1e3
        ok, claimed = 100.0 * self.verified / n, 100.0 * self.claimed / n
        in_cpu = 100.0 * np.count_nonzero(np.asarray(self.ok) & (np.asarray(self.cpu)
                                                                <= TIME_LIMIT)) / n
        return [self.name, f"{ok:.2f}", f"{claimed:.2f}", f"{in_cpu:.2f}",
                f"{np.median(t):.3f}", f"{np.percentile(t, 90):.3f}", f"{t.max():.3f}",
                f"{np.median(self.cpu) * 1e3:.3f}",
                f"{self.worst[0] * 1e6:.2f}", f"{self.worst[1] * 1e6:.2f}"]


def check_fk_agreement(kin, kdl_solver: KdlSolver | None, tool: ToolConfig,
                       rng: np.random.Generator, n: int = 1000) -> None:
    """Largest FK differences core vs DH checker (and KDL chain vs DH) over n random joints."""
    worst_core, worst_kdl = [0.0, 0.0], [0.0, 0.0]
    for q in rng.uniform(kin.lower, kin.upper, size=(n, 7)):
        ref = dh_fk(q, tool)
        worst_core = np.maximum(worst_core, pose_errors(kin.forward(q), ref))
        if kdl_solver is not None:
            worst_kdl = np.maximum(worst_kdl, pose_errors(kdl_solver.forward(q), ref))
    print(f"FK agreement over {n} random joint vectors: core vs DH {worst_core[0]:.1e} m, "
          f"{worst_core[1]:.1e} rad" + ("" if kdl_solver is None else
                                         f"; KDL chain vs DH {worst_kdl[0]:.1e} m, "
                                         f"{worst_kdl[1]:.1e} rad"))


def bench_ik(rng: np.random.Generator, n_poses: int, fk_checks: int = 1000) -> None:
    kin = panda_kinematics()
    tool = default_robot_config().tool
    restarts = default_robot_config().kinematics.ik_restarts
    lower, upper = np.asarray(kin.lower), np.asarray(kin.upper)
    mid = 0.5 * (lower + upper)
    try:
        kdl_solvers = [KdlSolver(tool, lower, upper, eps) for eps in (1e-5, 1e-5 / np.sqrt(3))]
    except ImportError as error:
        print(f"PyKDL unavailable ({error}): apt-get install python3-pykdl")
        kdl_solvers = []
    check_fk_agreement(kin, kdl_solvers[0] if kdl_solvers else None, tool, rng, fk_checks)
    print(f"== IK, TRAC-IK protocol: {n_poses} random reachable poses, seed = joint-limit "
          f"midpoint, {TIME_LIMIT * 1e3:g} ms per solve, success = independent FK within "
          f"{POSITION_TOLERANCE:g} m and {ORIENTATION_TOLERANCE:g} rad and the limits")
    core_tallies = [IkTally(f"core inverse, {TIME_LIMIT * 1e3:g} ms wall limit"),
                    IkTally(f"core inverse, {restarts} restarts, 1 s limit")]
    kdl_runs = [] if not kdl_solvers else [
        (kdl_solvers[0], time.perf_counter, IkTally("KDL NR_JL eps 1e-5, 5 ms wall")),
        (kdl_solvers[1], time.perf_counter, IkTally("KDL NR_JL eps 1e-5/sqrt3, 5 ms wall")),
        (kdl_solvers[1], time.thread_time, IkTally("KDL NR_JL eps 1e-5/sqrt3, 5 ms CPU"))]
    for _ in range(n_poses):
        target = dh_fk(rng.uniform(lower, upper), tool)
        for limit, tally in zip((TIME_LIMIT, 1.0), core_tallies, strict=True):
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                q, ok = kin.inverse(target, mid, time_limit=limit), True
            except ValueError as error:
                q, ok = None, False
                tally.timed_out += "time limit" in str(error)
            spent = (time.perf_counter() - t0, time.thread_time() - c0)
            tally.add(spent, ok, q, target, tool, lower, upper)
        for solver, clock, tally in kdl_runs:
            t0, c0 = time.perf_counter(), time.thread_time()
            ok, q = solver.solve(target, mid, TIME_LIMIT, clock)
            spent = (time.perf_counter() - t0, time.thread_time() - c0)
            tally.add(spent, ok, q, target, tool, lower, upper)
    print_table(["solver", "ok [%]", "claim [%]", "ok<=5cpu", "med [ms]", "p90 [ms]",
                 "max [ms]", "cpu med", "pos [um]", "rot [urad]"],
                [tally.row(n_poses) for tally in [*core_tallies, *(run[2] for run in kdl_runs)]])
    print("ok: verified by the independent FK; claim: the solver said it converged; ok<=5cpu:"
          " verified and within 5 ms of this thread's CPU time (what an unloaded machine"
          " would solve in the 5 ms budget); med/p90/max: wall clock [ms]; cpu med: CPU time"
          " [ms]; pos/rot: worst verified error")
    for tally in core_tallies:
        failed = n_poses - tally.claimed
        print(f"{tally.name}: {failed} failures, {tally.timed_out} of them at the time limit")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ik-poses", type=int, default=None,
                        help=f"random poses for IK (default 10000; {QUICK_IK_POSES} with --quick)")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--skip-resampling", action="store_true", help="only the IK benchmark")
    parser.add_argument("--quick", action="store_true",
                        help=f"the same code path, {QUICK_IK_POSES} IK poses, {QUICK_FK_CHECKS} "
                        "FK checks, shorter timing loops (a few seconds)")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    if not args.skip_resampling:
        bench_resampling(rng, QUICK_MIN_TIME if args.quick else 0.2)
    bench_ik(rng, args.ik_poses or (QUICK_IK_POSES if args.quick else 10_000),
             QUICK_FK_CHECKS if args.quick else 1000)


if __name__ == "__main__":
    main()
