"""Board texture: a dense chequerboard of random colours (thesis fig. 3.7) with an ArUco marker.

Images are RGB uint8, row 0 at the board's x_max edge, column 0 at its y_max edge, so that the
texture reads like the top camera's view (image right = −y, image up = +x of panda_link0).
"""

from __future__ import annotations

import cv2
import numpy as np

from .config import BoardArea

ARUCO_DICTIONARY = cv2.aruco.DICT_4X4_50


def aruco_marker(marker_id: int, side_px: int) -> np.ndarray:
    """The OpenCV DICT_4X4_50 marker `marker_id` as a side_px × side_px grey uint8 image."""
    dictionary = cv2.aruco.Dictionary_get(ARUCO_DICTIONARY)
    return cv2.aruco.drawMarker(dictionary, marker_id, side_px)


def random_chequerboard(rows: int, cols: int, seed: int) -> np.ndarray:
    """rows × cols × 3 random saturated colours, neighbours never alike (high contrast)."""
    rng = np.random.default_rng(seed)
    hues = rng.uniform(0, 180, size=(rows, cols))
    # Alternate bright and dark cells so that neighbours always differ in brightness too.
    parity = (np.add.outer(np.arange(rows), np.arange(cols)) % 2).astype(float)
    value = np.where(parity > 0, rng.uniform(150, 255, (rows, cols)),
                     rng.uniform(40, 120, (rows, cols)))
    sat = rng.uniform(150, 255, size=(rows, cols))
    hsv = np.stack([hues, sat, value], axis=-1).astype(np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)


def board_texture(area: BoardArea) -> np.ndarray:
    """The whole board as an RGB image (see the module doc for its orientation)."""
    ppm = area.texture_px_per_m
    h = round((area.x_max - area.x_min) * ppm)
    w = round((area.y_max - area.y_min) * ppm)
    rows = int(np.ceil((area.x_max - area.x_min) / area.cell))
    cols = int(np.ceil((area.y_max - area.y_min) / area.cell))
    cells = random_chequerboard(rows, cols, area.colour_seed)
    cell_px = area.cell * ppm
    r_idx = np.minimum((np.arange(h) / cell_px).astype(int), rows - 1)
    c_idx = np.minimum((np.arange(w) / cell_px).astype(int), cols - 1)
    img = cells[r_idx][:, c_idx].copy()
    # The marker with a white quiet zone of one marker cell (a sixth of its side) around it.
    side = round(area.marker_size * ppm)
    quiet = side // 6 + 1
    mx, my = area.marker_position
    r0 = round((area.x_max - mx) * ppm) - side // 2
    c0 = round((area.y_max - my) * ppm) - side // 2
    img[r0 - quiet:r0 + side + quiet, c0 - quiet:c0 + side + quiet] = 255
    marker = aruco_marker(area.marker_id, side)
    img[r0:r0 + side, c0:c0 + side] = marker[..., None]
    return img


def png_bytes(rgb: np.ndarray) -> bytes:
    """PNG encoding of an RGB image, for MuJoCo's in-memory assets."""
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError(f"PNG encoding failed for an image of shape {rgb.shape}")
    return buf.tobytes()
