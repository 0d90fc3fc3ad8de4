"""Builds the MJCF text and in-memory assets of the harness board from a BoardConfig.

Body names used by the World: "board" (everything on the board hangs below it),
"connector_<cable>", cable bodies "<cable>B_first" … "<cable>B_last" (MuJoCo's cable
composite), "<clip>", "<clip>_lip_l" / "<clip>_lip_r" with hinges "<clip>_hinge_l/_r",
"flange" (mocap, the Panda flange) and its child "fingers" whose frame is the F/T sensor frame
(z along the fingers). Sites "ft_sensor" (sensor origin) and "grip" (d_sc along the fingers).
Cameras "top" and "wrist". Equality "grasp" (weld, inactive until World.grasp()).

Collision groups (contype / conaffinity bits): clip and connector bodies 1/0; board 8/0 and
table 9/0; cable capsules 2/7 (clips, other cables, lips — not the board); cable "feet" 0/8;
lips 4/0; fingers 0/0 — the fingers act on the cables only through the grasp weld, so the
wrist sensor measures the finger–cable interaction at d_sc (DESIGN §6).

Feet: `build_model` adds a massless sphere of the bundle's radius at every joint of a cable
(and at its free end) that touches only the board and the table. A capsule lying on a box
makes two contacts, a sphere one, so the bundles resting on the board cost about half the
contact constraints (the solver's work) with the same support and friction.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from harness_learning.robot.config import ToolConfig

from .config import BoardConfig, CableConfig, ClipConfig, ContactConfig
from .textures import board_texture, png_bytes

BOARD_THICKNESS = 0.004  # [m] board plate, its top at z = 0
FOOT_GROUP = 8  # contype bit of the board and the table; only the cable feet have it as affinity
PLASTIC_DENSITY = 1200.0  # [kg/m³] printed clip lips
CABLE_BIT0 = 4  # cable i's capsules carry contype bit CABLE_BIT0 + i (pads' conaffinity)
PAD_SIDES = (("l", 1.0), ("r", -1.0))  # pad name suffix, side along the sensor y


def _f(*xs: float) -> str:
    return " ".join(f"{x:.6g}" for x in xs)


def board_centre(board: BoardConfig) -> tuple[float, float]:
    """Centre of the board area [m] in the board frame; set_board_pose rotates about it."""
    a = board.area
    return 0.5 * (a.x_min + a.x_max), 0.5 * (a.y_min + a.y_max)


def clip_lip_length(clip: ClipConfig) -> float:
    """[m] hinge to tip of one lip (the two lips leave a 0.5 mm slit when closed)."""
    return 0.5 * clip.channel_width - 0.00025


def clip_top(clip: ClipConfig) -> float:
    """[m] height of the lips' hinge line above the board."""
    return clip.floor + clip.channel_height


def cable_contact_bit(index: int) -> int:
    """contype bit of the index-th cable's capsules: the pads touch only the grasped bundle."""
    return 1 << (CABLE_BIT0 + index)


def _cable_xml(c: CableConfig, ct: ContactConfig, bit: int) -> str:
    r = 0.5 * c.diameter
    second_moment = math.pi * c.diameter**4 / 64.0  # [m⁴] of a solid round section
    young = c.bend_stiffness / second_moment  # [Pa]
    shear = c.twist_stiffness / (2.0 * second_moment)  # [Pa], polar moment = 2 I
    density = c.mass / (math.pi * r * r * c.length)  # [kg/m³]
    ax, ay = c.connector_size[0], c.connector_size[1]
    yaw = c.connector_yaw
    return f"""
      <body name="connector_{c.name}" pos="{_f(*c.connector_position, 0)}" euler="0 0 {yaw:.6g}">
        <geom name="connector_{c.name}" type="box" pos="{_f(-ax / 2, 0, c.connector_size[2] / 2)}"
              size="{_f(ax / 2, ay / 2, c.connector_size[2] / 2)}" rgba="0.25 0.25 0.28 1"
              contype="1" conaffinity="0"/>
        <composite prefix="{c.name}" type="cable" curve="s" count="{c.segments + 1} 1 1"
                   size="{c.length:.6g}" offset="{_f(0, 0, r + ct.margin + 1e-4)}"
                   initial="none">
          <plugin plugin="mujoco.elasticity.cable">
            <config key="twist" value="{shear:.6g}"/>
            <config key="bend" value="{young:.6g}"/>
            <config key="vmax" value="0"/>
          </plugin>
          <joint kind="main" damping="{c.damping:.6g}" armature="{c.armature:.6g}"/>
          <geom type="capsule" size="{r:.6g}" density="{density:.6g}" condim="3"
                rgba="{_f(*c.rgb, 1)}" contype="{2 | bit}" conaffinity="7" solref="{_f(*ct.solref)}"
                solimp="{_f(*ct.solimp)}" margin="{ct.margin:.6g}" friction="{_f(*ct.friction)}"/>
        </composite>
      </body>"""


def _clip_xml(c: ClipConfig, stop_ref: tuple[float, float]) -> str:
    hl, hw = 0.5 * c.length, 0.5 * c.channel_width
    zh = clip_top(c)
    t = c.lip_thickness
    wall_h = zh + t
    s = c.wall
    lip = clip_lip_length(c)
    lip_density = PLASTIC_DENSITY
    grey = 'rgba="0.12 0.12 0.12 1"'
    parts = [f'<geom name="{c.name}_floor" type="box" pos="0 0 {c.floor / 2:.6g}" '
             f'size="{_f(hl, hw + s, c.floor / 2)}" {grey}/>']
    q = math.sqrt(0.5)
    for side, sign in (("l", 1.0), ("r", -1.0)):
        parts.append(f'<geom name="{c.name}_wall_{side}" type="box" '
                     f'pos="{_f(0, sign * (hw + s / 2), wall_h / 2)}" '
                     f'size="{_f(hl, s / 2, wall_h / 2)}" {grey}/>')
        # 45° guide: inner face from (±hw, wall_h) to (±(hw + chamfer), wall_h + chamfer).
        cy = sign * (hw + c.chamfer / 2) + sign * q * s / 2
        cz = wall_h + c.chamfer / 2 - q * s / 2
        parts.append(f'<geom name="{c.name}_guide_{side}" type="box" pos="{_f(0, cy, cz)}" '
                     f'euler="{sign * math.pi / 4:.6g} 0 0" '
                     f'size="{_f(hl, c.chamfer * q + q * s / 2, s / 2)}" {grey}/>')
        # Lip: hinged at the inner top edge of its wall, closes the channel from above and
        # swings down into it (joint range [0, max]); the spring holds it on its stop.
        parts.append(f"""
        <body name="{c.name}_lip_{side}" pos="{_f(0, sign * hw, zh)}">
          <joint name="{c.name}_hinge_{side}" type="hinge" axis="{_f(sign, 0, 0)}"
                 range="0 {c.lip_max_angle:.6g}" stiffness="{c.lip_stiffness:.6g}"
                 springref="{-c.lip_preload:.6g}" damping="{c.lip_damping:.6g}"
                 armature="2e-7" limited="true" solreflimit="{_f(*stop_ref)}"
                 solimplimit="0.95 0.99 0.0005"/>
          <geom name="{c.name}_lip_{side}" type="box" pos="{_f(0, -sign * lip / 2, t / 2)}"
                size="{_f(hl * 0.95, lip / 2, t / 2)}" density="{lip_density}"
                rgba="0.2 0.2 0.22 1" contype="4" conaffinity="0"/>
        </body>""")
    body = "\n          ".join(parts)
    return f"""
      <body name="{c.name}" pos="{_f(*c.position, 0)}" euler="0 0 {c.yaw:.6g}"
            childclass="clip">
          {body}
      </body>"""


def largest_radius(board: BoardConfig) -> float:
    """[m] radius of the widest bundle: the strikers are placed for it."""
    return 0.5 * max(c.diameter for c in board.cables.values())


def pad_spring_ref(board: BoardConfig, radius: float) -> float:
    """[m] spring reference of a pad's slide joint (0 = open, positive inwards) at which the
    pad presses a bundle of `radius` [m] centred between the pads with fingers.pad_preload."""
    f = board.fingers
    return 0.5 * f.gap - radius + f.pad_preload / f.pad_stiffness


def _pads_xml(board: BoardConfig, ct: ContactConfig, d_sc: float) -> str:
    """Two sprung pads (each with a lower striker lip) and the upper striker, sensor frame."""
    f = board.fingers
    length, t, height = f.pad_size
    reach = largest_radius(board) + f.striker_clearance
    lip = 0.0015  # [m] thickness of the lower strikers (the lips on the pads)
    ref = pad_spring_ref(board, largest_radius(board))
    pad_contact = (f'priority="1" condim="3" friction="{_f(f.pad_friction, 0.005, 1e-4)}" '
                   f'solref="{_f(*f.pad_solref)}" solimp="{_f(*ct.solimp)}" '
                   f'margin="{ct.margin:.6g}" contype="0" conaffinity="0"')
    striker_contact = (f'priority="1" condim="3" friction="{_f(f.striker_friction, 0.005, 1e-4)}" '
                       f'solref="{_f(*f.striker_solref)}" solimp="{_f(*ct.solimp)}" '
                       f'margin="{ct.margin:.6g}" contype="0" conaffinity="0"')
    top = f.upper_striker_thickness  # grows away from the bundle, towards the sensor
    parts = [f'<geom name="striker_top" type="box" pos="{_f(0, 0, d_sc - reach - top / 2)}" '
             f'size="{_f(f.striker_width / 2, f.gap / 2, top / 2)}" rgba="0.15 0.15 0.15 1" '
             f'{striker_contact}/>']
    for side, sign in PAD_SIDES:
        parts.append(f"""
        <body name="pad_{side}" pos="{_f(0, sign * (f.gap / 2 + t / 2), d_sc)}">
          <joint name="pad_{side}" type="slide" axis="{_f(0, -sign, 0)}"
                 range="{_f(0, f.gap / 2 - 0.0005)}" stiffness="{f.pad_stiffness:.6g}"
                 springref="{ref:.6g}" damping="{f.pad_damping:.6g}" armature="1e-4"
                 solreflimit="{_f(2 * ct.timestep, 1)}" solimplimit="0.95 0.99 0.001"/>
          <inertial pos="0 0 0" mass="{f.pad_mass:.6g}" diaginertia="1e-7 1e-7 1e-7"/>
          <geom name="pad_{side}" type="box" size="{_f(length / 2, t / 2, height / 2)}"
                rgba="0.9 0.55 0.15 1" {pad_contact}/>
          <geom name="striker_{side}" type="box"
                pos="{_f(0, -sign * (t / 2 + f.striker_length / 2), reach + lip / 2)}"
                size="{_f(f.striker_width / 2, f.striker_length / 2 + t / 2, lip / 2)}"
                rgba="0.15 0.15 0.15 1" {striker_contact}/>
        </body>""")
    return "".join(parts)


def _fingers_xml(board: BoardConfig, tool: ToolConfig) -> str:
    f = board.fingers
    th, w = f.plate
    base = 0.025  # [m] finger base block below the sensor
    plate_len = tool.finger_length - base
    wc = board.wrist_camera
    cyaw = tool.flange_to_sensor_yaw
    plates = "".join(
        f'<geom type="box" pos="{_f(0, sign * (f.gap / 2 + th / 2), base + plate_len / 2)}" '
        f'size="{_f(w / 2, th / 2, plate_len / 2)}" rgba="0.25 0.4 0.8 1"/>'
        for sign in (1.0, -1.0))
    pads = _pads_xml(board, board.contact, tool.d_sc) if f.grasp == "friction" else ""
    # The arm is kinematic: the mocap "flange_target" follows its FK; the real body "flange"
    # (the hand) is pulled along by a stiff weld, so that the fingers move with a velocity and
    # their contacts carry friction (a mocap body's contacts do not drag).
    return f"""
    <body name="flange_target" mocap="true" pos="0.4 0 0.4" quat="0 1 0 0"/>
    <body name="flange" pos="0.4 0 0.4" quat="0 1 0 0" gravcomp="1">
      <freejoint name="hand"/>
      <geom type="cylinder" pos="0 0 {tool.ft_sensor_thickness / 2:.6g}"
            size="{_f(0.04, tool.ft_sensor_thickness / 2)}" rgba="0.5 0.5 0.55 1"
            contype="0" conaffinity="0" mass="{f.hand_mass:.6g}"/>
      <body name="fingers" pos="0 0 {tool.ft_sensor_thickness:.6g}" euler="0 0 {cyaw:.6g}"
            childclass="fingers">
        <site name="ft_sensor" size="0.005"/>
        <site name="grip" pos="0 0 {tool.d_sc:.6g}" size="0.002"/>
        <inertial pos="0 0 {0.5 * tool.finger_length:.6g}" mass="{f.mass:.6g}"
                  diaginertia="{_f(4e-4, 4e-4, 2e-4)}"/>
        <geom type="box" pos="0 0 {base / 2:.6g}"
              size="{_f(w / 2 + 0.004, f.gap / 2 + th, base / 2)}" rgba="0.3 0.3 0.33 1"/>
        {plates}
        {pads}
        <camera name="wrist" pos="{_f(*wc.position)}" xyaxes="1 0 0 0 -1 0" fovy="{wc.fovy:.6g}"/>
      </body>
    </body>"""


def _pad_actuators_xml(board: BoardConfig) -> str:
    if board.fingers.grasp != "friction":
        return ""
    motors = "".join(f'<motor name="pad_{side}" joint="pad_{side}"/>' for side, _ in PAD_SIDES)
    return f"<actuator>{motors}</actuator>"


def build_mjcf(board: BoardConfig, tool: ToolConfig) -> tuple[str, dict[str, bytes]]:
    """The MJCF text and the in-memory assets (board texture PNG) of the whole world."""
    a = board.area
    ct = board.contact
    cx, cy = board_centre(board)
    hx, hy = 0.5 * (a.x_max - a.x_min), 0.5 * (a.y_max - a.y_min)
    tc = board.top_camera
    # The cable composite does not take the <default> geom class: its contact parameters are
    # written on the composite's geom.
    cables = "".join(_cable_xml(c, ct, cable_contact_bit(i))
                     for i, c in enumerate(board.cables.values()))
    # The closed lips rest on a hard stop (as stiff as the contacts): a bundle pushing up from
    # inside must not lever them open.
    clips = "".join(_clip_xml(c, ct.solref) for c in board.clips.values())
    first = next(iter(board.cables))
    width = max(board.top_camera.width, board.wrist_camera.width)
    height = max(board.top_camera.height, board.wrist_camera.height)
    xml = f"""
<mujoco model="harness_board">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{ct.timestep:.6g}" integrator="implicitfast" solver="CG"
          iterations="{ct.iterations}" tolerance="{ct.tolerance:.6g}" cone="elliptic"
          gravity="0 0 -9.81"/>
  <extension><plugin plugin="mujoco.elasticity.cable"/></extension>
  <visual>
    <global offwidth="{width}" offheight="{height}"/>
    <quality shadowsize="0"/>
    <headlight ambient="0.55 0.55 0.55" diffuse="0.35 0.35 0.35" specular="0 0 0"/>
  </visual>
  <asset>
    <texture name="board" type="2d" file="board.png"/>
    <material name="board" texture="board" texuniform="false" specular="0" shininess="0"/>
  </asset>
  <default>
    <geom solref="{_f(*ct.solref)}" solimp="{_f(*ct.solimp)}" margin="{ct.margin:.6g}"
          friction="{_f(*ct.friction)}"/>
    <default class="clip"><geom contype="1" conaffinity="0"/></default>
    <default class="fingers"><geom contype="0" conaffinity="0" mass="0"/></default>
  </default>
  <worldbody>
    <light name="anti_shadow" directional="true" pos="0.5 0 2" dir="0 0 -1" castshadow="false"
           diffuse="0.3 0.3 0.3"/>
    <geom name="table" type="box" pos="0.5 0 {-0.03 - BOARD_THICKNESS:.6g}" size="0.6 0.8 0.03"
          rgba="0.55 0.5 0.45 1" contype="{1 | FOOT_GROUP}" conaffinity="0"/>
    <camera name="top" pos="{_f(*tc.position)}" xyaxes="0 -1 0 1 0 0" fovy="{tc.fovy:.6g}"/>
    <body name="board" pos="{_f(cx, cy, 0)}">
      <geom name="board" type="box" pos="0 0 {-BOARD_THICKNESS / 2:.6g}"
            size="{_f(hx, hy, BOARD_THICKNESS / 2)}" material="board" contype="{FOOT_GROUP}"
            conaffinity="0"/>
      <frame pos="{_f(-cx, -cy, 0)}">
        {cables}
        {clips}
      </frame>
    </body>
    {_fingers_xml(board, tool)}
  </worldbody>
  <equality>
    <weld name="hand" body1="flange" body2="flange_target" relpose="0 0 0 1 0 0 0"
          solref="{_f(*board.fingers.hand_solref)}" solimp="0.95 0.99 0.001"/>
    <weld name="grasp" body1="fingers" body2="{first}B_first" active="false"
          solref="{_f(*ct.weld_solref)}" solimp="0.95 0.99 0.001"/>
  </equality>
  {_pad_actuators_xml(board)}
  <sensor>
    <force name="ft_force" site="ft_sensor"/>
    <torque name="ft_torque" site="ft_sensor"/>
  </sensor>
</mujoco>
"""
    # MuJoCo maps texture columns to the box's x and rows to its −y: turn the camera-view image.
    tex = np.ascontiguousarray(np.flipud(board_texture(a)).transpose(1, 0, 2))
    return xml, {"board.png": png_bytes(tex)}


def cable_body_names(c: CableConfig) -> list[str]:
    """Names of the cable composite's bodies, connector end first."""
    return ([f"{c.name}B_first"] + [f"{c.name}B_{i}" for i in range(1, c.segments - 1)]
            + [f"{c.name}B_last"])


def build_model(board: BoardConfig, tool: ToolConfig) -> tuple[mujoco.MjModel, str]:
    """The compiled MuJoCo model of the world (MJCF of build_mjcf plus the cable feet) and its
    MJCF text."""
    xml, assets = build_mjcf(board, tool)
    spec = mujoco.MjSpec.from_string(xml, assets=assets)
    ct = board.contact
    for c in board.cables.values():
        r = 0.5 * c.diameter
        seg = c.length / c.segments
        names = cable_body_names(c)
        # The first body is welded to the connector block: it needs no foot.
        feet = [(n, 0.0) for n in names[1:]] + [(names[-1], seg)]
        for body_name, x in feet:
            spec.body(body_name).add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0.0, 0.0], pos=[x, 0.0, 0.0],
                mass=0.0, contype=0, conaffinity=FOOT_GROUP, condim=3,
                friction=list(ct.friction), solref=list(ct.solref),
                solimp=[*ct.solimp, 0.5, 2.0],
                margin=ct.margin, rgba=[*c.rgb, 0.0], group=3)
    return spec.compile(), xml
