"""board_markers: the statics of config/board.yaml, and the nominal marker frame they are
placed by, checked against the marker the real simulated top camera sees."""

import numpy as np
import pytest

from harness_learning.alignment.config import load_alignment_config
from harness_learning.alignment.marker import detect_marker
from harness_learning.board.layout import load_board
from harness_learning.board.scene import clip_box, connector_box
from harness_learning.ros import board_markers as bm

BOARD = load_board()


def marker_pose(m) -> np.ndarray:
    """(4, 4) pose of a Marker in its frame."""
    t = np.eye(4)
    q = m.pose.orientation
    x, y, z, w = q.x, q.y, q.z, q.w
    t[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    t[:3, 3] = [m.pose.position.x, m.pose.position.y, m.pose.position.z]
    return t


def test_nominal_marker_pose_is_where_the_simulated_camera_sees_the_marker():
    from harness_learning.sim.world import World
    world = World.from_files(str(bm.PACKAGE_ROOT / "config" / "board.yaml"))
    try:
        detection = detect_marker(world.render_top(), world.camera_info("top")["K"], None,
                                  load_alignment_config(bm.PACKAGE_ROOT / "config" /
                                                        "alignment.yaml").marker)
        seen = world.camera_pose("top") @ detection.T_camera_marker
    finally:
        world.close()
    nominal = bm.nominal_marker_pose(BOARD.area)
    assert np.linalg.norm(seen[:3, 3] - nominal[:3, 3]) < 3e-3  # [m]
    angle = np.arccos(np.clip((np.trace(seen[:3, :3].T @ nominal[:3, :3]) - 1) / 2, -1, 1))
    assert angle < np.radians(1.0)


def test_statics_hold_the_plate_the_marker_the_connectors_and_the_clips():
    markers = bm.board_statics(BOARD, "panda_link0", np.eye(4))
    by_ns = {}
    for m in markers:
        by_ns.setdefault(m.ns, []).append(m)
    assert {ns: len(ms) for ns, ms in by_ns.items()} == {
        "board": 1, "marker": 2, "connectors": len(BOARD.cables), "clips": len(BOARD.clips)}
    plate = by_ns["board"][0]
    a = BOARD.area
    assert plate.scale.x == pytest.approx(a.x_max - a.x_min)
    assert plate.pose.position.z + plate.scale.z / 2 == pytest.approx(0.0)  # top at z = 0
    for m, clip in zip(by_ns["clips"], BOARD.clips.values(), strict=True):
        np.testing.assert_allclose(marker_pose(m), clip_box(clip).pose(), atol=1e-9)
    for m, cable in zip(by_ns["connectors"], BOARD.cables.values(), strict=True):
        np.testing.assert_allclose(marker_pose(m), connector_box(cable).pose(), atol=1e-9)
    assert all(m.frame_locked and m.header.frame_id == "panda_link0" for m in markers)


def test_statics_in_the_board_frame_land_on_the_configured_board():
    nominal = bm.nominal_marker_pose(BOARD.area)
    in_board = bm.board_statics(BOARD, "board", np.linalg.inv(nominal))
    in_base = bm.board_statics(BOARD, "panda_link0", np.eye(4))
    for m, ref in zip(in_board, in_base, strict=True):
        assert m.header.frame_id == "board"
        np.testing.assert_allclose(nominal @ marker_pose(m), marker_pose(ref), atol=1e-9)

