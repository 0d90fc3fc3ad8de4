"""A real World that also records, after every physics step, what the tests check along a path.

Not a mock: the physics is the World's; `ProbedWorld.step` only reads the state after it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from harness_learning.robot.config import default_robot_config
from harness_learning.sim import World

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
