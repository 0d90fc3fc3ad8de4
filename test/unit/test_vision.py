"""Binarisation and insertion check (harness_learning.vision.clip_check) on generated scenes.

Scenes: a dense chequerboard of random colours (thesis fig. 3.7), cables drawn as thick
polylines — some in colours of background cells —, a global brightness change between the
static and the dynamic frame, and Gaussian sensor noise. The ground truth is where cables
were drawn.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from harness_learning.vision.clip_check import (
    THRESHOLD_TOLERANCE,
    Binarizer,
    Roi,
    VisionConfig,
    binarize,
    binarize_numpy,
    insertion_detected,
    load_camera_config,
    minmax_lut,
    normalize_frame,
)

HEIGHT, WIDTH, CELL = 480, 640, 16  # [px]


def chequerboard(rng: np.random.Generator) -> np.ndarray:
    """Cells of CELL px in random colours in [10, 245] (no saturation, as under good light)."""
    cells = rng.integers(10, 246, (HEIGHT // CELL, WIDTH // CELL, 3), dtype=np.uint8)
    return np.repeat(np.repeat(cells, CELL, axis=0), CELL, axis=1)


def draw_cables(image: np.ndarray, rng: np.random.Generator, n: int, background_colours: bool,
                thickness: tuple[int, int] = (18, 27)) -> np.ndarray:
    """Draws n random polylines, ``thickness`` [px] in [low, high); returns the truth (0/255).

    With ``background_colours`` every other cable has the colour of a background cell.
    """
    truth = np.zeros(image.shape[:2], np.uint8)
    cells = image[CELL // 2::CELL, CELL // 2::CELL].reshape(-1, 3)
    for k in range(n):
        points = np.column_stack([rng.integers(20, WIDTH - 20, 5),
                                  rng.integers(20, HEIGHT - 20, 5)]).astype(np.int32)
        if background_colours and k % 2 == 0:
            colour = cells[rng.integers(len(cells))]
        else:
            colour = rng.integers(10, 246, 3)
        width = int(rng.integers(*thickness))
        cv2.polylines(image, [points], False, tuple(int(c) for c in colour), width)
        cv2.polylines(truth, [points], False, 255, width)
    return truth


def observe(scene: np.ndarray, rng: np.random.Generator, gain: float = 1.0,
            offset: float = 0.0, noise: float = 2.0) -> np.ndarray:
    """Camera frame of a scene: global brightness change, then sensor noise σ [grey levels]."""
    frame = scene.astype(np.float32) * gain + offset + rng.normal(0.0, noise, scene.shape)
    return np.clip(np.rint(frame), 0, 255).astype(np.uint8)


SCENES = {  # kind: (gain, offset, noise σ, cables in background colours)
    "plain": (1.0, 0.0, 2.0, False),
    "background_coloured_cables": (1.0, 0.0, 2.0, True),
    "darker_dynamic_frame": (0.75, 5.0, 2.0, True),
    "brighter_dynamic_frame": (1.08, -10.0, 2.0, True),
    "noisy": (1.0, 0.0, 4.0, True),
}


def iou(mask: np.ndarray, truth: np.ndarray) -> float:
    a, b = mask > 0, truth > 0
    return float((a & b).sum() / (a | b).sum())


@pytest.mark.parametrize("kind", sorted(SCENES))
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_mask_matches_drawn_cables_with_iou_at_least_0_9(kind: str, seed: int) -> None:
    gain, offset, noise, coloured = SCENES[kind]
    rng = np.random.default_rng(seed)
    background = chequerboard(rng)
    scene = background.copy()
    truth = draw_cables(scene, rng, 4, coloured)
    mask = binarize(observe(background, rng), observe(scene, rng, gain, offset, noise))
    assert mask.dtype == np.uint8 and mask.shape == (HEIGHT, WIDTH)
    assert set(np.unique(mask)) <= {0, 255}
    assert iou(mask, truth) >= 0.9, f"{kind}: IoU {iou(mask, truth):.3f}"


@pytest.mark.parametrize("kind", sorted(SCENES))
def test_thin_cables_are_found_and_widened_by_at_most_one_pixel(kind: str) -> None:
    # The 3×3 blur spreads a cable's contrast one pixel beyond its edge, which for
    # 6–10 px cables costs IoU (~0.85); the mask still covers them and stays inside a
    # one-pixel dilation of the truth.
    gain, offset, noise, coloured = SCENES[kind]
    rng = np.random.default_rng(4)
    background = chequerboard(rng)
    scene = background.copy()
    truth = draw_cables(scene, rng, 4, coloured, thickness=(6, 11))
    mask = binarize(observe(background, rng), observe(scene, rng, gain, offset, noise)) > 0
    widened = cv2.dilate(truth, np.ones((3, 3), np.uint8)) > 0
    assert np.count_nonzero(mask & ~widened) == 0
    assert np.count_nonzero(mask & (truth > 0)) >= 0.95 * np.count_nonzero(truth)


@pytest.mark.parametrize("gain, offset", [(1.0, 0.0), (0.75, 5.0), (1.08, -10.0)])
def test_scene_without_change_gives_empty_mask(gain: float, offset: float) -> None:
    rng = np.random.default_rng(7)
    background = chequerboard(rng)
    mask = binarize(observe(background, rng), observe(background, rng, gain, offset))
    assert np.count_nonzero(mask) == 0


def test_brightness_change_without_normalisation_would_flood_the_mask() -> None:
    # The darker frame differs by up to ~60 grey levels before eq. 4.1; after it, by ~1.
    rng = np.random.default_rng(8)
    background = chequerboard(rng)
    darker = observe(background, rng, 0.75, 5.0)
    assert np.abs(background.astype(int) - darker).max() > 40
    assert np.count_nonzero(binarize(background, darker)) == 0


@pytest.mark.parametrize("seed", range(4))
def test_fast_mask_equals_numpy_formula_outside_float_tolerance(seed: int) -> None:
    rng = np.random.default_rng(seed)
    static = rng.integers(0, 256, (97, 131, 3), dtype=np.uint8)
    dynamic = np.clip(static.astype(int) + rng.integers(-30, 31, static.shape), 0, 255)
    dynamic = dynamic.astype(np.uint8)
    for threshold, kernel, sigma in [(15, 3, 1.5), (10, 5, 2.0), (20.5, 1, 0.5)]:
        fast = binarize(static, dynamic, threshold, kernel, sigma)
        reference, blurred = binarize_numpy(static, dynamic, threshold, kernel, sigma)
        differ = fast != reference
        assert np.all(np.abs(blurred[differ] - threshold) <= THRESHOLD_TOLERANCE)
        assert 0 < np.count_nonzero(fast) < fast.size


def test_flat_region_exactly_at_threshold_stays_background() -> None:
    # |ΔB| = |ΔG| = |ΔR| = 15 and |ΔGrey| = 15 in a flat patch: R = R_F = T exactly.
    static = np.full((40, 40, 3), 100, np.uint8)
    static[0, 0], static[0, 1] = 0, 255  # pin min and max so eq. 4.1 is the identity
    dynamic = static.copy()
    dynamic[10:30, 10:30] = 115
    s_bgr, s_grey = normalize_frame(static)
    d_bgr, d_grey = normalize_frame(dynamic)
    assert np.all(np.abs(s_bgr.astype(int) - d_bgr)[12:28, 12:28] == 15)
    assert np.all(np.abs(s_grey.astype(int) - d_grey)[12:28, 12:28] == 15)
    assert np.count_nonzero(binarize(static, dynamic, threshold=15)[12:28, 12:28]) == 0
    assert np.all(binarize(static, dynamic, threshold=14.9)[12:28, 12:28] == 255)


def test_normalisation_is_eq_4_1_and_within_one_level_of_cv2_normalize() -> None:
    rng = np.random.default_rng(5)
    image = rng.integers(37, 201, (60, 80, 3), dtype=np.uint8)
    normalized, grey = normalize_frame(image)
    exact = (image.astype(float) - image.min()) * 255 / (image.max() - image.min())
    assert np.abs(normalized - exact).max() <= 0.5
    assert normalized.min() == 0 and normalized.max() == 255
    raw_grey = cv2.cvtColor(normalized, cv2.COLOR_BGR2GRAY).astype(float)
    exact_grey = (raw_grey - raw_grey.min()) * 255 / (raw_grey.max() - raw_grey.min())
    assert np.abs(grey - exact_grey).max() <= 0.5
    opencv = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX)
    assert np.abs(normalized.astype(int) - opencv).max() <= 1
    assert np.array_equal(minmax_lut(9, 9), np.zeros(256, np.uint8))


def test_differences_do_not_wrap_around() -> None:
    static = np.zeros((20, 20, 3), np.uint8)
    static[0, 0] = 255
    dynamic = static.copy()
    dynamic[5:15, 5:15] = 200  # static - dynamic = -200 would wrap to 56 in uint8
    reference, blurred = binarize_numpy(static, dynamic)
    assert np.array_equal(binarize(static, dynamic), reference)
    assert blurred[10, 10] == pytest.approx(200.0)


def test_binarizer_reuses_static_and_survives_a_frame_of_another_size() -> None:
    rng = np.random.default_rng(11)
    background = chequerboard(rng)
    scene = background.copy()
    truth = draw_cables(scene, rng, 3, False)
    binarizer = Binarizer(background)
    with pytest.raises(ValueError, match=r"\(480, 640, 3\).*\(240, 320, 3\)"):
        binarizer.mask(scene[:240, :320])
    first, second = binarizer.mask(scene), binarizer.mask(scene)
    assert np.array_equal(first, second) and first is not second
    assert iou(first, truth) >= 0.9


@pytest.mark.parametrize("static_shape, static_type, dynamic_shape, dynamic_type", [
    ((480, 640, 3), np.uint8, (480, 641, 3), np.uint8),
    ((480, 640, 3), np.uint8, (480, 640, 3), np.float32),
    ((480, 640, 3), np.uint8, (480, 640), np.uint8),
    ((480, 640, 4), np.uint8, (480, 640, 4), np.uint8),
])
def test_bad_frames_raise_naming_both_shapes(static_shape, static_type, dynamic_shape,
                                             dynamic_type) -> None:
    static = np.zeros(static_shape, static_type)
    dynamic = np.zeros(dynamic_shape, dynamic_type)
    with pytest.raises(ValueError) as error:
        binarize(static, dynamic)
    assert str(static_shape) in str(error.value) and str(dynamic_shape) in str(error.value)


# --- insertion check -----------------------------------------------------------------------
ROI = Roi(200, 180, 80, 60)
CLIP = (228, 195, 252, 225)  # [px] x0, y0, x1, y1 of the clip's body inside the region


def insertion_scene(cable: str, specks: bool = False, seed: int = 3) -> np.ndarray:
    """Mask of a board with one clip; ``cable`` in {under, beside, ending, absent}."""
    rng = np.random.default_rng(seed)
    background = chequerboard(rng)
    cv2.rectangle(background, CLIP[:2], CLIP[2:], (40, 40, 40), -1)
    scene = background.copy()
    paths = {"under": [(120, 210), (340, 212)], "beside": [(120, 233), (340, 233)],
             "ending": [(120, 210), (222, 211)], "absent": []}
    if paths[cable]:
        cv2.polylines(scene, [np.array(paths[cable], np.int32)], False, (30, 160, 230), 10)
    cv2.rectangle(scene, CLIP[:2], CLIP[2:], (40, 40, 40), -1)  # the clip hides the cable
    if specks:
        for x, y in rng.integers(0, [ROI.width - 3, ROI.height - 3], (6, 2)):
            scene[ROI.y + y:ROI.y + y + 2, ROI.x + x:ROI.x + x + 2] = 255 - scene[ROI.y + y,
                                                                            ROI.x + x]
    return binarize(observe(background, rng), observe(scene, rng, 0.9, 6.0))


@pytest.mark.parametrize("specks", [False, True])
def test_cable_under_the_clip_is_inserted(specks: bool) -> None:
    mask = insertion_scene("under", specks)
    result = insertion_detected(mask, ROI)
    assert result.inserted and result.n_components == 2
    raw = insertion_detected(mask, ROI, opening_kernel=1, min_blob_area=1)
    assert raw.n_components >= 2 + (3 if specks else 0)  # the specks were there
    assert all(area > 200 for area in result.areas) and result.roi == ROI


@pytest.mark.parametrize("cable", ["beside", "ending", "absent"])
@pytest.mark.parametrize("specks", [False, True])
def test_cable_beside_ending_inside_or_absent_is_not_inserted(cable: str, specks: bool) -> None:
    mask = insertion_scene(cable, specks)
    result = insertion_detected(mask, ROI)
    assert not result.inserted
    assert result.n_components == (0 if cable == "absent" else 1)
    raw = insertion_detected(mask, ROI, opening_kernel=1, min_blob_area=1)
    assert raw.n_components >= result.n_components + (3 if specks else 0)


def test_specks_are_removed_or_ignored_and_reported() -> None:
    mask = np.zeros((100, 100), np.uint8)
    mask[10:20, 5:60] = 255  # a cable piece
    mask[50, 50] = mask[70:72, 20:22] = 255  # specks the opening removes
    mask[80:86, 80:86] = 255  # a 36 px blob that survives the opening, below min_blob_area
    result = insertion_detected(mask, (0, 0, 100, 100), opening_kernel=3, min_blob_area=40)
    assert (result.inserted, result.n_components, result.areas) == (False, 1, (550,))
    assert result.ignored_areas == (36,)
    assert insertion_detected(mask, (0, 0, 100, 100), 1, 1).n_components == 4


def test_bad_region_or_mask_raises_naming_them() -> None:
    mask = np.zeros((480, 640), np.uint8)
    with pytest.raises(ValueError, match=r"x=600.*width=80.*\(480, 640\)"):
        insertion_detected(mask, Roi(600, 10, 80, 60))
    with pytest.raises(ValueError, match=r"\(480, 640, 3\)"):
        insertion_detected(np.zeros((480, 640, 3), np.uint8), ROI)
    with pytest.raises(ValueError, match="width.*-5"):
        Roi(0, 0, -5, 10)


# --- configuration -------------------------------------------------------------------------
def valid_config() -> dict:
    return {"threshold": 15, "blur_kernel": 3, "blur_sigma": 1.5, "opening_kernel": 3,
            "min_blob_area": 40, "timeout": 2.0,
            "clip_regions": {"clip1": {"x": 1, "y": 2, "width": 3, "height": 4}}}


def test_package_camera_config_loads_with_regions_inside_640x480() -> None:
    config = load_camera_config()
    assert config.threshold == 15 and config.blur_kernel == 3 and config.timeout > 0
    for name, roi in config.clip_regions.items():
        assert roi.x + roi.width <= 640 and roi.y + roi.height <= 480, name
    assert config.roi("clip1") == config.clip_regions["clip1"]


@pytest.mark.parametrize("key, value, words", [
    ("blur_kernel", 4, ["blur_kernel", "4"]),
    ("threshold", -1, ["threshold", "-1"]),
    ("timeout", 0, ["timeout", "0"]),
    ("min_blob_area", 2.5, ["min_blob_area", "2.5"]),
    ("clip_regions", {"clip1": {"x": 1, "y": 2, "width": 0, "height": 4}},
     ["clip_regions.clip1", "width", "0"]),
    ("clip_regions", {"clip1": {"x": 1, "y": 2}}, ["clip_regions.clip1", "width"]),
])
def test_config_errors_name_key_and_value(key: str, value, words: list[str]) -> None:
    data = valid_config()
    data[key] = value
    with pytest.raises(ValueError) as error:
        VisionConfig.from_dict(data, source="camera.yaml")
    for word in ["camera.yaml", *words]:
        assert word in str(error.value)


def test_config_rejects_missing_unknown_keys_and_unknown_clip() -> None:
    data = valid_config()
    del data["timeout"]
    with pytest.raises(ValueError, match="missing.*timeout"):
        VisionConfig.from_dict(data)
    with pytest.raises(ValueError, match="unknown.*treshold"):
        VisionConfig.from_dict({**valid_config(), "treshold": 15})
    with pytest.raises(ValueError, match="clip9.*clip1"):
        VisionConfig.from_dict(valid_config()).roi("clip9")
