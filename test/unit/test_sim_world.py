"""The MuJoCo harness world: config validation, model, cameras, a scripted insertion, states.

The scripted insertions here hold the bundle with the weld grasp (fingers.grasp = "weld", the
test option): they check the clips, lips, camera and states independently of the friction
grasp, which test_sim_grasp and test_sim_tasks cover."""

from __future__ import annotations

import copy
import dataclasses

import cv2
import numpy as np
import pytest
import yaml
from sim_probe import patient_robot

from harness_learning import core
from harness_learning.sim import BoardConfigError, World, load_board_config
from harness_learning.sim.config import board_config_from_dict, default_board_yaml
from harness_learning.vision import clip_check

# Fingers pointing down, the bundle between the plates running along panda_link0 y.
R_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
PICTURE = (0.35, 0.35, 0.35)  # [m] TCP out of the top camera's view


def weld_board():
    """The packaged board with the weld grasp (the bundle cannot slide in the fingers)."""
    board = load_board_config(default_board_yaml())
    return dataclasses.replace(board, fingers=dataclasses.replace(board.fingers, grasp="weld"))


def raw_board() -> dict:
    with open(default_board_yaml()) as fh:
        return yaml.safe_load(fh)


class Driver:
    """Moves the TCP along straight lines through IK points 10 physics steps apart (joints
    interpolated linearly in between); the
    fingers point down, turned by yaw [rad] about the vertical (0: bundle along y)."""

    def __init__(self, world: World) -> None:
        self.w = world
        self.q = world.joint_positions
        self.yaw = 0.0
        self.log: list[tuple[float, float, float, float]] = []
        self.clip = "clip1"

    def go(self, p, speed: float = 0.05, record: bool = False, yaw: float | None = None) -> None:
        k = self.w.kinematics
        p0 = k.forward(self.q)[:3, 3]
        p = np.asarray(p, dtype=float)
        y0, y1 = self.yaw, self.yaw if yaw is None else yaw
        n = max(1, int(np.linalg.norm(p - p0) / speed / 0.01), int(abs(y1 - y0) / 0.02))
        for i in range(1, n + 1):
            a = y0 + (y1 - y0) * i / n
            T = np.eye(4)
            T[:3, :3] = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0],
                                  [0.0, 0.0, 1.0]]) @ R_DOWN
            T[:3, 3] = p0 + (p - p0) * i / n
            q0, self.q = self.q, k.inverse(T, self.q)
            for j in range(1, 11):
                self.w.step(q0 + (self.q - q0) * j / 10)
                if record:
                    f = float(core.contact_force(self.w.wrench(), self.w.tool.d_sc))
                    self.log.append((self.w.time, f, self.w.contact_penetration(),
                                     self.w.clip_deflection(self.clip)))
        self.yaw = y1

    def grasp_at(self, p, yaw: float = 0.0) -> None:
        self.go((p[0], p[1], 0.06), speed=0.3, yaw=yaw)
        self.go(p, speed=0.1)
        assert self.w.grasp()
        self.w.step(self.q, 100)  # the fingers close (the grasp weld pulls the bundle in)


def lying_point(w: World, cable: str, xy) -> tuple[np.ndarray, float]:
    """The point of the bundle's axis nearest to xy [m] where it lies now, and the yaw [rad]
    that turns the fingers across it (0 when the bundle runs along y)."""
    pts = w.cable_points(cable)
    fine = np.vstack([pts[:-1] + s * (pts[1:] - pts[:-1]) for s in np.linspace(0, 1, 20)])
    i = int(np.argmin(np.linalg.norm(fine[:, :2] - np.asarray(xy), axis=1)))
    a, b = pts[i % (len(pts) - 1)], pts[i % (len(pts) - 1) + 1]
    yaw = float(np.arctan2(b[1] - a[1], b[0] - a[0]) + np.pi / 2)
    yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2  # an axis: modulo half a turn
    return fine[i], yaw


# The SPC and TPC sub-paths of thesis ch. 6 in their order: cable, clip, where to grasp the
# bundle (xy [m], nearest axis point), lift-off, above the clip, into the chamfer, pressed in
# (TCP [m]). The EPC on top of the stack is left to the friction grasp's chain (test_sim_tasks):
# welded rigidly it keeps a lip it was pressed onto from swinging closed.
INSERTIONS = {
    "spc1": ("spc", "clip1", (0.465, -0.020), [(0.470, -0.010, 0.035), (0.500, 0.020, 0.045),
                                               (0.500, 0.020, 0.030), (0.500, 0.020, 0.010)]),
    "spc2": ("spc", "clip2", (0.469, -0.221), [(0.475, -0.205, 0.035), (0.500, -0.180, 0.045),
                                               (0.500, -0.180, 0.030), (0.500, -0.180, 0.010)]),
    "tpc1": ("tpc", "clip1", (0.535, -0.020), [(0.530, -0.010, 0.035), (0.500, 0.020, 0.050),
                                               (0.500, 0.020, 0.035), (0.500, 0.020, 0.014)]),
    "tpc2": ("tpc", "clip2", (0.531, -0.219), [(0.530, -0.205, 0.035), (0.500, -0.180, 0.050),
                                               (0.500, -0.180, 0.035), (0.500, -0.180, 0.014)]),
}


def insert(drv: Driver, name: str) -> dict:
    """Grasp the bundle where it lies, route it into the clip, release, retreat, settle."""
    w = drv.w
    cable, clip, xy, path = INSERTIONS[name]
    p, yaw = lying_point(w, cable, xy)
    drv.grasp_at(p, yaw=yaw)
    assert w.grasped == cable
    drv.log, drv.clip = [], clip
    drv.go(path[0], record=True, yaw=0.0)
    for q in path[1:]:
        drv.go(q, record=True)
    facts = {"pushed_in": w.cable_in_clip(cable, clip), "log": np.array(drv.log)}
    w.release()
    drv.go((path[-1][0], path[-1][1], 0.10), speed=0.1)
    drv.go(PICTURE, speed=0.3)
    w.step(drv.q, 300)
    facts["in_clips"] = {(c, k): w.cable_in_clip(c, k) for c in w.board.cables
                         for k in w.board.clips}
    facts["deflection"] = {k: w.clip_deflection(k) for k in w.board.clips}
    w.save_state(f"{name}_done")
    return facts


@pytest.fixture(scope="module")
def routed():
    """One world through the four insertions in order, each starting from the state the
    previous one left; yields (world, driver, facts per insertion + the static top image)."""
    w = World(weld_board(), seed=1, noise=False, robot=patient_robot())
    drv = Driver(w)
    facts = {"initial_points": w.cable_points("spc")}
    drv.go(PICTURE, speed=0.3)
    facts["static"] = w.render_top()
    for name in INSERTIONS:
        facts[name] = insert(drv, name)
        if name == "spc1":
            facts["spc1_points"] = w.cable_points("spc")
            facts["spc1_top"] = w.render_top()
    facts["final_top"] = w.render_top()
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
    w = World(load_board_config(default_board_yaml()), noise=False, robot=patient_robot())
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
    grasp = w.grasp()  # the ready pose is far above every bundle
    assert not grasp and "no bundle between the fingers" in grasp.message
    w.close()


def test_wrist_camera_sees_the_aruco_marker_from_above(routed) -> None:
    w, drv, _ = routed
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
ORDER = list(INSERTIONS)


@pytest.mark.parametrize("name", ORDER)
def test_each_bundle_goes_in_over_the_routed_ones_and_stays_after_release(routed, name) -> None:
    _, _, facts = routed
    f = facts[name]
    cable, clip = INSERTIONS[name][:2]
    assert f["pushed_in"]
    assert f["in_clips"][(cable, clip)]  # released, fingers away, 0.3 s later
    # Every bundle routed before (including this one's first clip) is still in its clip,
    # none is in a clip it has not been routed through yet.
    done = ORDER[: ORDER.index(name) + 1]
    for c in ("spc", "tpc", "epc"):
        for k in ("clip1", "clip2"):
            routed_here = any(INSERTIONS[n][:2] == (c, k) for n in done)
            assert f["in_clips"][(c, k)] == routed_here, (c, k)


@pytest.mark.parametrize("name", ORDER)
def test_insertion_deflects_the_lip_which_closes_again(routed, name) -> None:
    _, _, facts = routed
    f = facts[name]
    assert f["log"][:, 3].max() > 0.004  # [m] the bundle pushed the lips aside
    for clip, deflection in f["deflection"].items():
        assert deflection < 0.0005, clip  # closed over the bundles


@pytest.mark.parametrize("name", ORDER)
def test_contacts_penetrate_little_and_forces_stay_sensible(routed, name) -> None:
    _, _, facts = routed
    log = facts[name]["log"]
    assert log[:, 2].max() < 0.0015  # [m]
    assert 0.5 < log[:, 1].max() < 40.0  # [N] contact force along the scripted insertion


def test_top_camera_mask_splits_the_inserted_bundle_in_the_clip_region(routed) -> None:
    w, _, facts = routed
    mask = clip_check.binarize(facts["static"], facts["spc1_top"])
    assert clip_check.insertion_detected(mask, w.clip_region_px("clip1")).inserted
    assert not clip_check.insertion_detected(mask, w.clip_region_px("clip2")).inserted
    # After all four, the clips hide a stretch of the stacked bundles in both clips.
    mask = clip_check.binarize(facts["static"], facts["final_top"])
    for clip in ("clip1", "clip2"):
        assert clip_check.insertion_detected(mask, w.clip_region_px(clip)).inserted


def test_reset_restores_cable_positions_within_a_millimetre(routed) -> None:
    w, _, facts = routed
    w.reset()
    assert np.max(np.linalg.norm(w.cable_points("spc") - facts["initial_points"], axis=1)) < 1e-3
    assert not w.cable_in_clip("spc", "clip1")
    w.restore_state("spc1_done")
    assert np.max(np.linalg.norm(w.cable_points("spc") - facts["spc1_points"], axis=1)) < 1e-3
    assert w.cable_in_clip("spc", "clip1")
    with pytest.raises(KeyError, match="nope"):
        w.restore_state("nope")


def test_pulling_past_the_cable_length_gives_a_large_force() -> None:
    w = World(weld_board(), noise=False, robot=patient_robot())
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
    w = World(weld_board(), seed=seed, noise=noise, robot=patient_robot())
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
    w = World(load_board_config(default_board_yaml()), noise=False, robot=patient_robot())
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
