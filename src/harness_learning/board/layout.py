"""The harness board: its area, connector blocks, clips and cable bundles (config/board.yaml).

The one home of the board's types and loader: the transit planner (scene.py), the camera's clip
regions and the simulation (harness_learning.sim) all read the board from here. Pure Python: no
ROS, no simulator. The physics sections of board.yaml (contact, fingers, sensor, cameras) are
read by harness_learning.sim.config, which builds on these types.

Frames: every position is in the board frame, which coincides with panda_link0 while the board
is at its configured pose (z = 0 is the table surface). Units: metres [m], radians [rad],
kilograms [kg], newtons [N], seconds [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from harness_learning.common.quoting import quote_repr


class BoardConfigError(ValueError):
    """A board.yaml entry is missing or out of range; the message names key and value."""


def require(d: dict, key: str, where: str) -> Any:
    """d[key]; `where` is the dotted YAML path of d, used in the error."""
    if not isinstance(d, dict):
        raise BoardConfigError(f"{where}: expected a mapping, got {quote_repr(d)}")
    if key not in d:
        raise BoardConfigError(f"{where}.{key}: missing")
    return d[key]


def number(d: dict, key: str, where: str, lo: float | None = None, hi: float | None = None,
         strict_lo: bool = False) -> float:
    """d[key] as a finite float within [lo, hi] (lo excluded when strict_lo)."""
    v = require(d, key, where)
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: not a number") from None
    if not math.isfinite(x):
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: not finite")
    if lo is not None and (x <= lo if strict_lo else x < lo):
        rel = ">" if strict_lo else ">="
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: must be {rel} {lo}")
    if hi is not None and x > hi:
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: must be <= {hi}")
    return x


def positive(d: dict, key: str, where: str) -> float:
    """d[key] as a finite float > 0."""
    return number(d, key, where, lo=0.0, strict_lo=True)


def vector(d: dict, key: str, where: str, n: int) -> tuple[float, ...]:
    """d[key] as a tuple of n finite floats."""
    v = require(d, key, where)
    if not isinstance(v, list | tuple) or len(v) != n:
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: expected a list of {n} numbers")
    try:
        out = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: expected numbers") from None
    if not all(math.isfinite(x) for x in out):
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: not finite")
    return out


@dataclass(frozen=True)
class BoardArea:
    """The chequered board on the table: x ∈ [x_min, x_max], y ∈ [y_min, y_max] [m]."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    cell: float                 # [m] side of one chequerboard cell
    texture_px_per_m: float     # [px/m] resolution of the board texture
    colour_seed: int            # seed of the random cell colours
    marker_id: int              # ArUco id (DICT_4X4_50)
    marker_size: float          # [m] black square side
    marker_position: tuple[float, float]  # [m] marker centre

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        return (self.x_min + margin <= x <= self.x_max - margin
                and self.y_min + margin <= y <= self.y_max - margin)


@dataclass(frozen=True)
class CableConfig:
    """One bundle: an elastic rod fixed at its connector block, lying straight along `yaw`."""

    name: str
    poles: int
    length: float               # [m]
    diameter: float             # [m]
    mass: float                 # [kg] whole bundle
    bend_stiffness: float       # [N·m²] EI
    twist_stiffness: float      # [N·m²] GJ
    damping: float              # [N·m·s/rad] per joint
    armature: float             # [kg·m²] added rotor inertia per joint (numerical stability)
    segments: int
    rgb: tuple[float, float, float]
    connector_position: tuple[float, float]  # [m] where the bundle leaves its block
    connector_yaw: float        # [rad] direction the bundle leaves the block in
    connector_size: tuple[float, float, float]  # [m] block extent along, across, height


@dataclass(frozen=True)
class ClipConfig:
    """A U-channel clip with a chamfered mouth and two sprung lips closing it from above."""

    name: str
    position: tuple[float, float]  # [m] centre
    yaw: float                  # [rad] direction of the channel
    length: float               # [m] along the channel
    channel_width: float        # [m] between the inner walls
    channel_height: float       # [m] floor to the lips
    floor: float                # [m] thickness of the floor
    wall: float                 # [m] wall thickness
    chamfer: float              # [m] height of the 45° guide above the lips
    lip_thickness: float        # [m]
    lip_stiffness: float        # [N·m/rad] hinge spring of each lip
    lip_damping: float          # [N·m·s/rad]
    lip_preload: float          # [rad] spring pre-load pressing the closed lip on its stop
    lip_max_angle: float        # [rad] largest opening of a lip
    routing: tuple[str, ...]    # cables routed through this clip, in order


def _area(d: dict) -> BoardArea:
    w = "board"
    a = BoardArea(
        x_min=number(d, "x_min", w), x_max=number(d, "x_max", w),
        y_min=number(d, "y_min", w), y_max=number(d, "y_max", w),
        cell=positive(d, "cell", w), texture_px_per_m=positive(d, "texture_px_per_m", w),
        colour_seed=int(number(d, "colour_seed", w, lo=0)),
        marker_id=int(number(d, "marker_id", w, lo=0, hi=49)),
        marker_size=positive(d, "marker_size", w),
        marker_position=vector(d, "marker_position", w, 2),  # type: ignore[arg-type]
    )
    if a.x_max <= a.x_min:
        raise BoardConfigError(f"board.x_max = {a.x_max}: must be > board.x_min = {a.x_min}")
    if a.y_max <= a.y_min:
        raise BoardConfigError(f"board.y_max = {a.y_max}: must be > board.y_min = {a.y_min}")
    if not a.contains(*a.marker_position, margin=0.6 * a.marker_size):
        raise BoardConfigError(f"board.marker_position = {list(a.marker_position)}: "
                               "marker off the board")
    return a


def _cable(name: str, d: dict, area: BoardArea) -> CableConfig:
    w = f"cables.{name}"
    rgb = vector(d, "rgb", w, 3)
    if not all(0.0 <= c <= 1.0 for c in rgb):
        raise BoardConfigError(f"{w}.rgb = {list(rgb)}: components must lie in [0, 1]")
    c = CableConfig(
        name=name, poles=int(number(d, "poles", w, lo=1)),
        length=positive(d, "length", w), diameter=positive(d, "diameter", w),
        mass=positive(d, "mass", w),
        bend_stiffness=positive(d, "bend_stiffness", w),
        twist_stiffness=positive(d, "twist_stiffness", w),
        damping=number(d, "damping", w, lo=0.0), armature=number(d, "armature", w, lo=0.0),
        segments=int(number(d, "segments", w, lo=4, hi=200)), rgb=rgb,  # type: ignore[arg-type]
        connector_position=vector(d, "connector_position", w, 2),  # type: ignore[arg-type]
        connector_yaw=number(d, "connector_yaw", w),
        connector_size=vector(d, "connector_size", w, 3),  # type: ignore[arg-type]
    )
    if min(c.connector_size) <= 0:
        raise BoardConfigError(f"{w}.connector_size = {list(c.connector_size)}: must be > 0")
    if not area.contains(*c.connector_position):
        raise BoardConfigError(f"{w}.connector_position = {list(c.connector_position)}: "
                               "connector off the board")
    return c


def _clip(name: str, d: dict, area: BoardArea, cables: dict[str, CableConfig]) -> ClipConfig:
    w = f"clips.{name}"
    routing = require(d, "routing", w)
    if not isinstance(routing, list) or not routing:
        raise BoardConfigError(f"{w}.routing = {quote_repr(routing)}: expected a list of "
                               "cable names")
    for r in routing:
        if r not in cables:
            raise BoardConfigError(f"{w}.routing: unknown cable name {quote_repr(r)} "
                                   f"(known: {sorted(cables)})")
    c = ClipConfig(
        name=name, position=vector(d, "position", w, 2), yaw=number(d, "yaw", w),  # type: ignore
        length=positive(d, "length", w), channel_width=positive(d, "channel_width", w),
        channel_height=positive(d, "channel_height", w), floor=positive(d, "floor", w),
        wall=positive(d, "wall", w), chamfer=positive(d, "chamfer", w),
        lip_thickness=positive(d, "lip_thickness", w),
        lip_stiffness=positive(d, "lip_stiffness", w),
        lip_damping=number(d, "lip_damping", w, lo=0.0),
        lip_preload=number(d, "lip_preload", w, lo=0.0),
        lip_max_angle=number(d, "lip_max_angle", w, lo=0.0, hi=math.pi / 2, strict_lo=True),
        routing=tuple(routing),
    )
    half = 0.5 * c.channel_width + c.wall + c.chamfer
    if not area.contains(*c.position, margin=half):
        raise BoardConfigError(f"{w}.position = {list(c.position)}: clip off the board")
    for r in routing:
        if cables[r].diameter >= c.channel_width:
            raise BoardConfigError(f"{w}.channel_width = {c.channel_width}: cable {r!r} of "
                                   f"diameter {cables[r].diameter} m does not fit")
    return c


@dataclass(frozen=True)
class Board:
    """The board's objects: its area, the cable bundles (by name) and the clips (by name)."""

    area: BoardArea
    cables: dict[str, CableConfig]
    clips: dict[str, ClipConfig]


def board_from_dict(raw: dict) -> Board:
    """Build and validate the board sections (board, cables, clips) of a parsed board.yaml."""
    if not isinstance(raw, dict):
        raise BoardConfigError(f"board.yaml: expected a mapping, got {quote_repr(raw)}")
    area = _area(require(raw, "board", "board.yaml"))
    cables_raw = require(raw, "cables", "board.yaml")
    if not isinstance(cables_raw, dict) or not cables_raw:
        raise BoardConfigError(f"cables = {quote_repr(cables_raw)}: expected a mapping of cables")
    cables = {n: _cable(n, d, area) for n, d in cables_raw.items()}
    clips_raw = require(raw, "clips", "board.yaml")
    if not isinstance(clips_raw, dict) or not clips_raw:
        raise BoardConfigError(f"clips = {quote_repr(clips_raw)}: expected a mapping of clips")
    clips = {n: _clip(n, d, area, cables) for n, d in clips_raw.items()}
    return Board(area=area, cables=cables, clips=clips)


def default_board_yaml() -> Path:
    """Path of the package's config/board.yaml."""
    return Path(__file__).resolve().parents[3] / "config" / "board.yaml"


def load_board(path: str | Path | None = None) -> Board:
    """Load and validate the board of board.yaml (default: the package's); raises
    BoardConfigError naming key and value."""
    with open(path or default_board_yaml()) as fh:
        raw = yaml.safe_load(fh)
    return board_from_dict(raw)
