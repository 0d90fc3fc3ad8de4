"""Snapshots of the whole simulated state: everything that affects the next trial.

mj_getState(mjSTATE_INTEGRATION) holds the time, positions and velocities (cables, clip lips,
hand, pads), actuation, mocap poses, the active equality constraints and the solver's warm
start (qacc_warmstart); contacts are recomputed from the positions by mj_forward on restore,
so a restored world steps exactly as it did from the saved instant. The equality constraints'
model data (the grasp weld's body and anchor) and the world's grasp and commanded joints are
saved beside it. The sensor noise stream is not part of a state: it is seeded per trial
(World.seed_noise).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

if TYPE_CHECKING:
    from .world import World

_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


@dataclass(frozen=True)
class WorldState:
    physics: np.ndarray       # mj_getState(INTEGRATION): time, qpos, qvel, act, warm start, ...
    eq_obj1: np.ndarray       # (neq,) model.eq_obj1id: the constraints' first bodies
    eq_obj2: np.ndarray       # (neq,) model.eq_obj2id: e.g. the cable segment the weld holds
    eq_data: np.ndarray       # (neq, mjNEQDATA) model.eq_data: anchors, relative poses
    grasped: str | None       # grasped cable name
    joints: np.ndarray        # (7,) [rad] commanded joints


def capture_state(world: World) -> WorldState:
    m, d = world.model, world.data
    physics = np.empty(mujoco.mj_stateSize(m, _SPEC))
    mujoco.mj_getState(m, d, physics, _SPEC)
    return WorldState(physics=physics, eq_obj1=m.eq_obj1id.copy(), eq_obj2=m.eq_obj2id.copy(),
                      eq_data=m.eq_data.copy(), grasped=world.grasped,
                      joints=world.joint_positions)


def restore_state(world: World, state: WorldState) -> None:
    m, d = world.model, world.data
    mujoco.mj_resetData(m, d)
    mujoco.mj_setState(m, d, state.physics, _SPEC)
    m.eq_obj1id[:] = state.eq_obj1
    m.eq_obj2id[:] = state.eq_obj2
    m.eq_data[:] = state.eq_data
    world.grasped = state.grasped
    world._q = state.joints.copy()
    mujoco.mj_forward(m, d)
