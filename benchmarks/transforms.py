"""Benchmark: Homography and Resize of a 1920×1080 field and image, median ms.

Run: ``python benchmarks/transforms.py [--repeat N]``. The floor is ``cv2.warpPerspective``
of a 3-channel float32 image of the same size (bilinear), the cost of moving three
numbers per pixel; a field warp moves three (latitude and the up vector) plus validity
and the Jacobian, so the target is within 3× of it.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from collections.abc import Callable

import cv2
import numpy as np

import pfields as pf
from pfields.transforms import Homography, Resize

WIDTH, HEIGHT = 1920, 1080


def median_ms(function: Callable[[], object], repeat: int) -> float:
    function()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def main(repeat: int) -> None:
    cam = pf.Pinhole.from_degrees(WIDTH, HEIGHT, vfov_deg=60, roll_deg=5, pitch_deg=10)
    field64 = pf.perspective_field(cam)
    field32 = field64.astype(np.float32)
    rng = np.random.default_rng(0)
    image8 = rng.integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8)
    image32 = rng.random((HEIGHT, WIDTH, 3), dtype=np.float32)
    warp = pf.transforms.random_perspective(rng, WIDTH, HEIGHT)
    homography = Homography(warp.matrix, WIDTH, HEIGHT)
    resize = Resize(640, 360)
    cv_matrix = warp.matrix
    rows = [
        (
            "cv2.warpPerspective float32 ×3 (floor)",
            lambda: cv2.warpPerspective(image32, cv_matrix, (WIDTH, HEIGHT)),
        ),
        ("Homography.field float32", lambda: homography.field(field32)),
        ("Homography.field float64", lambda: homography.field(field64)),
        ("Homography.image uint8 ×3", lambda: homography.image(image8)),
        ("Homography.image float32 ×3", lambda: homography.image(image32)),
        ("Resize(640, 360).field float32", lambda: resize.field(field32)),
        ("Resize(640, 360).field float64", lambda: resize.field(field64)),
        ("Resize(640, 360).image uint8 ×3", lambda: resize.image(image8)),
        (
            "perspective_field float32 (reference)",
            lambda: pf.perspective_field(cam, dtype=np.float32),
        ),
    ]
    print(
        f"pfields {pf.__version__}, Python {platform.python_version()}, numpy {np.__version__}, "
        f"OpenCV {cv2.__version__}, {platform.machine()}, {cv2.getNumThreads()} OpenCV threads"
    )
    print(f"{WIDTH}×{HEIGHT}, median of {repeat} runs\n")
    floor = None
    print(f"| {'operation':40} | {'median ms':>9} | {'× floor':>7} |")
    print(f"|{'-' * 42}|{'-' * 11}|{'-' * 9}|")
    for name, function in rows:
        ms = median_ms(function, repeat)
        floor = floor or ms
        print(f"| {name:40} | {ms:9.2f} | {ms / floor:7.2f} |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    main(parser.parse_args().repeat)
