"""Benchmark: Homography and Resize of a 1920×1080 field and image, median ms.

Run: ``python benchmarks/transforms.py [--repeat N]``. The floor is ``cv2.warpPerspective``
of a 3-channel float32 image of the same size (bilinear), the cost of moving three
numbers per pixel; a field warp moves three (latitude and the up vector) plus validity
and the Jacobian, so the target is within 2× of it (issues 15 and 24).

``Homography.field`` runs on its default route (the compiled kernel when numba is
installed, ``pfields[fast]``) and on the NumPy route (``PFIELDS_COMPILED=0``) in the same
rounds. Each call's wall clock and CPU time (the process's: OpenCV's threads included)
are recorded: ``× floor`` is the median over rounds of the wall-clock ratio,
``CPU × floor CPU`` the same for CPU time, and ``wall × floor CPU`` compares a call's wall
clock with the floor's CPU time (a one-thread route against OpenCV's work on all its
threads).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import time
from collections.abc import Callable

import cv2
import numpy as np
from _common import numpy_route

import pfields as pf
from pfields.transforms import HFlip, Homography, Resize
from pfields.transforms._warps import KERNELS

WIDTH, HEIGHT = 1920, 1080


def timings(
    functions: list[Callable[[], object]], repeat: int
) -> tuple[list[list[float]], list[list[float]]]:
    """Wall-clock and CPU milliseconds per call; the functions take turns so that load
    hits all alike."""
    for function in functions:
        function()
    wall: list[list[float]] = [[] for _ in functions]
    cpu: list[list[float]] = [[] for _ in functions]
    for _ in range(repeat):
        for k, function in enumerate(functions):
            start, start_cpu = time.perf_counter(), time.process_time()
            function()
            cpu[k].append(1e3 * (time.process_time() - start_cpu))
            wall[k].append(1e3 * (time.perf_counter() - start))
    return wall, cpu


def kernels_line() -> str:
    """Which route ``Homography.field`` takes by default."""
    if KERNELS.module() is None:
        return "transforms' compiled kernel: not in use (numba missing or PFIELDS_COMPILED=0)"
    import numba

    return f"transforms' compiled kernel: numba {numba.__version__}, one thread"


class Case:
    """The benchmark's inputs: a 1080p pinhole field (float64 and float32), two random
    images, a random homography and the floor (``cv2.warpPerspective`` of the float32
    image by it)."""

    def __init__(self) -> None:
        self.camera = pf.Pinhole.from_degrees(WIDTH, HEIGHT, vfov_deg=60, roll_deg=5, pitch_deg=10)
        self.field64 = pf.perspective_field(self.camera)
        self.field32 = self.field64.astype(np.float32)
        rng = np.random.default_rng(0)
        self.image8 = rng.integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8)
        self.image32 = rng.random((HEIGHT, WIDTH, 3), dtype=np.float32)
        warp = pf.transforms.random_perspective(rng, WIDTH, HEIGHT)
        self.homography = Homography(warp.matrix, WIDTH, HEIGHT)
        # OpenCV pixel centres are integers: shift by half a pixel, pass the inverse map.
        shift = np.array([[1.0, 0, 0.5], [0, 1.0, 0.5], [0, 0, 1.0]])
        self.cv_inverse = np.linalg.inv(shift) @ np.linalg.inv(warp.matrix) @ shift

    def floor(self) -> object:
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        return cv2.warpPerspective(self.image32, self.cv_inverse, (WIDTH, HEIGHT), flags=flags)


def main(repeat: int) -> None:
    case = Case()
    cam, homography = case.camera, case.homography
    field32, field64, image8, image32 = case.field32, case.field64, case.image8, case.image32
    resize = Resize(640, 360)
    rows = [
        ("cv2.warpPerspective float32 ×3 (floor)", case.floor),
        ("Homography.field float32", lambda: homography.field(field32)),
        ("Homography.field float32, NumPy route", numpy_route(lambda: homography.field(field32))),
        ("Homography.field float64", lambda: homography.field(field64)),
        ("Homography.field float64, NumPy route", numpy_route(lambda: homography.field(field64))),
        ("HFlip.field float32 (exact, reference)", lambda: HFlip().field(field32)),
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
        f"OpenCV {cv2.__version__}, {platform.machine()}, {cv2.getNumThreads()} OpenCV threads, "
        f"{os.cpu_count()} CPUs"
    )
    print(kernels_line())
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"{WIDTH}×{HEIGHT}, {repeat} runs each, taking turns; uptime: {load}\n")
    wall, cpu = timings([function for _, function in rows], repeat)

    def ratio(a: list[float], b: list[float]) -> float:
        # The median over rounds of each round's ratio (load hits a round alike).
        return statistics.median(x / y for x, y in zip(a, b, strict=True))

    header = ["operation", "median ms", "min ms", "× floor", "CPU ms", "CPU × floor CPU",
              "wall × floor CPU"]  # fmt: skip
    print("| " + " | ".join(header) + " |")
    print("|---|" + "---:|" * (len(header) - 1))
    for (name, _), ts, cs in zip(rows, wall, cpu, strict=True):
        cells = [
            f"{statistics.median(ts):.2f}",
            f"{min(ts):.2f}",
            f"{ratio(ts, wall[0]):.2f}",
            f"{statistics.median(cs):.2f}",
            f"{ratio(cs, cpu[0]):.2f}",
            f"{ratio(ts, cpu[0]):.2f}",
        ]
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    main(parser.parse_args().repeat)
