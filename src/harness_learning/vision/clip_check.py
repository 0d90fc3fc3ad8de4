"""Binarisation of the top camera image and the clip-insertion check.

Thesis 4.2.1 (eqs. 4.1–4.6) and 5.1.4, made precise by DESIGN.md §1–5:

1. each frame is min–max normalised to [0, 255] on its own (eq. 4.1, over all three
   channels together), and its greyscale is computed from the normalised frame and
   normalised again;
2. ``R = (|S_R−D_R| + |S_G−D_G| + |S_B−D_B| + 3|SG−DG|) / 6`` without uint8 wrap-around
   (R is the exact quotient, not truncated);
3. ``R_F`` = normalised Gaussian blur of R (3×3, σ = 1.5 px; border: reflect-101);
4. mask = 255 where ``R_F > T``;
5. a clip counts as inserted when its pixel rectangle of the mask holds two or more
   components after a morphological opening and a minimum blob area (the clip hides a
   stretch of the cable and cuts it in two).

Exactness: normalisation (4.1) is rounded to the nearest integer, ties up, in integer
arithmetic through a lookup table; the greyscale is OpenCV's fixed-point BT.601 conversion
``(3735·B + 19235·G + 9798·R + 2^14) >> 15``; the sum of differences is an exact integer.
The only floating-point step is the blur, done in float32 (error < 1e-5 grey levels); the
comparison is made against T + THRESHOLD_TOLERANCE / 2 so that an exact tie R_F = T (a flat
region at R = T) stays 0 as in the formula, and only a pixel whose exact R_F lies within
THRESHOLD_TOLERANCE of T may come out differently from the real-number result. ``binarize_numpy``
is the straightforward numpy-only version of the same formula (float64 blur), used as the
reference by the tests and the benchmark.

Images are BGR uint8, H×W×3, as OpenCV and cv_bridge's "bgr8" give them; pixel rectangles
are in image coordinates: x to the right, y down, origin at the top-left pixel.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

#: [grey levels] band above T in which the float32 blur may decide differently from exact R_F.
THRESHOLD_TOLERANCE = 1e-4
DEFAULT_CONFIG = Path(__file__).resolve().parents[3] / "config" / "camera.yaml"


@dataclass(frozen=True)
class Roi:
    """A pixel rectangle [px]: top-left corner (x, y), x right, y down; width × height."""

    x: int
    y: int
    width: int
    height: int

    def __post_init__(self) -> None:
        for key in ("x", "y", "width", "height"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ValueError(f"roi {key} must be an integer pixel count, got {value!r}")
        for key in ("x", "y"):
            if getattr(self, key) < 0:
                raise ValueError(f"roi {key} must be >= 0 px, got {getattr(self, key)}")
        for key in ("width", "height"):
            if getattr(self, key) <= 0:
                raise ValueError(f"roi {key} must be > 0 px, got {getattr(self, key)}")

    def __str__(self) -> str:
        return f"(x={self.x}, y={self.y}, width={self.width}, height={self.height})"


@dataclass(frozen=True)
class VisionConfig:
    """Parameters of the mask and insertion check and of the camera node (config/camera.yaml;
    see that file for meaning). Not the simulated camera (sim.config.CameraConfig)."""

    threshold: float  # T of DESIGN §4 [grey levels]
    blur_kernel: int  # [px] odd side of the Gaussian kernel
    blur_sigma: float  # [px]
    opening_kernel: int  # [px] side of the opening's square kernel; 1 = no opening
    min_blob_area: int  # [px] components with fewer pixels are ignored
    timeout: float  # [s] wall time to wait for a fresh frame
    clip_regions: Mapping[str, Roi]

    def __post_init__(self) -> None:
        _check_threshold(self.threshold)
        _check_blur(self.blur_kernel, self.blur_sigma)
        _check_int("opening_kernel", self.opening_kernel, 1)
        _check_int("min_blob_area", self.min_blob_area, 0)
        if not _is_number(self.timeout) or not self.timeout > 0:
            raise ValueError(f"camera config: timeout must be > 0 s, got {self.timeout!r}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "camera config") -> VisionConfig:
        """Builds and validates the config; errors name the source, the key and the value."""
        if not isinstance(data, Mapping):
            raise ValueError(f"{source}: expected a mapping, got {type(data).__name__}")
        keys = ("threshold", "blur_kernel", "blur_sigma", "opening_kernel", "min_blob_area",
                "timeout", "clip_regions")
        unknown = sorted(set(data) - set(keys))
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {unknown}; expected {list(keys)}")
        missing = [k for k in keys if k not in data]
        if missing:
            raise ValueError(f"{source}: missing key(s) {missing}")
        regions = data["clip_regions"]
        if not isinstance(regions, Mapping) or not regions:
            raise ValueError(f"{source}: clip_regions must be a non-empty mapping of clip name "
                             f"to {{x, y, width, height}}, got {regions!r}")
        rois = {}
        for name, rect in regions.items():
            fields = ("x", "y", "width", "height")
            if not isinstance(rect, Mapping) or set(rect) != set(fields):
                raise ValueError(f"{source}: clip_regions.{name} must have exactly the keys "
                                 f"{list(fields)}, got {rect!r}")
            try:
                rois[str(name)] = Roi(**{k: rect[k] for k in fields})
            except ValueError as err:
                raise ValueError(f"{source}: clip_regions.{name}: {err}") from None
        try:
            return cls(**{k: data[k] for k in keys[:-1]}, clip_regions=rois)
        except ValueError as err:
            raise ValueError(f"{source}: {str(err).removeprefix('camera config: ')}") from None

    def roi(self, clip: str) -> Roi:
        """The pixel rectangle of ``clip`` in the top camera image."""
        if clip not in self.clip_regions:
            raise ValueError(f"no clip region named {clip!r}; known: {sorted(self.clip_regions)}")
        return self.clip_regions[clip]


def load_camera_config(path: str | Path | None = None) -> VisionConfig:
    """Loads config/camera.yaml (or ``path``) into a validated :class:`VisionConfig`."""
    path = Path(path) if path is not None else DEFAULT_CONFIG
    with open(path, encoding="utf-8") as stream:
        data = yaml.safe_load(stream)
    return VisionConfig.from_dict(data, source=str(path))


@dataclass(frozen=True)
class InsertionResult:
    """Outcome of the insertion check: the decision and what it was based on."""

    inserted: bool  # two or more components left in the clip's region
    n_components: int  # components with at least min_blob_area pixels
    areas: tuple[int, ...]  # [px] their areas, largest first
    ignored_areas: tuple[int, ...]  # [px] areas of the smaller components dropped
    roi: Roi


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float | np.number) and not isinstance(value, bool)


def _check_int(key: str, value: Any, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"camera config: {key} must be an integer >= {minimum}, got {value!r}")


def _check_threshold(threshold: Any) -> None:
    if not _is_number(threshold) or not 0 <= threshold < 255:
        raise ValueError(f"camera config: threshold must be in [0, 255) grey levels, "
                         f"got {threshold!r}")


def _check_blur(kernel: Any, sigma: Any) -> None:
    _check_int("blur_kernel", kernel, 1)
    if kernel % 2 == 0:
        raise ValueError(f"camera config: blur_kernel must be odd, got {kernel}")
    if not _is_number(sigma) or not sigma > 0:
        raise ValueError(f"camera config: blur_sigma must be > 0 px, got {sigma!r}")


def _describe(image: Any) -> str:
    if not isinstance(image, np.ndarray):
        return type(image).__name__
    return f"{image.shape} {image.dtype}"


def _is_bgr8(image: Any) -> bool:
    return (isinstance(image, np.ndarray) and image.dtype == np.uint8 and image.ndim == 3
            and image.shape[2] == 3 and image.size > 0)


def check_frames(static_bgr: Any, dynamic_bgr: Any) -> None:
    """Raises ValueError naming both shapes unless both are H×W×3 uint8 of the same size."""
    both = f"static frame {_describe(static_bgr)}, dynamic frame {_describe(dynamic_bgr)}"
    if not (_is_bgr8(static_bgr) and _is_bgr8(dynamic_bgr)):
        raise ValueError(f"frames must be non-empty H×W×3 uint8 BGR images: {both}")
    if static_bgr.shape != dynamic_bgr.shape:
        raise ValueError(f"frames differ in size: {both}")


def minmax_lut(low: int, high: int) -> np.ndarray:
    """Eq. 4.1 as a 256-entry uint8 table: round((v − low)·255/(high − low)), ties up.

    A constant image (``high == low``) maps to 0, as cv2.normalize does.
    """
    if high <= low:
        return np.zeros(256, dtype=np.uint8)
    values = np.clip(np.arange(256, dtype=np.int64), low, high) - low
    span = high - low
    return ((values * 510 + span) // (2 * span)).astype(np.uint8)


def _normalize(image: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    low, high, _, _ = cv2.minMaxLoc(image.reshape(image.shape[0], -1))
    return cv2.LUT(image, minmax_lut(int(low), int(high)), dst=out)


def normalize_frame(bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DESIGN §1: eq. 4.1 on a BGR uint8 frame, and on the greyscale of the result.

    Returns (normalised BGR H×W×3, normalised grey H×W), uint8.
    """
    check_frames(bgr, bgr)
    normalized = _normalize(np.ascontiguousarray(bgr))
    return normalized, _normalize(cv2.cvtColor(normalized, cv2.COLOR_BGR2GRAY))


class Binarizer:
    """Masks of change against one static frame (DESIGN §1–4), reusing its buffers.

    The static frame is normalised once. Not thread-safe: one caller at a time.
    ``threshold`` T [grey levels], ``blur_kernel`` [px] odd side, ``blur_sigma`` [px].
    """

    def __init__(self, static_bgr: np.ndarray, threshold: float = 15.0, blur_kernel: int = 3,
                 blur_sigma: float = 1.5) -> None:
        check_frames(static_bgr, static_bgr)
        _check_threshold(threshold)
        _check_blur(blur_kernel, blur_sigma)
        self.static_bgr, self.static_grey = normalize_frame(static_bgr)
        self.threshold = float(threshold)
        self._ksize, self._sigma = (blur_kernel, blur_kernel), float(blur_sigma)
        height, width = static_bgr.shape[:2]
        self._bgr = np.empty((height, width, 3), np.uint8)
        self._channels = [np.empty((height, width), np.uint8) for _ in range(3)]
        self._grey = np.empty((height, width), np.uint8)
        self._sum = np.empty((height, width), np.uint16)
        self._total = np.empty((height, width), np.float32)
        self._blurred = np.empty((height, width), np.float32)

    @property
    def shape(self) -> tuple[int, int, int]:
        """(height, width, 3) [px] of the frames this binarizer accepts."""
        return self.static_bgr.shape

    def mask(self, dynamic_bgr: np.ndarray) -> np.ndarray:
        """Mono8 H×W mask, 255 where R_F > T; ValueError naming both shapes on a mismatch."""
        check_frames(self.static_bgr, dynamic_bgr)
        dynamic = _normalize(np.ascontiguousarray(dynamic_bgr), out=self._bgr)
        grey = cv2.cvtColor(dynamic, cv2.COLOR_BGR2GRAY, dst=self._grey)
        grey = _normalize(grey, out=grey)
        cv2.absdiff(self.static_bgr, dynamic, dst=dynamic)
        blue, green, red = cv2.split(dynamic, self._channels)
        total = cv2.add(blue, green, dst=self._sum, dtype=cv2.CV_16U)
        cv2.add(total, red, dst=total, dtype=cv2.CV_16U)
        cv2.absdiff(self.static_grey, grey, dst=grey)
        # 6R = |ΔB| + |ΔG| + |ΔR| + 3|ΔGrey| <= 1530, an exact integer also in float32.
        six_r = cv2.addWeighted(total, 1.0, grey, 3.0, 0.0, dst=self._total, dtype=cv2.CV_32F)
        blurred = cv2.GaussianBlur(six_r, self._ksize, self._sigma, dst=self._blurred,
                                   borderType=cv2.BORDER_REFLECT_101)
        # R_F > T  <=>  blur(6R) > 6T, the blur being linear.
        level = 6.0 * (self.threshold + THRESHOLD_TOLERANCE / 2)
        return cv2.compare(blurred, level, cv2.CMP_GT)


def binarize(static_bgr: np.ndarray, dynamic_bgr: np.ndarray, threshold: float = 15.0,
             blur_kernel: int = 3, blur_sigma: float = 1.5) -> np.ndarray:
    """Mask of what changed between two BGR uint8 H×W×3 frames (DESIGN §1–4).

    ``threshold`` T [grey levels], ``blur_kernel`` [px] odd side, ``blur_sigma`` [px].
    Returns mono8 H×W, 255 where the blurred difference R_F > T, else 0.
    Raises ValueError naming both frames' shapes if they differ in size or type.
    For many masks against one static frame use :class:`Binarizer`.
    """
    check_frames(static_bgr, dynamic_bgr)
    return Binarizer(static_bgr, threshold, blur_kernel, blur_sigma).mask(dynamic_bgr)


def binarize_numpy(static_bgr: np.ndarray, dynamic_bgr: np.ndarray, threshold: float = 15.0,
                   blur_kernel: int = 3, blur_sigma: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """The same formula written plainly in numpy (float64 blur): the reference.

    Returns (mask mono8 H×W, R_F float64 H×W [grey levels]).
    """
    check_frames(static_bgr, dynamic_bgr)

    def normalized(image: np.ndarray) -> np.ndarray:
        image = image.astype(np.int64)
        low, high = image.min(), image.max()
        if high == low:
            return np.zeros_like(image)
        return ((image - low) * 510 + (high - low)) // (2 * (high - low))

    def grey(bgr: np.ndarray) -> np.ndarray:
        return (3735 * bgr[..., 0] + 19235 * bgr[..., 1] + 9798 * bgr[..., 2] + 2**14) >> 15

    static, dynamic = normalized(static_bgr), normalized(dynamic_bgr)
    total = np.abs(static - dynamic).sum(axis=2) + 3 * np.abs(
        normalized(grey(static)) - normalized(grey(dynamic)))
    r = total / 6.0
    half = blur_kernel // 2
    taps = np.exp(-((np.arange(blur_kernel) - half) ** 2) / (2.0 * blur_sigma**2))
    weights = np.outer(taps, taps) / taps.sum() ** 2
    padded = np.pad(r, half, mode="reflect")
    height, width = r.shape
    blurred = np.zeros_like(r)
    for i in range(blur_kernel):
        for j in range(blur_kernel):
            blurred += weights[i, j] * padded[i:i + height, j:j + width]
    return np.where(blurred > threshold, 255, 0).astype(np.uint8), blurred


def insertion_detected(mask: np.ndarray, roi: Roi | tuple[int, int, int, int],
                       opening_kernel: int = 3, min_blob_area: int = 40) -> InsertionResult:
    """DESIGN §5: is the cable in the clip whose pixel rectangle is ``roi``?

    ``mask`` mono8 H×W (nonzero = changed); ``roi`` a :class:`Roi` or (x, y, width, height)
    [px]; ``opening_kernel`` [px] side of the square opening kernel (1 = none);
    ``min_blob_area`` [px]. The crop is opened, its 8-connected components counted, those
    smaller than ``min_blob_area`` dropped; two or more left means inserted.
    """
    roi = roi if isinstance(roi, Roi) else Roi(*roi)
    if not (isinstance(mask, np.ndarray) and mask.dtype == np.uint8 and mask.ndim == 2):
        raise ValueError(f"mask must be an H×W uint8 image, got {_describe(mask)}")
    _check_int("opening_kernel", opening_kernel, 1)
    _check_int("min_blob_area", min_blob_area, 0)
    height, width = mask.shape
    if roi.x + roi.width > width or roi.y + roi.height > height:
        raise ValueError(f"roi {roi} exceeds the mask of {width}x{height} px (shape {mask.shape})")
    crop = mask[roi.y:roi.y + roi.height, roi.x:roi.x + roi.width]
    crop = cv2.compare(crop, 0, cv2.CMP_GT)
    if opening_kernel > 1:
        square = cv2.getStructuringElement(cv2.MORPH_RECT, (opening_kernel, opening_kernel))
        crop = cv2.morphologyEx(crop, cv2.MORPH_OPEN, square)
    count, _, stats, _ = cv2.connectedComponentsWithStats(crop, connectivity=8)
    areas = sorted((int(a) for a in stats[1:count, cv2.CC_STAT_AREA]), reverse=True)
    kept = tuple(a for a in areas if a >= min_blob_area)
    ignored = tuple(a for a in areas if a < min_blob_area)
    return InsertionResult(len(kept) >= 2, len(kept), kept, ignored, roi)
