"""The MuJoCo harness world: config validation, model, cameras, a scripted insertion, states."""

from __future__ import annotations

import copy

import cv2
import numpy as np
import pytest
import yaml

from harness_learning import vision
from harness_learning.sim import BoardConfigError, World, load_board_config
from harness_learning.sim.config import board_config_from_dict, default_board_yaml

# Fingers pointing down, the bundle between the plates running along panda_link0 y.
R_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
PICTURE = (0.35, 0.35, 0.35)  # [m] TCP out of the top camera's view


def raw_board() -> dict:
    with open(default_board_yaml()) as fh:
        return yaml.safe_load(fh)


class Driver:
    """Moves the TCP along straight lines through IK, 10 physics steps per IK point."""

    def __init__(self, world: World) -> None:
        self.w = world
        self.q = world.joint_positions
        self.log: list[tuple[float, float, float, float]] = []

    def go(self, p, speed: float = 0.05, record: bool = False) -> None:
        k = self.w.kinematics
        p0 = k.forward(self.q)[:3, 3]
        p = np.asarray(p, dtype=float)
        n = max(1, int(np.linalg.norm(p - p0) / speed / 0.01))
        for i in range(1, n + 1):
            T = np.eye(4)
            T[:3, :3] = R_DOWN
            T[:3, 3] = p0 + (p - p0) * i / n
            self.q = k.inverse(T, self.q)
            for _ in range(10):
                self.w.step(self.q)
                if record:
                    f = float(np.linalg.norm(self.w.wrench()[:3]))
                    self.log.append((self.w.time, f, self.w.contact_penetration(),
                                     self.w.clip_deflection("clip1")))

    def grasp_at(self, p) -> None:
        self.go((p[0], p[1], 0.06), speed=0.3)
        self.go(p, speed=0.1)
        assert self.w.grasp()


def insert_spc_into_clip1(drv: Driver) -> None:
    """Grasp SPC beyond clip1, lift it towards the connector, shift over the clip, press down."""
    r = drv.w.board.cables["spc"].diameter / 2
    drv.grasp_at((0.465, -0.035, r + 0.0005))
    drv.go((0.465, -0.02, 0.05), record=True)
    drv.go((0.506, -0.02, 0.05), record=True)
    drv.go((0.506, -0.03, 0.012), record=True)


@pytest.fixture(scope="module")
def inserted():
    """One world through the SPC insertion; yields (world, driver, facts recorded on the way)."""
    w = World(load_board_config(default_board_yaml()), seed=1, noise=False)
    drv = Driver(w)
    facts = {"initial_points": w.cable_points("spc")}
    drv.go(PICTURE, speed=0.3)
    facts["static"] = w.render_top()
    insert_spc_into_clip1(drv)
    facts["in_clip_pushed"] = w.cable_in_clip("spc", "clip1")
    facts["log"] = np.array(drv.log)
    w.release()
    drv.go((0.506, -0.03, 0.10), speed=0.1)
    drv.go(PICTURE, speed=0.3)
    w.step(drv.q, 300)
    facts["released_points"] = w.cable_points("spc")
    yield w, drv, facts
    w.close()


# ---- configuration --------------------------------------------------------------------------
def test_packaged_board_config_loads_three_bundles_and_two_clips() -> None:
    b = load_board_config(default_board_yaml())
    assert sorted(b.cables) == ["epc", "spc", "tpc"]
    assert [b.cables[n].poles for n in ("spc", "tpc", "epc")] == [6, 10, 11]
    assert sorted(b.clips) == ["clip1", "clip2"]


@pytest.mark.parametrize("path, value, words", [
    (("cables", "spc", "length"), -0.2, ["cables.spc.length", "-0.2"]),
    (("clips", "clip1", "position"), [0.9, 0.0], ["clips.clip1.position", "0.9", "off the board"]),
    (("clips", "clip2", "routing"), ["spc", "xpc"], ["clips.clip2.routing", "'xpc'"]),
    (("contact", "solref"), [0.001, 1.0], ["contact.solref", "0.001"]),
    (("cables", "tpc", "rgb"), [0.1, 2.0, 0.1], ["cables.tpc.rgb", "2.0"]),
])
def test_bad_board_entry_raises_naming_key_and_value(path, value, words) -> None:
    raw = copy.deepcopy(raw_board())
    node = raw
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(BoardConfigError) as err:
        board_config_from_dict(raw)
    for word in words:
        assert word in str(err.value)


def test_missing_key_is_named() -> None:
    raw = copy.deepcopy(raw_board())
    del raw["cables"]["epc"]["diameter"]
    with pytest.raises(BoardConfigError, match=r"cables\.epc\.diameter: missing"):
        board_config_from_dict(raw)


# ---- model, cameras ---------------------------------------------------------------------------
def test_fresh_world_has_cables_lying_beside_the_clips() -> None:
    w = World(load_board_config(default_board_yaml()), noise=False)
    assert w.dt == pytest.approx(0.001)
    for name, cable in w.board.cables.items():
        pts = w.cable_points(name)
        assert pts.shape == (cable.segments + 1, 3)
        assert np.linalg.norm(pts[0, :2] - cable.connector_position) < 1e-3
        assert np.all(np.abs(pts[:, 2] - cable.diameter / 2) < 1.5e-3)  # resting on the board
        for clip in w.board.clips:
            assert not w.cable_in_clip(name, clip)
    with pytest.raises(KeyError, match="xpc"):
        w.cable_points("xpc")
    assert w.grasp() is False  # the ready pose is far above every bundle
    w.close()


def test_wrist_camera_sees_the_aruco_marker_from_above(inserted) -> None:
    w, drv, _ = inserted
    mx, my = w.board.area.marker_position
    drv.go((mx - 0.06, my, 0.25), speed=0.3)
    img = w.render_wrist()
    info = w.camera_info("wrist")
    assert img.shape == (info["height"], info["width"], 3) and img.dtype == np.uint8
    dictionary = cv2.aruco.Dictionary_get(cv2.aruco.DICT_4X4_50)
    corners, ids, _ = cv2.aruco.detectMarkers(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), dictionary)
    assert ids is not None and ids.ravel().tolist() == [w.board.area.marker_id]
    # The detected centre is where the camera model projects the marker centre.
    centre = w.project("wrist", np.array([[mx, my, 0.0]]))[0]
    assert np.linalg.norm(corners[0][0].mean(axis=0) - centre) < 3.0
    drv.go(PICTURE, speed=0.3)


# ---- insertion ----------------------------------------------------------------------------------
def test_pressed_bundle_is_in_the_clip_and_stays_after_release(inserted) -> None:
    w, _, facts = inserted
    assert facts["in_clip_pushed"]
    assert w.cable_in_clip("spc", "clip1")
    assert not w.cable_in_clip("spc", "clip2")
    assert not w.cable_in_clip("tpc", "clip1")


def test_insertion_deflects_the_lip_which_closes_again(inserted) -> None:
    w, _, facts = inserted
    assert facts["log"][:, 3].max() > 0.004  # [m] the bundle pushed the lip aside
    assert w.clip_deflection("clip1") < 0.0005  # closed over the bundle
    assert w.clip_deflection("clip2") < 0.0005


def test_contacts_penetrate_little_during_the_insertion(inserted) -> None:
    _, _, facts = inserted
    assert facts["log"][:, 2].max() < 0.0015  # [m]
    assert facts["log"][:, 1].max() < 40.0  # [N] along the scripted insertion


def test_top_camera_mask_splits_the_inserted_bundle_in_the_clip_region(inserted) -> None:
    w, _, facts = inserted
    mask = vision.binarize(facts["static"], w.render_top())
    assert vision.insertion_detected(mask, w.clip_region_px("clip1")).inserted
    assert not vision.insertion_detected(mask, w.clip_region_px("clip2")).inserted


def test_reset_restores_cable_positions_within_a_millimetre(inserted) -> None:
    w, _, facts = inserted
    w.save_state("spc1_done")
    w.reset()
    assert np.max(np.linalg.norm(w.cable_points("spc") - facts["initial_points"], axis=1)) < 1e-3
    assert not w.cable_in_clip("spc", "clip1")
    w.restore_state("spc1_done")
    assert np.max(np.linalg.norm(w.cable_points("spc") - facts["released_points"], axis=1)) < 1e-3
    assert w.cable_in_clip("spc", "clip1")
    with pytest.raises(KeyError, match="nope"):
        w.restore_state("nope")


def test_pulling_past_the_cable_length_gives_a_large_force() -> None:
    w = World(load_board_config(default_board_yaml()), noise=False)
    drv = Driver(w)
    r = w.board.cables["spc"].diameter / 2
    drv.grasp_at((0.465, -0.035, r + 0.0005))
    drv.go((0.465, -0.035, 0.02), record=True)
    lifted = max(f for _, f, _, _ in drv.log)
    drv.go((0.465, -0.08, 0.02), record=True)  # 4.5 cm further from the fixed connector
    assert max(f for _, f, _, _ in drv.log) > max(60.0, 3 * lifted)
    w.close()


# ---- sensor noise and determinism --------------------------------------------------------
def _short_run(seed: int, noise: bool) -> np.ndarray:
    w = World(load_board_config(default_board_yaml()), seed=seed, noise=noise)
    drv = Driver(w)
    r = w.board.cables["tpc"].diameter / 2
    drv.grasp_at((0.535, -0.035, r + 0.0005))
    drv.go((0.535, -0.03, 0.02), record=True)
    w.close()
    return np.array(drv.log)[:, 1]


def test_zero_noise_repeats_exactly_and_noise_seeds_differ_slightly() -> None:
    a, b = _short_run(0, False), _short_run(0, False)
    np.testing.assert_array_equal(a, b)
    c, d = _short_run(1, True), _short_run(2, True)
    assert np.any(c != d)
    assert np.max(np.abs(c - d)) < 1.0  # [N] noise of 0.05 N per component
    assert abs(c.mean() - a.mean()) < 0.1


def test_board_pose_moves_the_board_and_its_cables() -> None:
    w = World(load_board_config(default_board_yaml()), noise=False)
    before = w.cable_points("epc")
    region = w.clip_region_px("clip1")
    w.set_board_pose(0.01, -0.02, 0.0)
    np.testing.assert_allclose(w.cable_points("epc"), before + np.array([0.01, -0.02, 0.0]),
                               atol=1e-6)
    assert w.clip_region_px("clip1") != region
    w.set_board_pose(0.0, 0.0, 0.05)
    assert w.board_pose == (0.0, 0.0, 0.05)
    with pytest.raises(ValueError, match="yaw"):
        w.set_board_pose(0.0, 0.0, float("nan"))
    w.close()
