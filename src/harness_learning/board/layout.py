"""The harness board: its area, connector blocks, clips, cable bundles and their routes
(config/board.yaml).

The one home of the board's types and loader: the transit planner (scene.py), the camera's clip
regions, the task generation (routing.py, harness_learning.harness.generation) and the
simulation (harness_learning.sim) all read the board from here. Pure Python: no ROS, no
simulator. The physics sections of board.yaml (contact, fingers, sensor, cameras) are read by
harness_learning.sim.config, which builds on these types.

Routes: each cable names the clips it goes through (``cables.<c>.route``, from its connector
on, one or more), and ``routing.order`` the order the cables are laid in; the cables through a
shared clip stack in that order, the first laid lowest (``ClipConfig.routing`` follows from
it). ``Board.cables`` is in laying order. Checked once at load, each refusal naming the field
and the value: an unknown cable or clip in a route; a clip off the plate, or nearer than
``routing.clearance`` [m] to another clip or a connector block, or on a bundle where it lies; a
clip too low for the bundles stacked in it; a leg passing over (within ``routing.clearance`` of)
a clip not on its route; a cable too short for its route (the straight legs
connector → clip → … → the last clip's far end, plus ``routing.tail`` [m]); a leg turning more
than ``routing.max_turn`` [rad] where it leaves its connector or a clip, or where it enters
its clip's channel (see :func:`leg_turns`). The checks that need the robot or the top camera
are harness_learning.board.routing.check_reach_and_view.

Frames: every position is in the board frame, which coincides with panda_link0 while the board
is at its configured pose (z = 0 is the table surface). Units: metres [m], radians [rad],
kilograms [kg], newtons [N], seconds [s].
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from harness_learning.board.fields import BoardConfigError, number, positive, require, vector
from harness_learning.board.routes import check_routes, clip_footprint
from harness_learning.common.quoting import quote_repr

__all__ = ["BoardConfigError", "number", "positive", "require", "vector"]  # re-exported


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
    route: tuple[str, ...] = ()  # clips the bundle goes through, from its connector on

    @property
    def exit_direction(self) -> tuple[float, float]:
        """(2,) unit vector along which the bundle leaves its connector block."""
        return (math.cos(self.connector_yaw), math.sin(self.connector_yaw))


@dataclass(frozen=True)
class RoutingRules:
    """``routing:`` — how the cables are laid, and the limits their routes are checked against.

    order: the cables in the order they are laid (a shared clip stacks them so, first lowest).
    clearance [m]: least gap between a clip's footprint and another clip's or a connector
    block's. max_turn [rad]: largest turn of a leg (:func:`leg_turns`). tail [m]: bundle
    needed beyond the last clip of a route (held by the fingers while it is pressed in).
    """

    order: tuple[str, ...]
    clearance: float
    max_turn: float
    tail: float


#: The rules of a board.yaml without a ``routing:`` section's optional keys.
DEFAULT_CLEARANCE = 0.010  # [m]
DEFAULT_MAX_TURN = math.radians(45.0)  # [rad]
DEFAULT_TAIL = 0.030  # [m]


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
    routing: tuple[str, ...]    # cables routed through this clip, in stacking order (lowest first)

    @property
    def half_across(self) -> float:
        """[m] half the clip's footprint across its channel: channel, wall and 45° guide."""
        return 0.5 * self.channel_width + self.wall + self.chamfer

    @property
    def axis(self) -> tuple[float, float]:
        """(2,) unit vector along the channel (yaw); a bundle runs through it either way."""
        return (math.cos(self.yaw), math.sin(self.yaw))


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


def _route(name: str, d: dict, clip_names: list[str]) -> tuple[str, ...]:
    """cables.<name>.route: one or more known clips, none twice."""
    w = f"cables.{name}.route"
    route = require(d, "route", f"cables.{name}")
    if not isinstance(route, list) or not route:
        raise BoardConfigError(f"{w} = {quote_repr(route)}: expected a list of one or more "
                               "clip names")
    _known_once(w, route, clip_names, "clip", "the route goes through it twice")
    return tuple(route)


def _known_once(where: str, names: list, known: Any, kind: str, twice: str) -> None:
    """Refuse an entry of the list `where` that is not in `known` or repeats an earlier one."""
    for k, name in enumerate(names):
        if name not in known:
            raise BoardConfigError(f"{where}[{k}] = {quote_repr(name)}: unknown {kind} "
                                   f"(known: {sorted(known)})")
        if name in names[:k]:
            raise BoardConfigError(f"{where}[{k}] = {name!r}: {twice} "
                                   f"(also {where}[{names.index(name)}])")


def _rules(raw: dict, cables: dict[str, Any]) -> RoutingRules:
    """routing: the laying order (every cable once) and the limits (defaults above)."""
    d = require(raw, "routing", "board.yaml")
    w = "routing"
    order = require(d, "order", w)
    if not isinstance(order, list) or not order:
        raise BoardConfigError(f"{w}.order = {quote_repr(order)}: expected a list of cable names")
    _known_once(f"{w}.order", order, cables, "cable", "laid twice")
    missing = [c for c in cables if c not in order]
    if missing:
        raise BoardConfigError(f"{w}.order = {quote_repr(order)}: cable {missing[0]!r} is "
                               "never laid (every cable once)")
    opt = {"clearance": DEFAULT_CLEARANCE, "max_turn": DEFAULT_MAX_TURN, "tail": DEFAULT_TAIL,
           **d}
    return RoutingRules(order=tuple(order), clearance=number(opt, "clearance", w, lo=0.0),
                        max_turn=number(opt, "max_turn", w, lo=0.0, hi=math.pi / 2,
                                        strict_lo=True),
                        tail=number(opt, "tail", w, lo=0.0))


def _clip(name: str, d: dict, area: BoardArea, cables: dict[str, CableConfig],
          stacking: tuple[str, ...]) -> ClipConfig:
    w = f"clips.{name}"
    routing = d.get("routing", list(stacking)) if isinstance(d, dict) else None
    if not isinstance(routing, list):
        raise BoardConfigError(f"{w}.routing = {quote_repr(routing)}: expected a list of "
                               "cable names")
    for r in routing:
        if r not in cables:
            raise BoardConfigError(f"{w}.routing: unknown cable name {quote_repr(r)} "
                                   f"(known: {sorted(cables)})")
    if tuple(routing) != stacking:
        raise BoardConfigError(f"{w}.routing = {quote_repr(routing)}: the routes and "
                               f"routing.order stack {list(stacking)} in it (give the routes "
                               "in cables.<name>.route; this key may be left out)")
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
    for corner in clip_footprint(c):
        if not area.contains(*corner):
            raise BoardConfigError(f"{w}.position = {list(c.position)}: clip off the board "
                                   f"(its corner ({corner[0]:.3f}, {corner[1]:.3f}) m)")
    for r in routing:
        if cables[r].diameter >= c.channel_width:
            raise BoardConfigError(f"{w}.channel_width = {c.channel_width}: cable {r!r} of "
                                   f"diameter {cables[r].diameter} m does not fit")
    stacked = sum(cables[r].diameter for r in routing)
    if stacked > c.channel_height:
        raise BoardConfigError(f"{w}.channel_height = {c.channel_height}: the bundles routed "
                               f"through it ({list(routing)}) stack {stacked:.4g} m high")
    return c


@dataclass(frozen=True)
class Board:
    """The board's objects: its area, the cable bundles (by name, in laying order) and the
    clips (by name); `rules` the routing section (None only where a board was built without
    it, e.g. by a subclass that drops it: the routes were checked when it was read)."""

    area: BoardArea
    cables: dict[str, CableConfig]
    clips: dict[str, ClipConfig]
    rules: RoutingRules | None = field(default=None, kw_only=True)

    @property
    def order(self) -> tuple[str, ...]:
        """The cables in the order they are laid."""
        return tuple(self.cables)


def board_from_dict(raw: dict) -> Board:
    """Build and validate the board sections (board, cables, clips) of a parsed board.yaml."""
    if not isinstance(raw, dict):
        raise BoardConfigError(f"board.yaml: expected a mapping, got {quote_repr(raw)}")
    area = _area(require(raw, "board", "board.yaml"))
    cables_raw = require(raw, "cables", "board.yaml")
    if not isinstance(cables_raw, dict) or not cables_raw:
        raise BoardConfigError(f"cables = {quote_repr(cables_raw)}: expected a mapping of cables")
    clips_raw = require(raw, "clips", "board.yaml")
    if not isinstance(clips_raw, dict) or not clips_raw:
        raise BoardConfigError(f"clips = {quote_repr(clips_raw)}: expected a mapping of clips")
    cables = {n: _cable(n, d, area) for n, d in cables_raw.items()}
    rules = _rules(raw, cables)
    cables = {n: dataclasses.replace(cables[n], route=_route(n, cables_raw[n], list(clips_raw)))
              for n in rules.order}
    clips = {n: _clip(n, d, area, cables,
                      tuple(c for c in cables if n in cables[c].route))
             for n, d in clips_raw.items()}
    board = Board(area=area, cables=cables, clips=clips, rules=rules)
    check_routes(board)
    return board


def default_board_yaml() -> Path:
    """Path of the package's config/board.yaml."""
    return Path(__file__).resolve().parents[3] / "config" / "board.yaml"


def load_board(path: str | Path | None = None) -> Board:
    """Load and validate the board of board.yaml (default: the package's); raises
    BoardConfigError naming key and value."""
    with open(path or default_board_yaml()) as fh:
        raw = yaml.safe_load(fh)
    return board_from_dict(raw)
