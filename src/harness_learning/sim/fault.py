"""Divergence guard of the simulated world: MuJoCo's own warnings turned into an exception.

MuJoCo does not fail loudly when a simulation blows up. On a NaN, infinite or huge (> 1e10)
acceleration, velocity or position (mj_checkAcc / mj_checkVel / mj_checkPos) it prints a
warning, resets the whole mjData to the model's initial pose (mj_resetData: cables straight,
time 0) and carries on; when the contact or constraint arena is full it drops contacts. Either
way the steps that follow simulate a different world than the caller thinks.

`DivergenceGuard` notices these: MuJoCo counts every warning in `data.warning[i].number`; the
guard keeps a copy of the counters and compares their bytes after each physics step (about
0.3 µs, against ~220 µs for one step of the harness board). A change in one of the WATCHED
counters raises `SimulationFault` naming the warning, the physics step and the simulated time.
The world is left as MuJoCo left it (reset, if it reset it); the guard stays tripped, so that
every later step raises as well, until the caller restores a saved state (World.restore_state
re-arms it).
"""

from __future__ import annotations

import mujoco
import numpy as np

#: The warnings that mean the simulated state is no longer the one the caller set up.
WATCHED = ("mjWARN_BADQACC", "mjWARN_BADQVEL", "mjWARN_BADQPOS", "mjWARN_CONTACTFULL",
           "mjWARN_CNSTRFULL")
#: What each one means, for the message.
MEANING = {
    "mjWARN_BADQACC": "NaN, Inf or huge acceleration: MuJoCo reset the world to its initial pose",
    "mjWARN_BADQVEL": "NaN, Inf or huge velocity: MuJoCo reset the world to its initial pose",
    "mjWARN_BADQPOS": "NaN, Inf or huge position: MuJoCo reset the world to its initial pose",
    "mjWARN_CONTACTFULL": "contact arena full: contacts were dropped",
    "mjWARN_CNSTRFULL": "constraint arena full: constraints were dropped",
}
#: Warnings whose info (data.warning[i].lastinfo) is a DOF index / a qpos index.
DOF_INFO = ("mjWARN_BADQACC", "mjWARN_BADQVEL")
QPOS_INFO = ("mjWARN_BADQPOS",)


class SimulationFault(RuntimeError):  # noqa: N818 (a fault of the simulation, not an error)
    """The physics diverged (or dropped contacts): `warning` (MuJoCo's warning name), `step`
    (the world's physics step index at which it happened, 1 = the world's first step), `time`
    [s] (the simulated time at the start of that step, the "Time =" of MuJoCo's own warning).
    The world is not usable until a saved state is restored."""

    def __init__(self, warning: str, step: int, time: float, detail: str = "") -> None:
        self.warning = warning
        self.step = int(step)
        self.time = float(time)
        text = f"simulation fault: {warning} at physics step {self.step}, t = {self.time:.4f} s"
        super().__init__(f"{text} ({detail})" if detail else text)


class DivergenceGuard:
    """Watches one mjData's warning counters (see the module doc)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model = model
        self._numbers = data.warning.number  # a view: MuJoCo's counters, updated in place
        self._lastinfo = data.warning.lastinfo
        self._index = {name: int(getattr(mujoco.mjtWarning, name)) for name in WATCHED}
        self.fault: SimulationFault | None = None
        self.rearm()

    def rearm(self) -> None:
        """Take the current counters as seen and forget a fault (after a state is restored)."""
        self._seen = self._numbers.copy()
        self._seen_bytes = self._numbers.tobytes()
        self.fault = None

    def changed(self) -> bool:
        """True if any warning counter moved since the last check (the cheap per-step test)."""
        return self._numbers.tobytes() != self._seen_bytes

    def refusal(self, step: int, time: float) -> SimulationFault:
        """The fault to raise for a step asked of a world that faulted and was not restored."""
        f = self.fault
        assert f is not None
        return SimulationFault(f.warning, step, time, f"the world faulted at step {f.step}, "
                               f"t = {f.time:.4f} s and was not restored since")

    def check(self, step: int, time: float) -> SimulationFault | None:
        """After a physics step whose counters `changed()`: the SimulationFault to raise if a
        watched counter moved since the last check (step: the step's index, time [s]: the
        simulated time at its start), else None. The guard then stays tripped (`fault`)."""
        # MuJoCo's reset zeroes every counter and then counts the bad value once: a counter
        # that differs from the last check (not only one that grew) is a new warning.
        moved = [name for name, i in self._index.items() if self._numbers[i] != self._seen[i]]
        self._seen = self._numbers.copy()
        self._seen_bytes = self._numbers.tobytes()
        if not moved:
            return None  # another warning (e.g. a bad control value): not a divergence
        name = moved[0]
        info = int(self._lastinfo[self._index[name]])
        detail = MEANING[name]
        if name in DOF_INFO and 0 <= info < self.model.nv:
            joint = int(self.model.dof_jntid[info])
            detail += f"; first bad value at DOF {info} ({self._joint_name(joint)})"
        elif name in QPOS_INFO and 0 <= info < self.model.nq:
            joint = int(np.searchsorted(self.model.jnt_qposadr, info, side="right") - 1)
            detail += f"; first bad value at qpos {info} ({self._joint_name(joint)})"
        self.fault = SimulationFault(name, step, time, detail)
        return self.fault

    def _joint_name(self, joint: int) -> str:
        m = self.model
        name = m.joint(joint).name or str(joint)
        body = m.body(int(m.jnt_bodyid[joint])).name
        return f"joint {name} of body {body}"


def finite_state(data: mujoco.MjData) -> bool:
    """True if positions, velocities and accelerations are all finite."""
    return bool(np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
                and np.isfinite(data.qacc).all())
