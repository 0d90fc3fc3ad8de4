"""The routes of board.yaml (cables.<c>.route, routing): read and checked once at load, each
refusal naming the field and the value; the checks that need the robot or the top camera
(board.routing.check_reach_and_view); the camera's pinhole against the simulation's."""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest
import yaml

from harness_learning.board.fields import BoardConfigError
from harness_learning.board.layout import board_from_dict, default_board_yaml
from harness_learning.board.routes import leg_turns, polygon_distance, route_length
from harness_learning.board.routing import (
    DEFAULT_SHAPE,
    TopCamera,
    check_reach_and_view,
    load_top_camera,
    sub_path_points,
)
from harness_learning.robot.config import default_robot_config


@pytest.fixture(scope="module")
def raw() -> dict:
    with open(default_board_yaml()) as fh:
        return yaml.safe_load(fh)


def edited(raw: dict, edit) -> dict:
    out = copy.deepcopy(raw)
    edit(out)
    return out


def test_the_thesis_board_routes_every_cable_through_clip1_then_clip2(raw) -> None:
    board = board_from_dict(raw)
    assert board.order == ("spc", "tpc", "epc")
    for cable in board.cables.values():
        assert cable.route == ("clip1", "clip2")
    for clip in board.clips.values():
        assert clip.routing == ("spc", "tpc", "epc")  # stacked as laid: spc lowest


def test_the_laying_order_sets_the_stacking_order_in_a_shared_clip(raw) -> None:
    board = board_from_dict(edited(raw, lambda r: r["routing"].__setitem__(
        "order", ["epc", "spc", "tpc"])))
    assert board.order == ("epc", "spc", "tpc")
    assert board.clips["clip1"].routing == ("epc", "spc", "tpc")


def test_a_clip_only_some_cables_pass_stacks_only_those(raw) -> None:
    board = board_from_dict(edited(raw, lambda r: r["cables"]["tpc"].__setitem__(
        "route", ["clip1"])))
    assert board.clips["clip2"].routing == ("spc", "epc")
    assert board.clips["clip1"].routing == ("spc", "tpc", "epc")


def test_leg_turns_and_route_length_are_the_straight_legs(raw) -> None:
    board = board_from_dict(raw)
    legs = leg_turns(board.cables["spc"], board.clips)
    assert [leg.clip for leg in legs] == ["clip1", "clip2"]
    assert legs[0].length == pytest.approx(math.hypot(0.035, 0.22))
    assert legs[1].length == pytest.approx(0.2)
    assert legs[0].leave == pytest.approx(math.atan2(0.035, 0.22), abs=1e-4)
    assert legs[1].leave == pytest.approx(0.0, abs=1e-4)
    assert route_length(board.cables["spc"], board.clips, 0.03) == pytest.approx(
        math.hypot(0.035, 0.22) + 0.2 + 0.01 + 0.03)


def test_polygon_distance_of_apart_touching_and_overlapping_squares() -> None:
    square = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))
    assert polygon_distance(square, tuple((x + 3.0, y) for x, y in square)) == pytest.approx(2.0)
    assert polygon_distance(square, tuple((x + 0.5, y + 0.5) for x, y in square)) == 0.0
    assert polygon_distance(((2.0, 0.5), (3.0, 0.5)), square) == pytest.approx(1.0)


def _set(path: tuple, value):
    def edit(r: dict) -> None:
        d = r
        for key in path[:-1]:
            d = d[key]
        d[path[-1]] = value
    return edit


REFUSALS = [
    (_set(("cables", "spc", "route"), ["clip1", "clip9"]),
     ["cables.spc.route[1] = 'clip9'", "unknown clip"]),
    (_set(("cables", "spc", "route"), []), ["cables.spc.route = []"]),
    (_set(("cables", "spc", "route"), ["clip1", "clip1"]), ["cables.spc.route[1] = 'clip1'",
                                                            "twice"]),
    (_set(("routing", "order"), ["spc", "tpc", "xpc"]),
     ["routing.order[2] = 'xpc'", "unknown cable"]),
    (_set(("routing", "order"), ["spc", "tpc"]), ["routing.order", "'epc' is never laid"]),
    (_set(("clips", "clip2", "position"), [0.74, -0.18]),
     ["clips.clip2.position = [0.74, -0.18]", "off the board"]),
    (_set(("clips", "clip2", "position"), [0.5, -0.005]),
     ["clips.clip2.position = [0.5, -0.005]", "from clip 'clip1'", "routing.clearance"]),
    (_set(("clips", "clip2", "position"), [0.5, 0.02]),
     ["clips.clip2.position = [0.5, 0.02]", "overlaps clip 'clip1'"]),
    (_set(("clips", "clip1", "position"), [0.49, 0.225]),
     ["clips.clip1.position = [0.49, 0.225]", "from the connector block of 'spc'"]),
    (_set(("clips", "clip1", "position"), [0.465, 0.0]),
     ["clips.clip1.position = [0.465, 0.0]", "on cable 'spc' where it lies"]),
    (_set(("cables", "spc", "length"), 0.3),
     ["cables.spc.length = 0.3", "needs 0.463 m"]),
    (_set(("clips", "clip2", "position"), [0.70, -0.10]),
     ["cables.spc.route[1] = 'clip2'", "leaves clip 'clip1' turned 59.0°", "routing.max_turn"]),
    (_set(("clips", "clip2", "yaw"), 0.0),
     ["cables.spc.route[1] = 'clip2'", "enters the channel of 'clip2' turned 90.0°"]),
    (_set(("cables", "spc", "connector_yaw"), 0.0),
     ["cables.spc.route[0] = 'clip1'", "leaves its connector turned"]),
    (_set(("clips", "clip1", "routing"), ["tpc", "spc", "epc"]),
     ["clips.clip1.routing = ['tpc', 'spc', 'epc']", "stack ['spc', 'tpc', 'epc']"]),
    (_set(("clips", "clip1", "channel_height"), 0.015),
     ["clips.clip1.channel_height = 0.015", "stack 0.0205 m"]),
    (_set(("routing", "max_turn"), 2.0), ["routing.max_turn = 2.0"]),
    (_set(("cables", "tpc", "route"), ["clip2"]),
     ["cables.tpc.route[0] = 'clip2'", "clip 'clip1', which is not on its route"]),
]


@pytest.mark.parametrize("edit, needles", REFUSALS)
def test_a_bad_route_is_refused_at_load_naming_the_field_and_the_value(raw, edit,
                                                                         needles) -> None:
    with pytest.raises(BoardConfigError) as error:
        board_from_dict(edited(raw, edit))
    for needle in needles:
        assert needle in str(error.value)


def test_a_board_without_routes_is_refused(raw) -> None:
    with pytest.raises(BoardConfigError, match=r"cables\.spc\.route: missing"):
        board_from_dict(edited(raw, lambda r: r["cables"]["spc"].pop("route")))
    with pytest.raises(BoardConfigError, match=r"routing: missing"):
        board_from_dict(edited(raw, lambda r: r.pop("routing")))


# --- the robot and the camera -----------------------------------------------------------------


def test_the_thesis_board_is_in_reach_and_in_view(raw) -> None:
    check_reach_and_view(board_from_dict(raw), default_robot_config(), load_top_camera(),
                         picture_position=(0.25, 0.45, 0.35))


def test_a_point_out_of_the_pandas_reach_is_refused_naming_the_route(raw) -> None:
    far = edited(raw, lambda r: r["board"].__setitem__("x_max", 1.3))
    for cable in far["cables"].values():  # the whole layout 0.45 m further out
        cable["connector_position"][0] += 0.45
    for clip in far["clips"].values():
        clip["position"][0] += 0.45
    far["board"]["marker_position"][0] += 0.45
    board = board_from_dict(far)  # the plane checks pass
    with pytest.raises(BoardConfigError, match=r"cables\.spc\.route\[0\] = 'clip1': the grasp "
                                               r"on the bundle .* out of the Panda's reach"):
        check_reach_and_view(board, default_robot_config(), load_top_camera())


def test_a_transport_and_approach_out_of_reach_are_refused_naming_the_point(raw) -> None:
    high = replace(DEFAULT_SHAPE, approach_rise=0.9)
    with pytest.raises(BoardConfigError, match=r"cables\.spc\.route\[0\] = 'clip1': its "
                                               r"transport point .* out of the Panda's reach"):
        check_reach_and_view(board_from_dict(raw), default_robot_config(), load_top_camera(),
                             high)


def test_a_clip_out_of_the_top_cameras_view_is_refused(raw) -> None:
    camera = replace(load_top_camera(), position=(0.525, 0.25, 0.80))
    with pytest.raises(BoardConfigError, match=r"clips\.clip2\.position = \[0\.5, -0\.18\]: its "
                                               r"region in the top camera image .* leaves the "
                                               r"640x480 image"):
        check_reach_and_view(board_from_dict(raw), default_robot_config(), camera)


def test_a_picture_position_in_view_or_out_of_reach_is_refused(raw) -> None:
    board = board_from_dict(raw)
    with pytest.raises(BoardConfigError, match=r"picture_position = \[0\.5, 0\.0, 0\.35\]: the "
                                               r"fingers would be in the top camera's image"):
        check_reach_and_view(board, default_robot_config(), load_top_camera(),
                             picture_position=[0.5, 0.0, 0.35])
    with pytest.raises(BoardConfigError, match=r"picture_position = \[1\.5, 1\.5, 0\.35\]: out of "
                                               r"the Panda's reach"):
        check_reach_and_view(board, default_robot_config(), load_top_camera(),
                             picture_position=[1.5, 1.5, 0.35])


def test_the_pinhole_matches_the_simulated_top_camera_and_its_clip_regions(raw,
                                                                           tmp_path) -> None:
    from harness_learning.sim import World, load_board_config

    yawed = edited(raw, _set(("clips", "clip2", "yaw"), 1.309))  # 75°, off the axes
    yawed["clips"]["clip2"]["position"] = [0.57, -0.16]
    (tmp_path / "board.yaml").write_text(yaml.safe_dump(yawed))
    world = World(load_board_config(tmp_path / "board.yaml"), noise=False)
    camera = TopCamera.of(world.board.top_camera)
    points = np.array([[0.3, 0.2, 0.0], [0.7, -0.3, 0.05], [0.5, 0.02, 0.028]])
    np.testing.assert_allclose(camera.project(points), world.project("top", points), atol=1e-9)
    for name, clip in world.board.clips.items():
        assert camera.clip_region_px(clip) == world.clip_region_px(name, margin=0.025)
    assert camera == load_top_camera()


def test_sub_path_points_end_on_the_channel_axis_at_the_stack_height(raw) -> None:
    board = board_from_dict(raw)
    ends = {(s.cable, s.clip): s for s in sub_path_points(board)}
    clip = board.clips["clip1"]
    for cable, below in (("spc", 0.0), ("tpc", 0.006), ("epc", 0.013)):
        s = ends[(cable, "clip1")]
        r = 0.5 * board.cables[cable].diameter
        assert s.end == pytest.approx((0.5, 0.02, clip.floor + below + r))
        for point in (s.approach, s.entry):
            assert point[:2] == pytest.approx(clip.position)
        assert s.end[2] < s.entry[2] < s.approach[2]
