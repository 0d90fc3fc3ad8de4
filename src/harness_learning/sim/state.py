"""Snapshots of the whole simulated state (physics, grasp, commanded joints)."""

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
    physics: np.ndarray       # mj_getState(INTEGRATION): time, qpos, qvel, mocap, eq_active
    grasp_body: int           # body id the grasp weld attaches to
    grasp_data: np.ndarray    # the weld's eq_data (anchor, relative pose)
    grasped: str | None       # grasped cable name
    joints: np.ndarray        # (7,) [rad] commanded joints


def capture_state(world: World) -> WorldState:
    m, d = world.model, world.data
    physics = np.empty(mujoco.mj_stateSize(m, _SPEC))
    mujoco.mj_getState(m, d, physics, _SPEC)
    e = world._grasp_eq
    return WorldState(physics=physics, grasp_body=int(m.eq_obj2id[e]),
                      grasp_data=m.eq_data[e].copy(), grasped=world.grasped,
                      joints=world.joint_positions)


def restore_state(world: World, state: WorldState) -> None:
    m, d = world.model, world.data
    mujoco.mj_resetData(m, d)
    mujoco.mj_setState(m, d, state.physics, _SPEC)
    e = world._grasp_eq
    m.eq_obj2id[e] = state.grasp_body
    m.eq_data[e] = state.grasp_data
    world.grasped = state.grasped
    world._q = state.joints.copy()
    mujoco.mj_forward(m, d)
