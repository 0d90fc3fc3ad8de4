"""A real World that also records, after every physics step, what the tests check along a path.

Not a mock: the physics is the World's; `ProbedWorld.step` only reads the state after it.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from harness_learning.robot.config import default_robot_config
from harness_learning.sim import SimulationFault, World

IK_TIME_LIMIT = 0.1  # [s] the tests' IK budget: a loaded CI machine must not fail a plan


def patient_robot():
    """config/robot.yaml with a generous IK wall-clock budget (the only change)."""
    robot = default_robot_config()
    kin = dataclasses.replace(robot.kinematics, ik_time_limit=IK_TIME_LIMIT)
    return dataclasses.replace(robot, kinematics=kin)


class ProbedWorld(World):
    """World recording per step (while `probing`): time [s], the tared noise-free wrench (6,)
    [N, N·m] in the sensor frame, the deepest contact penetration [m], each clip's lip
    deflection [m], the two pads' normal forces [N] and then what `extra()` returns."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("robot", patient_robot())
        super().__init__(*args, **kwargs)
        self.probing = False
        self.rows: list[np.ndarray] = []
        self.extra = None  # optional callable(): a (k,) array appended to each row

    def step(self, q_command: np.ndarray, n: int = 1) -> None:
        if not self.probing:
            super().step(q_command, n)
            return
        for _ in range(n):  # n > 1 only holds a pose (runner settle): steps of the same q
            super().step(q_command, 1)
            if self.probing:
                self.rows.append(np.r_[self.time, self._raw_wrench() - self._tare,
                                       self.contact_penetration(),
                                       [self.clip_deflection(c) for c in self.board.clips],
                                       self.pad_forces(),
                                       [] if self.extra is None else self.extra()])

    def start_probe(self) -> None:
        self.rows, self.probing = [], True

    def stop_probe(self) -> np.ndarray:
        """(steps, 1 + 6 + 1 + clips + 2) rows recorded since start_probe."""
        self.probing = False
        return np.array(self.rows)


# ---- pulls on a held bundle from perturbed start states ------------------------------------
#: Pull directions in the sensor frame (x along the held bundle, y across the pads, z along
#: the fingers towards their tips). ACROSS: those that must not free the bundle (along it,
#: it slides through the pads: that is the grasp's job).
PULLS = {"+pad normal": (0.0, 1.0, 0.0), "-pad normal": (0.0, -1.0, 0.0),
         "out of the fingertips": (0.0, 0.0, 1.0), "into the fingers": (0.0, 0.0, -1.0),
         "+along the bundle": (1.0, 0.0, 0.0), "-along the bundle": (-1.0, 0.0, 0.0)}
ACROSS = ("+pad normal", "-pad normal", "out of the fingertips", "into the fingers")


def axis_distance(world, cable: str, p: np.ndarray) -> float:
    """[m] from p to the cable's axis polyline."""
    pts = world.cable_points(cable)
    a, b = pts[:-1], pts[1:]
    t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1)))


def segment_at_grip(world, cable: str) -> int:
    """Body id of the cable's segment passing the grip point (between the pads)."""
    p = world.grip_point()
    pts = world.cable_points(cable)
    a, b = pts[:-1], pts[1:]
    t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
    seg = int(np.argmin(np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1)))
    return int(world._cables[cable][seg])


def nudge(world, scale: float, seed: int) -> None:
    """Move every qpos entry by a Gaussian of std `scale` [m, rad] (quaternions renormalised)
    and recompute the derived quantities: a start state as another machine's last bits might
    leave it."""
    m, d = world.model, world.data
    d.qpos[:] += np.random.default_rng(seed).normal(0.0, scale, m.nq)
    mujoco.mj_normalizeQuat(m, d.qpos)
    mujoco.mj_forward(m, d)


@dataclasses.dataclass(frozen=True)
class PullOutcome:
    diverged: str | None    # the SimulationFault's warning, None if the world stayed sound
    distance: float         # [m] grip point to the bundle's axis after the pull (nan: diverged)
    pad_forces: np.ndarray  # (2,) [N] after the pull and the rest (zeros: diverged)
    limit: float            # [m] the distance from which the bundle counts as freed

    @property
    def freed(self) -> bool:
        """Out of the fingers: beyond a radius + the pads' travel + 1 mm from the grip point,
        or no longer squeezed by both pads (> 1 N each)."""
        return self.diverged is None and (self.distance >= self.limit
                                          or not np.all(self.pad_forces > 1.0))

    @property
    def margin(self) -> float:
        """[m] how far the bundle stayed inside the freed limit (negative: freed)."""
        return self.limit - self.distance


def pull_held_bundle(world, force: float, direction: str, seconds: float = 0.3,
                     rest: float = 0.1) -> PullOutcome:
    """Pull the held bundle with `force` [N] along PULLS[direction] (sensor frame, as the
    fingers stand now) at the grip point (the force and its moment at the centre of mass of the
    segment passing between the pads) for `seconds`, then let go and hold `rest` [s] more; the
    arm holds still. A SimulationFault of the world is reported as `diverged`."""
    d = world.data
    cable = world.grasped
    R = d.xmat[world._fingers].reshape(3, 3)
    f = force * (R @ np.asarray(PULLS[direction]))
    p = world.grip_point()
    body = segment_at_grip(world, cable)
    limit = 0.5 * world.board.cables[cable].diameter + world.board.fingers.pad_travel + 0.001
    try:
        d.xfrc_applied[body, :3] = f
        d.xfrc_applied[body, 3:] = np.cross(p - d.xipos[body], f)
        world.step(world.joint_positions, n=max(1, round(seconds / world.dt)))
        d.xfrc_applied[body] = 0.0
        world.step(world.joint_positions, n=max(1, round(rest / world.dt)))
    except SimulationFault as fault:
        return PullOutcome(fault.warning, math.nan, np.zeros(2), limit)
    finally:
        d.xfrc_applied[body] = 0.0
    return PullOutcome(None, axis_distance(world, cable, world.grip_point()),
                       world.pad_forces(), limit)
