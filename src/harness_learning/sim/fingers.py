"""The fingers' transport grasp (thesis ch. 2.4): pads the bundle slides through, rigid strikers.

Friction grasp (fingers.grasp = "friction", the default): two compliant pads on spring-loaded
slide joints across the bundle squeeze it with fingers.pad_preload [N] and hold it by MuJoCo
contact friction (fingers.pad_friction); the bundle slides along its axis through them when
pulled harder than 2 · preload · friction. A closed pad yields outwards by fingers.pad_travel
at most (then the finger is rigid); the lower strikers (lips on the pads) and the upper striker
keep the bundle between the pads. Open pads are held on their outer stops by their motors and
touch nothing; closed ones touch only the grasped bundle (per-cable contact bits), so that the
fingers can reach into the clips over the bundles already routed.

Weld grasp (fingers.grasp = "weld", for tests): a weld between the fingers and the nearest
cable segment; the bundle cannot slide.

Frames: the pads' frame is the sensor frame (x along the held bundle, y across the pads, z
along the fingers); points in panda_link0. Units: m, N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from .model import PAD_SIDES, cable_contact_bit, largest_radius, pad_spring_ref

if TYPE_CHECKING:
    from .world import World


@dataclass(frozen=True)
class GraspResult:
    """Outcome of World.grasp(): truthy when a bundle is held; message says why not."""

    success: bool
    message: str
    cable: str | None = None

    def __bool__(self) -> bool:
        return self.success


def _mat_to_quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return q


class Fingers:
    """The grasp of one World: closes, opens and reports the pads (see the module doc)."""

    def __init__(self, world: World) -> None:
        self.w = world
        m, board = world.model, world.board
        self.friction = board.fingers.grasp == "friction"
        self.grasp_eq = m.equality("grasp").id
        if not self.friction:
            return
        names = ("striker_top", *(f"{k}_{s}" for s, _ in PAD_SIDES for k in ("pad", "striker")))
        self.pad_geoms = np.array([m.geom(g).id for g in names])
        self.pad_ids = [m.geom(f"pad_{s}").id for s, _ in PAD_SIDES]
        self.pad_bodies = np.unique(m.geom_bodyid[self.pad_geoms])
        self.pad_joints = np.array([m.joint(f"pad_{s}").id for s, _ in PAD_SIDES])
        self.pad_qpos = m.jnt_qposadr[self.pad_joints]
        # 1.5 × the spring's pull on an open pad, set for the thinnest bundle.
        thinnest = 0.5 * min(c.diameter for c in board.cables.values())
        self.open_force = 1.5 * board.fingers.pad_stiffness * pad_spring_ref(board, thinnest)

    # ---- closing and opening ----------------------------------------------------------------
    def grasp(self) -> GraspResult:
        if not self.friction:
            return self._weld()
        name, why = self.bundle_between_pads()
        if name is None:
            return GraspResult(False, why)
        self.configure(name)
        self.w.data.ctrl[:] = 0.0  # the pad springs close the pads on the bundle
        return GraspResult(True, f"pads closed on {name}", name)

    def release(self) -> None:
        self.w.data.eq_active[self.grasp_eq] = 0
        if self.friction:
            self.configure(None)
            self.w.data.ctrl[:] = -self.open_force  # motors hold the pads on their open stops

    def configure(self, cable: str | None) -> None:
        """Pads and strikers touch only `cable` (nothing when None: open); pad springs and
        stops set for its radius. Model fields: World.restore_state re-applies them."""
        if not self.friction:
            return
        m, board = self.w.model, self.w.board
        bit = 0 if cable is None else cable_contact_bit(list(board.cables).index(cable))
        m.geom_conaffinity[self.pad_geoms] = bit
        m.body_conaffinity[self.pad_bodies] = bit  # the broad phase filters by body first
        if cable is None:
            m.jnt_range[self.pad_joints, 0] = 0.0
            return
        f = board.fingers
        r = 0.5 * board.cables[cable].diameter
        m.qpos_spring[self.pad_qpos] = pad_spring_ref(board, r)
        # The gripper closes to the bundle's width plus the pads' travel: a pad pushed outwards
        # by more than pad_travel meets the rigid finger (the strikers cannot be spread).
        m.jnt_range[self.pad_joints, 0] = max(0.0, 0.5 * f.gap - r - f.pad_travel)

    # ---- what lies between the pads ---------------------------------------------------------
    def bundle_between_pads(self) -> tuple[str | None, str]:
        """(cable, "") of the bundle lying between the open pads and strikers, or (None, why)."""
        w, f = self.w, self.w.board.fingers
        p = w.grip_point()
        R = w.data.xmat[w._fingers].reshape(3, 3)
        best: tuple[float, str, float, float] | None = None
        for name in w.board.cables:
            pts = w.cable_points(name)
            fine = np.vstack([pts[:-1] + s * (pts[1:] - pts[:-1]) for s in np.linspace(0, 1, 10)])
            local = (fine - p) @ R  # sensor frame: x along the pads, y across, z along fingers
            local = local[np.abs(local[:, 0]) <= 0.5 * f.pad_size[0]]
            if len(local):
                dist = np.hypot(local[:, 1], local[:, 2])
                i = int(np.argmin(dist))
                if best is None or dist[i] < best[0]:
                    best = (float(dist[i]), name, float(local[i, 1]), float(local[i, 2]))
        if best is None or best[0] > 0.5 * f.gap:
            near = "" if best is None else f" (nearest axis: {best[1]}, {best[0] * 1e3:.1f} mm)"
            return None, f"no bundle between the fingers{near}"
        _, name, y, z = best
        r = 0.5 * w.board.cables[name].diameter
        free_y = 0.5 * f.gap - f.striker_length - r
        if abs(y) > free_y:
            return None, (f"bundle {name} lies {y * 1e3:.1f} mm off the fingers' centre across "
                          f"the pads: the open strikers pass at most {free_y * 1e3:.1f} mm")
        free_z = largest_radius(w.board) + f.striker_clearance - r + 0.0005
        if abs(z) > free_z:
            return None, (f"bundle {name} lies {z * 1e3:.1f} mm off the grip point along the "
                          f"fingers: between the strikers at most {free_z * 1e3:.1f} mm")
        return name, ""

    def pad_forces(self) -> np.ndarray:
        """(2,) [N] summed normal force of each pad's contacts (zeros for the weld grasp)."""
        out = np.zeros(2)
        if not self.friction:
            return out
        m, d = self.w.model, self.w.data
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            for k, g in enumerate(self.pad_ids):
                if g in (c.geom1, c.geom2):
                    mujoco.mj_contactForce(m, d, i, f6)
                    out[k] += f6[0]
        return out

    # ---- weld grasp (tests) -----------------------------------------------------------------
    def _nearest_segment(self, p: np.ndarray) -> tuple[str, int, float]:
        w = self.w
        best = ("", -1, math.inf)
        for name, bodies in w._cables.items():
            a = w.data.xpos[bodies]
            axis = w.data.xmat[bodies].reshape(-1, 3, 3)[:, :, 0]
            t = np.clip(np.einsum("ij,ij->i", p - a, axis), 0.0, w._seg_len[name])
            dist = np.linalg.norm(a + t[:, None] * axis - p, axis=1)
            i = int(np.argmin(dist))
            if dist[i] < best[2]:
                best = (name, i, float(dist[i]))
        return best

    def _weld(self) -> GraspResult:
        w = self.w
        m, d = w.model, w.data
        p = w.grip_point()
        name, seg, dist = self._nearest_segment(p)
        radius = w.board.fingers.grasp_radius
        if dist > radius:
            return GraspResult(False, f"no bundle between the fingers (nearest axis: {name}, "
                                      f"{dist * 1e3:.1f} mm; the weld grasp takes {radius} m)")
        body = w._cables[name][seg]
        R1 = d.xmat[w._fingers].reshape(3, 3)
        R2 = d.xmat[body].reshape(3, 3)
        e = self.grasp_eq
        m.eq_obj2id[e] = body
        m.eq_data[e, 0:3] = R2.T @ (p - d.xpos[body])  # grip point in the segment frame
        m.eq_data[e, 3:6] = R1.T @ (p - d.xpos[w._fingers])  # grip point in the fingers frame
        m.eq_data[e, 6:10] = _mat_to_quat(R1.T @ R2)
        m.eq_data[e, 10] = 1.0
        d.eq_active[e] = 1
        return GraspResult(True, f"welded to {name}", name)
