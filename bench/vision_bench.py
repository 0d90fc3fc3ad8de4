"""Binarisation speed (DESIGN §1–4), measured side by side in one run.

At 640×480 and 1920×1080, on a chequerboard scene with cables under a brightness change
and noise:

* ``Binarizer.mask``: the static frame normalised once, as camera_node uses it;
* ``binarize``: one call with both frames (static normalised each time, fresh buffers);
* ``binarize_numpy``: the straightforward numpy-only version of the same formula;

plus the numpy/OpenCV time ratio and a check that the masks agree (outside the float32
tolerance band of THRESHOLD_TOLERANCE grey levels). Targets: ≤ 5 ms at 640×480 and
≤ 25 ms at 1920×1080 per mask on the 2-core development machine.

Prints a markdown table. --quick: the same measurements, best of 2 with shorter timing loops.

Run: python bench/vision_bench.py [--repeats 7] [--quick]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from harness_learning.vision.clip_check import (
    THRESHOLD_TOLERANCE,
    Binarizer,
    binarize,
    binarize_numpy,
)

SIZES = ((640, 480), (1920, 1080))  # [px] width × height
TARGETS_MS = {(640, 480): 5.0, (1920, 1080): 25.0}
QUICK_REPEATS = 2  # best of this many with --quick
QUICK_MIN_TIME = 0.05  # [s] timing loop per measurement with --quick (else 0.3)


def frames(width: int, height: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(static, dynamic) BGR uint8: random-colour chequerboard; cables, light change, noise."""
    rng = np.random.default_rng(seed)
    cell = max(8, width // 40)  # [px]
    cells = rng.integers(10, 246, (height // cell + 1, width // cell + 1, 3), dtype=np.uint8)
    board = np.repeat(np.repeat(cells, cell, axis=0), cell, axis=1)[:height, :width].copy()
    scene = board.copy()
    for _ in range(5):
        points = np.column_stack([rng.integers(0, width, 5), rng.integers(0, height, 5)])
        colour = tuple(int(c) for c in rng.integers(10, 246, 3))
        cv2.polylines(scene, [points.astype(np.int32)], False, colour, max(4, width // 30))

    def observe(image: np.ndarray, gain: float, offset: float) -> np.ndarray:
        frame = image * gain + offset + rng.normal(0.0, 2.0, image.shape)
        return np.clip(np.rint(frame), 0, 255).astype(np.uint8)

    return observe(board, 1.0, 0.0), observe(scene, 0.85, 8.0)


def per_call(fn, repeats: int, min_time: float = 0.3) -> float:
    """Best-of-``repeats`` time per call [s], each repeat looping for ≥ min_time / repeats."""
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        if time.perf_counter() - t0 >= min_time / repeats:
            break
        n *= 2
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=None,
                        help=f"best of this many repeats (default 7; {QUICK_REPEATS} with --quick)")
    parser.add_argument("--quick", action="store_true",
                        help="the same measurements with shorter timing loops (a few seconds)")
    args = parser.parse_args()
    repeats = args.repeats or (QUICK_REPEATS if args.quick else 7)
    min_time = QUICK_MIN_TIME if args.quick else 0.3
    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads; best of {repeats}")
    print("| size | Binarizer.mask | binarize | numpy | numpy/mask | numpy/binarize | target "
          "| agree |")
    print("|---|---|---|---|---|---|---|---|")
    for width, height in SIZES:
        static, dynamic = frames(width, height)
        binarizer = Binarizer(static)
        reference, blurred = binarize_numpy(static, dynamic)
        differ = binarizer.mask(dynamic) != reference
        agree = bool(np.all(np.abs(blurred[differ] - 15.0) <= THRESHOLD_TOLERANCE))
        t_mask = per_call(lambda b=binarizer, d=dynamic: b.mask(d), repeats, min_time)
        t_full = per_call(lambda s=static, d=dynamic: binarize(s, d), repeats, min_time)
        t_numpy = per_call(lambda s=static, d=dynamic: binarize_numpy(s, d), min(3, repeats),
                           min_time=0.0)
        target = TARGETS_MS[(width, height)]
        print(f"| {width}x{height} | {t_mask * 1e3:.2f} ms | {t_full * 1e3:.2f} ms "
              f"| {t_numpy * 1e3:.1f} ms | {t_numpy / t_mask:.1f}x | {t_numpy / t_full:.1f}x "
              f"| {target:.0f} ms | {'yes' if agree else 'NO'} |")


if __name__ == "__main__":
    main()
