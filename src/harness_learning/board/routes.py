"""The board's routes as plane geometry: footprints of the clips and connector blocks, their
distances, the legs of a route and their turns, the bundle a route needs, and the checks of
these against ``routing:`` (harness_learning.board.layout calls :func:`check_routes` once,
when a board is read).

Frame: the board frame (= panda_link0 at the board's configured pose), the plane z = 0.
Units: m, rad. A plane direction is a unit (x, y) pair.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from harness_learning.board.fields import BoardConfigError

if TYPE_CHECKING:
    from harness_learning.board.layout import Board, CableConfig, ClipConfig

Point = tuple[float, float]


def _rectangle(centre: Point, yaw: float, half_along: float, half_across: float
               ) -> tuple[Point, ...]:
    ca, sa = math.cos(yaw), math.sin(yaw)
    return tuple((centre[0] + ca * u - sa * v, centre[1] + sa * u + ca * v)
                 for u, v in ((half_along, half_across), (-half_along, half_across),
                              (-half_along, -half_across), (half_along, -half_across)))


def clip_footprint(clip: ClipConfig) -> tuple[Point, ...]:
    """The 4 corners [m] of the clip on the board: its length along the channel, the
    channel, both walls and guides across it (as scene.clip_box)."""
    return _rectangle(clip.position, clip.yaw, 0.5 * clip.length, clip.half_across)


def connector_footprint(cable: CableConfig) -> tuple[Point, ...]:
    """The 4 corners [m] of the cable's connector block, behind its exit point."""
    along, across, _ = cable.connector_size
    dx, dy = cable.exit_direction
    x, y = cable.connector_position
    return _rectangle((x - 0.5 * along * dx, y - 0.5 * along * dy), cable.connector_yaw,
                      0.5 * along, 0.5 * across)


def _segment_distance(p: Point, a: Point, b: Point) -> float:
    ax, ay, bx, by = b[0] - a[0], b[1] - a[1], p[0] - a[0], p[1] - a[1]
    span = ax * ax + ay * ay
    t = 0.0 if span == 0.0 else min(1.0, max(0.0, (bx * ax + by * ay) / span))
    return math.hypot(bx - t * ax, by - t * ay)


def _inside(p: Point, polygon: tuple[Point, ...]) -> bool:
    """p inside the convex counter-clockwise or clockwise polygon (edges included)."""
    signs = set()
    for k, a in enumerate(polygon):
        b = polygon[(k + 1) % len(polygon)]
        cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
        if abs(cross) > 1e-15:
            signs.add(cross > 0)
    return len(signs) <= 1


def _crosses(a: Point, b: Point, c: Point, d: Point) -> bool:
    def side(p: Point, q: Point, r: Point) -> float:
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    return (side(a, b, c) * side(a, b, d) < 0) and (side(c, d, a) * side(c, d, b) < 0)


def polygon_distance(one: tuple[Point, ...], two: tuple[Point, ...]) -> float:
    """[m] least distance between two convex polygons (or a polygon and a segment, given as
    its two end points); 0 when they overlap."""
    if any(_inside(p, two) for p in one if len(two) > 2) or any(
            _inside(p, one) for p in two if len(one) > 2):
        return 0.0
    edges_one = [(one[k], one[(k + 1) % len(one)]) for k in range(len(one))]
    edges_two = [(two[k], two[(k + 1) % len(two)]) for k in range(len(two))]
    if any(_crosses(*e, *f) for e in edges_one for f in edges_two):
        return 0.0
    return min(min(_segment_distance(p, *f) for p in one for f in edges_two),
               min(_segment_distance(p, *e) for p in two for e in edges_one))


def angle_between(a: Point, b: Point) -> float:
    """[rad] in [0, π] between two plane directions."""
    return abs(math.remainder(math.atan2(b[1], b[0]) - math.atan2(a[1], a[0]), 2 * math.pi))


def channel_direction(clip: ClipConfig, incoming: Point) -> Point:
    """(2,) the direction a bundle arriving along `incoming` runs through the clip: the
    channel axis, turned the way closest to it."""
    ax, ay = clip.axis
    return (ax, ay) if ax * incoming[0] + ay * incoming[1] >= 0.0 else (-ax, -ay)


@dataclass(frozen=True)
class Leg:
    """One leg of a route: from `start` (the connector's exit point or the previous clip's
    centre) straight to `clip`'s centre [m]; `leave` and `enter` [rad] are its turns where it
    leaves (against the bundle's direction there) and where it enters the clip's channel;
    `through` (2,) is the direction it then runs through the clip."""

    cable: str
    index: int  # in the cable's route
    clip: str
    start: Point
    end: Point
    leave: float
    enter: float
    through: Point

    @property
    def length(self) -> float:
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    @property
    def direction(self) -> Point:
        n = self.length
        return ((self.end[0] - self.start[0]) / n, (self.end[1] - self.start[1]) / n) if n \
            else (0.0, 0.0)


def leg_turns(cable: CableConfig, clips: dict[str, ClipConfig]) -> list[Leg]:
    """The legs of the cable's route, connector first. A leg leaves its connector block along
    ``connector_yaw`` or its previous clip along the direction it ran through it; `leave` is
    the angle between that direction and the leg, `enter` the angle between the leg and the
    channel axis of its clip (the axis either way). Both are limited by routing.max_turn:
    the fingers carry the held stretch along the leg and press it in along the channel, so a
    larger turn bends the bundle against its stiffness at the clip's mouth or drags it
    across the wall it leaves by."""
    legs: list[Leg] = []
    start, heading = cable.connector_position, cable.exit_direction
    for k, name in enumerate(cable.route):
        clip = clips[name]
        end = clip.position
        direction = (end[0] - start[0], end[1] - start[1])
        through = channel_direction(clip, direction)
        enter = min(angle_between(direction, clip.axis), angle_between(direction,
                                                                        (-clip.axis[0],
                                                                         -clip.axis[1])))
        legs.append(Leg(cable.name, k, name, start, end, angle_between(heading, direction),
                        enter, through))
        start, heading = end, through
    return legs


def route_length(cable: CableConfig, clips: dict[str, ClipConfig], tail: float) -> float:
    """[m] bundle the route needs: its legs, the last clip's half length, `tail` beyond."""
    legs = leg_turns(cable, clips)
    return sum(leg.length for leg in legs) + 0.5 * clips[cable.route[-1]].length + tail


def _gap(gap: float) -> str:
    return "overlaps" if gap <= 0.0 else f"{gap * 1e3:.1f} mm from"


def check_routes(board: Board) -> None:
    """The refusals of harness_learning.board.layout's docstring that need only the board
    (its clips' places, the legs' turns, the cables' lengths); BoardConfigError naming the
    field and the value."""
    rules, cables, clips = board.rules, board.cables, board.clips
    names = list(clips)
    for k, name in enumerate(names):
        w = f"clips.{name}.position"
        fp = clip_footprint(clips[name])
        for other in names[:k]:
            gap = polygon_distance(fp, clip_footprint(clips[other]))
            if gap < rules.clearance:
                raise BoardConfigError(f"{w} = {list(clips[name].position)}: {_gap(gap)} clip "
                                       f"{other!r} (routing.clearance = {rules.clearance} m)")
        for cable in cables.values():
            gap = polygon_distance(fp, connector_footprint(cable))
            if gap < rules.clearance:
                raise BoardConfigError(f"{w} = {list(clips[name].position)}: {_gap(gap)} the "
                                       f"connector block of {cable.name!r} "
                                       f"(routing.clearance = {rules.clearance} m)")
            dx, dy = cable.exit_direction
            x, y = cable.connector_position
            lying = ((x, y), (x + cable.length * dx, y + cable.length * dy))
            if polygon_distance(fp, lying) < 0.5 * cable.diameter:
                raise BoardConfigError(f"{w} = {list(clips[name].position)}: on cable "
                                       f"{cable.name!r} where it lies (straight from its "
                                       "connector along connector_yaw)")
    for cable in cables.values():
        w = f"cables.{cable.name}"
        legs = leg_turns(cable, clips)
        for leg in legs:
            where = "its connector" if leg.index == 0 else f"clip {cable.route[leg.index - 1]!r}"
            ends = {leg.clip, *([cable.route[leg.index - 1]] if leg.index else [])}
            for other, clip in clips.items():
                gap = polygon_distance((leg.start, leg.end), clip_footprint(clip))
                if other not in ends and gap < 0.5 * cable.diameter + rules.clearance:
                    raise BoardConfigError(
                        f"{w}.route[{leg.index}] = {leg.clip!r}: the leg from {where} passes "
                        f"{'over' if gap <= 0.0 else f'{gap * 1e3:.1f} mm from'} clip "
                        f"{other!r}, which is not on its route "
                        f"(routing.clearance = {rules.clearance} m)")
            for what, turn, at in (("leaves", leg.leave, where),
                                   ("enters", leg.enter, f"the channel of {leg.clip!r}")):
                if turn > rules.max_turn:
                    raise BoardConfigError(
                        f"{w}.route[{leg.index}] = {leg.clip!r}: the leg {what} {at} turned "
                        f"{math.degrees(turn):.1f}° (routing.max_turn = {rules.max_turn} rad, "
                        f"{math.degrees(rules.max_turn):.1f}°)")
        need = route_length(cable, clips, rules.tail)
        if need > cable.length:
            raise BoardConfigError(
                f"{w}.length = {cable.length}: the route {list(cable.route)} needs {need:.3f} m "
                f"(legs {' + '.join(f'{leg.length:.3f}' for leg in legs)} m, half of "
                f"{cable.route[-1]!r}, routing.tail = {rules.tail} m)")
