"""The simulated harness world: MuJoCo physics of the board, cables, clips, fingers and sensors.

Frames: every pose and point is in panda_link0 (z = 0 is the table top) unless stated; the
wrench is in the F/T sensor frame (z along the fingers). Units: m, rad, s, N, N·m.
The arm is kinematic: a mocap body follows FK of the commanded joints exactly and pulls the
hand (flange, sensor and the child "fingers") along through a stiff weld, so that the fingers
are a moving body whose contacts carry friction. Grasp "friction" (default): two sprung pads
squeeze the bundle and the bundle slides through them (thesis ch. 2.4); grasp "weld": glued.
Every physics step goes through `_advance`, which checks MuJoCo's warning counters after it
(sim.fault): a diverging simulation raises SimulationFault instead of being silently reset.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from harness_learning.common.rotations import matrix_to_quaternion, rotation_z, to_wxyz
from harness_learning.robot.config import RobotConfig, default_robot_config, load_robot_config

from .config import BoardConfig, load_board_config
from .fault import DivergenceGuard, SimulationFault, finite_state
from .fingers import Fingers, GraspResult
from .model import build_model, cable_body_names, clip_lip_length, clip_top
from .state import WorldState, capture_state, restore_state

NOISE_BLOCK = 1000  # sensor noise samples drawn per generator call


def _mat_to_quat(R: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternion of a 3×3 rotation matrix."""
    return to_wxyz(matrix_to_quaternion(R))


class World:
    """The MuJoCo harness board behind the robot's interface (see contract.md)."""

    def __init__(self, board: BoardConfig, robot: RobotConfig | None = None, seed: int = 0,
                 noise: bool = True, kinematics: Any = None) -> None:
        self.board = board
        self.robot = robot or default_robot_config()  # config/robot.yaml, read once
        self.tool = self.robot.tool
        if kinematics is None:  # configured by robot.yaml's kinematics (IK budget, steps)
            from harness_learning.robot.description import panda_kinematics
            kinematics = panda_kinematics(self.robot)
        self.kinematics = kinematics
        self.model, self.xml = build_model(board, self.tool)
        self.data = mujoco.MjData(self.model)
        self._guard = DivergenceGuard(self.model, self.data)
        self.steps = 0  # physics steps taken by this world (SimulationFault.step counts them)
        self.noise = noise
        self._rng = np.random.default_rng(seed)
        s = board.sensor
        self._bias = np.asarray(s.bias, dtype=float)
        self._noise_std = np.array([s.force_noise] * 3 + [s.torque_noise] * 3)
        self._noise = np.zeros((0, 6))
        self._noise_next = 0
        m = self.model
        self._mocap = m.body("flange_target").mocapid[0]
        hand = m.joint("hand")
        self._hand_qpos = int(hand.qposadr[0])
        self._hand_dof = int(hand.dofadr[0])
        self._grasp_eq = m.equality("grasp").id
        self._fingers = m.body("fingers").id
        self._grip_site = m.site("grip").id
        f_adr, t_adr = m.sensor("ft_force").adr[0], m.sensor("ft_torque").adr[0]
        self._ft_adr = np.r_[f_adr:f_adr + 3, t_adr:t_adr + 3]
        self._board_body = m.body("board").id
        self._board_pos0 = m.body_pos[self._board_body].copy()
        self._cables = {name: self._cable_bodies(name) for name in board.cables}
        self._seg_len = {n: c.length / c.segments for n, c in board.cables.items()}
        self._hinges = {n: (m.joint(f"{n}_hinge_l").id, m.joint(f"{n}_hinge_r").id)
                        for n in board.clips}
        self._renderers: dict[str, mujoco.Renderer] = {}
        self._board_pose = (0.0, 0.0, 0.0)
        self.grasped: str | None = None
        self._q = np.asarray(self.robot.arm.ready_pose, dtype=float)
        self._place_hand(self._flange_pose(self._q))
        self.fingers = Fingers(self)
        self.fingers.release()
        mujoco.mj_forward(m, self.data)
        self._tare = self._static_weight_reading()
        self._settle(0.3)
        self._states: dict[str, WorldState] = {}
        self.save_state("initial")

    @classmethod
    def from_files(cls, board_yaml: str | Path, robot_yaml: str | None = None,
                   seed: int = 0, noise: bool = True) -> World:
        robot = None if robot_yaml is None else load_robot_config(robot_yaml)
        return cls(load_board_config(board_yaml), robot=robot, seed=seed, noise=noise)

    # ---- time and motion --------------------------------------------------------------
    @property
    def dt(self) -> float:
        """Physics step [s]."""
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        """Simulation time [s]."""
        return float(self.data.time)

    @property
    def joint_positions(self) -> np.ndarray:
        """(7,) commanded = actual joint positions [rad] of the kinematic arm."""
        return self._q.copy()

    def _flange_pose(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self.kinematics.forward_link(q, "panda_link8"), dtype=float)

    def _place_hand(self, T: np.ndarray) -> None:
        """Put the mocap target and the hand at the flange pose T (4×4), at rest."""
        d = self.data
        quat = _mat_to_quat(T[:3, :3])
        d.mocap_pos[self._mocap] = T[:3, 3]
        d.mocap_quat[self._mocap] = quat
        d.qpos[self._hand_qpos:self._hand_qpos + 3] = T[:3, 3]
        d.qpos[self._hand_qpos + 3:self._hand_qpos + 7] = quat
        d.qvel[self._hand_dof:self._hand_dof + 6] = 0.0

    def step(self, q_command: np.ndarray, n: int = 1) -> None:
        """Set the arm's joints to q_command (7,) [rad] and advance the physics n steps; the
        fingers move from their previous pose to FK(q_command) linearly over the n steps."""
        q = np.asarray(q_command, dtype=float).reshape(-1)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q_command = {q_command!r}: expected 7 finite joint angles [rad]")
        if n < 1:
            raise ValueError(f"n = {n}: at least one step")
        T = self._flange_pose(q)
        d = self.data
        p0 = d.mocap_pos[self._mocap].copy()
        q0 = d.mocap_quat[self._mocap].copy()
        q1 = _mat_to_quat(T[:3, :3])
        if np.dot(q0, q1) < 0:
            q1 = -q1
        if n == 1:  # the runner's case: one step to the new pose
            d.mocap_pos[self._mocap] = T[:3, 3]
            d.mocap_quat[self._mocap] = q1 / np.linalg.norm(q1)
            self._advance(1)
        else:
            def move(i: int) -> None:
                s = i / n
                d.mocap_pos[self._mocap] = (1 - s) * p0 + s * T[:3, 3]
                quat = (1 - s) * q0 + s * q1
                d.mocap_quat[self._mocap] = quat / np.linalg.norm(quat)
            self._advance(n, move)
        self._q = q

    def _settle(self, seconds: float) -> None:
        self._advance(round(seconds / self.dt))

    def _advance(self, n: int, before_step: Any = None) -> None:
        """n physics steps (before_step(i), i = 1 … n, runs before step i), each checked by the
        divergence guard: SimulationFault when MuJoCo warned of a bad state or a full arena
        (the world then stays as MuJoCo left it until a state is restored)."""
        m, d, guard = self.model, self.data, self._guard
        t0, dt = d.time, m.opt.timestep
        if guard.fault is not None:
            raise guard.refusal(self.steps + 1, t0)
        for i in range(1, n + 1):
            if before_step is not None:
                before_step(i)
            mujoco.mj_step(m, d)
            if guard.changed():
                fault = guard.check(self.steps + i, t0 + (i - 1) * dt)
                if fault is not None:
                    self.steps += i
                    raise fault
        self.steps += n

    # ---- sensing ------------------------------------------------------------------------
    def _raw_wrench(self) -> np.ndarray:
        return self.data.sensordata[self._ft_adr].copy()

    def _static_weight_reading(self) -> np.ndarray:
        """The reading of the unloaded sensor with the fingers pointing straight down: the
        offset a real sensor is tared with. Subtracted from every wrench()."""
        m, d = self.model, self.data
        saved = (d.qpos.copy(), d.qvel.copy(), d.mocap_pos.copy(), d.mocap_quat.copy())
        T = np.eye(4)
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # flange z down
        T[:3, 3] = d.mocap_pos[self._mocap]
        self._place_hand(T)
        active = d.eq_active[self._grasp_eq]
        d.eq_active[self._grasp_eq] = 0
        mujoco.mj_forward(m, d)
        w = self._raw_wrench()
        d.qpos[:], d.qvel[:], d.mocap_pos[:], d.mocap_quat[:] = saved
        d.eq_active[self._grasp_eq] = active
        mujoco.mj_forward(m, d)
        return w

    def wrench(self) -> np.ndarray:
        """(6,) [Fx, Fy, Fz, Tx, Ty, Tz] [N, N·m]: what the flange exerts on the fingers at the
        sensor origin, in the sensor frame, tared with the fingers pointing down, plus the
        configured bias and (if noise) Gaussian noise."""
        w = self._raw_wrench() - self._tare + self._bias
        if self.noise:
            if self._noise_next >= len(self._noise):
                # Drawn in blocks: one generator call per NOISE_BLOCK readings (speed).
                self._noise = self._rng.normal(0.0, 1.0, (NOISE_BLOCK, 6)) * self._noise_std
                self._noise_next = 0
            w += self._noise[self._noise_next]
            self._noise_next += 1
        return w

    def seed_noise(self, seed: int) -> None:
        """Restart the sensor noise stream from `seed`: the noise of the readings that follow
        depends on the seed only, not on how many readings came before (one trial's noise)."""
        self._rng = np.random.default_rng(seed)
        self._noise_next = len(self._noise)  # the next reading draws a fresh block

    # ---- grasp --------------------------------------------------------------------------
    def grip_point(self) -> np.ndarray:
        """(3,) [m] the finger–cable contact point, d_sc along the fingers."""
        return self.data.site_xpos[self._grip_site].copy()

    def grasp(self) -> GraspResult:
        """Close the fingers (sim.fingers): the friction grasp closes the pads on the bundle
        lying between them; the weld grasp welds the nearest segment. A falsy result with the
        reason (e.g. "no bundle between the fingers") when there is nothing to hold."""
        result = self.fingers.grasp()
        if result.success:
            self.grasped = result.cable
        return result

    def release(self) -> None:
        """Open the fingers: the pads open (friction grasp) or the grasp weld is switched off."""
        self.fingers.release()
        self.grasped = None

    def pad_forces(self) -> np.ndarray:
        """(2,) [N] normal force of each pad on the bundle (zeros for the weld grasp)."""
        return self.fingers.pad_forces()

    # ---- cables and clips ---------------------------------------------------------------
    def _cable_bodies(self, name: str) -> np.ndarray:
        return np.array([self.model.body(b).id
                         for b in cable_body_names(self.board.cables[name])])

    def _check_cable(self, cable: str) -> None:
        if cable not in self._cables:
            raise KeyError(f"cable {cable!r} is not on the board (known: {sorted(self._cables)})")

    def _check_clip(self, clip: str) -> None:
        if clip not in self._hinges:
            raise KeyError(f"clip {clip!r} is not on the board (known: {sorted(self._hinges)})")

    def cable_points(self, cable: str) -> np.ndarray:
        """(segments + 1, 3) [m] points on the cable axis from the connector to the free end."""
        self._check_cable(cable)
        b = self._cables[cable]
        last = self.data.xpos[b[-1]] + self.data.xmat[b[-1]].reshape(3, 3)[:, 0] * self._seg_len[
            cable]
        return np.vstack([self.data.xpos[b], last])

    def _clip_frame(self, clip: str) -> np.ndarray:
        T = np.eye(4)
        bid = self.model.body(clip).id
        T[:3, :3] = self.data.xmat[bid].reshape(3, 3)
        T[:3, 3] = self.data.xpos[bid]
        return T

    def cable_in_clip(self, cable: str, clip: str) -> bool:
        """True if the cable axis passes through the clip's channel with the whole bundle below
        the lips (axis at least a radius − 0.5 mm under the hinge line): retained."""
        self._check_cable(cable)
        self._check_clip(clip)
        c = self.board.clips[clip]
        pts = self.cable_points(cable)
        fine = np.vstack([pts[:-1] + s * (pts[1:] - pts[:-1]) for s in np.linspace(0, 1, 8)])
        T = self._clip_frame(clip)
        local = (fine - T[:3, 3]) @ T[:3, :3]
        inside = ((np.abs(local[:, 0]) <= 0.5 * c.length)
                  & (np.abs(local[:, 1]) <= 0.5 * c.channel_width)
                  & (local[:, 2] >= c.floor)
                  & (local[:, 2] <= clip_top(c) - 0.5 * self.board.cables[cable].diameter
                     + 0.0005))
        return bool(np.any(inside))

    def clip_deflection(self, clip: str) -> float:
        """[m] the larger lip-tip displacement of the clip's two lips from their closed stop
        (either way: opened by a bundle pressed in, or levered past the stop from inside)."""
        self._check_clip(clip)
        lip = clip_lip_length(self.board.clips[clip])
        angles = [self.data.qpos[self.model.jnt_qposadr[j]] for j in self._hinges[clip]]
        return float(max(2.0 * lip * abs(math.sin(0.5 * a)) for a in angles))

    def contact_penetration(self) -> float:
        """[m] deepest current contact penetration (0 if none): −min(contact.dist)."""
        if self.data.ncon == 0:
            return 0.0
        return float(max(0.0, -np.min(self.data.contact.dist[: self.data.ncon])))

    # ---- board pose ---------------------------------------------------------------------
    def set_board_pose(self, x: float, y: float, yaw: float) -> None:
        """Shift the board by (x, y) [m] and rotate it by yaw [rad] about its centre, relative
        to its configured pose; cables keep their configuration relative to the board."""
        for k, v in (("x", x), ("y", y), ("yaw", yaw)):
            if not math.isfinite(v):
                raise ValueError(f"board pose {k} = {v!r}: not finite")
        b = self._board_body
        self.model.body_pos[b] = self._board_pos0 + np.array([x, y, 0.0])
        self.model.body_quat[b] = _mat_to_quat(rotation_z(yaw))
        self._board_pose = (float(x), float(y), float(yaw))
        mujoco.mj_forward(self.model, self.data)

    @property
    def board_pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) [m, m, rad] of the board relative to its configured pose."""
        return self._board_pose

    # ---- states -------------------------------------------------------------------------
    def save_state(self, name: str) -> None:
        """Remember the whole physical state (cables, lips, fingers, grasp) under name.
        SimulationFault if the world faulted and was not restored since, or its state is not
        finite: a saved state is one that can be stepped from."""
        if self._guard.fault is not None:
            raise self._guard.refusal(self.steps, self.time)
        if not finite_state(self.data):
            raise SimulationFault("non-finite state", self.steps, self.time,
                                  f"not saving state {name!r}")
        self._states[name] = capture_state(self)

    def restore_state(self, name: str) -> None:
        if name not in self._states:
            raise KeyError(f"world state {name!r} was never saved (known: {sorted(self._states)})")
        restore_state(self, self._states[name])
        self.fingers.configure(self.grasped)
        mujoco.mj_forward(self.model, self.data)
        self._guard.rearm()  # restore_state zeroed MuJoCo's warning counters

    def reset(self, name: str | None = None) -> None:
        """Restore the initial state, or the named one."""
        self.restore_state("initial" if name is None else name)

    @property
    def state_names(self) -> list[str]:
        return sorted(self._states)

    # ---- cameras ------------------------------------------------------------------------
    def _renderer(self, camera: str) -> mujoco.Renderer:
        if camera not in self._renderers:
            cfg = self._camera_config(camera)
            self._renderers[camera] = mujoco.Renderer(self.model, cfg.height, cfg.width)
        return self._renderers[camera]

    def _camera_config(self, camera: str):
        if camera in ("top", "top_camera"):
            return self.board.top_camera
        if camera in ("wrist", "wrist_camera"):
            return self.board.wrist_camera
        raise KeyError(f"camera {camera!r}: expected 'top' or 'wrist'")

    def _render(self, camera: str) -> np.ndarray:
        r = self._renderer(camera)
        r.update_scene(self.data, camera="top" if camera.startswith("top") else "wrist")
        return np.ascontiguousarray(r.render()[:, :, ::-1])

    def render_top(self) -> np.ndarray:
        """H×W×3 BGR uint8 image of the fixed top camera."""
        return self._render("top")

    def render_wrist(self) -> np.ndarray:
        """H×W×3 BGR uint8 image of the wrist camera."""
        return self._render("wrist")

    def camera_info(self, name: str) -> dict:
        """width, height [px], K (3×3 pinhole, square pixels), frame_id of a camera."""
        cfg = self._camera_config(name)
        f = 0.5 * cfg.height / math.tan(math.radians(cfg.fovy) / 2)
        K = np.array([[f, 0.0, 0.5 * cfg.width], [0.0, f, 0.5 * cfg.height], [0.0, 0.0, 1.0]])
        frame = "top_camera" if name.startswith("top") else "wrist_camera"
        return {"width": cfg.width, "height": cfg.height, "K": K, "frame_id": frame}

    def camera_pose(self, name: str) -> np.ndarray:
        """(4,4) pose in panda_link0 of the camera's optical frame (x right, y down, z ahead)."""
        self._camera_config(name)
        cam = self.model.camera("top" if name.startswith("top") else "wrist").id
        T = np.eye(4)
        T[:3, :3] = self.data.cam_xmat[cam].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = self.data.cam_xpos[cam]
        return T

    def project(self, name: str, points: np.ndarray) -> np.ndarray:
        """(N,2) pixel coordinates (u right, v down) of (N,3) points [m] in panda_link0."""
        T = self.camera_pose(name)
        p = (np.atleast_2d(points) - T[:3, 3]) @ T[:3, :3]
        uvw = p @ self.camera_info(name)["K"].T
        return uvw[:, :2] / uvw[:, 2:3]

    def clip_region_px(self, clip: str, margin: float = 0.02) -> tuple[int, int, int, int]:
        """(x, y, w, h) [px] of the clip in the top image, extended by margin [m] along the
        channel on both ends so that the bundle is seen entering and leaving the clip."""
        self._check_clip(clip)
        c = self.board.clips[clip]
        T = self._clip_frame(clip)
        hx = 0.5 * c.length + margin
        hy = 0.5 * c.channel_width + c.wall + c.chamfer
        corners = np.array([[sx * hx, sy * hy, z] for sx in (-1, 1) for sy in (-1, 1)
                            for z in (0.0, clip_top(c) + c.chamfer)])
        uv = self.project("top", corners @ T[:3, :3].T + T[:3, 3])
        x0, y0 = np.floor(uv.min(axis=0)).astype(int)
        x1, y1 = np.ceil(uv.max(axis=0)).astype(int)
        return int(x0), int(y0), int(x1 - x0), int(y1 - y0)

    def close(self) -> None:
        """Free the renderers' GL contexts."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
