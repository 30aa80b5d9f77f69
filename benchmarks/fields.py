"""Benchmark perspective_field: ``python benchmarks/fields.py [--repeat N] [--sizes]``.

Default: the issue-15 rows at 1920×1080, measured as paired runs that take turns (the
floor, the pinhole closed form and every other model in both dtypes, one call each per
round), so that load from other processes hits all of them alike; the table gives
medians and the ratios to the floor and to the pinhole float32 closed form, per round.
The "floor" allocates and fills the three output arrays once: the memory-bandwidth bound.

The lens models (every distortion model of ``docs/cameras.md``) run in float32.

``--sizes``: the full table (640×480 and 1920×1080, both routes, peak extra memory; the lens
models' closed form in float32).
``--case NAME --repeat 1``: run one case only (e.g. under
``valgrind --tool=callgrind``, whose instruction counts do not depend on the load).
"""

from __future__ import annotations

import argparse
import math
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_ms, peak_mib, table

import pfields as pf

WIDTH, HEIGHT = 1920, 1080
#: Orientation of every benchmarked lens.
POSE = {"roll": 0.2, "pitch": 0.4}


def cameras(w: int, h: int) -> dict[str, pf.Camera]:
    pin = pf.Pinhole.from_degrees(w, h, vfov_deg=60, roll_deg=10, pitch_deg=20, cx=0.45 * w)
    return {
        "pinhole": pin,
        "unified": pf.UnifiedSpherical.from_fov(w, h, 2.6, xi=0.9, roll=0.2, pitch=0.4),
        "equirectangular": pf.Equirectangular(
            w, h, w / (2 * np.pi), h / np.pi, w / 2, h / 2, roll=0.2, pitch=0.4
        ),
        "warped pinhole": pf.Warped(
            pin, np.array([[1.0, 0.05, 3.0], [0.02, 0.95, 2.0], [2e-5, 1e-5, 1.0]]), w, h
        ),
    }


def lenses(w: int, h: int) -> dict[str, pf.Camera]:
    wide = math.radians(150)
    return {
        "brown_conrady radial": pf.BrownConrady.from_fov(w, h, 1.2, k1=-0.1, k2=0.01, **POSE),
        "brown_conrady 12 coefficients": pf.BrownConrady.from_fov(
            w,
            h,
            1.2,
            k1=-0.1,
            k2=0.01,
            p1=1e-3,
            p2=-1e-3,
            k3=1e-3,
            k4=0.01,
            s1=1e-3,
            s3=-1e-3,
            **POSE,
        ),
        "kannala_brandt": pf.KannalaBrandt.from_fov(
            w, h, wide, k1=0.03, k2=-0.005, k3=1e-3, k4=-1e-4, **POSE
        ),
        "thin_prism_fisheye": pf.ThinPrismFisheye.from_fov(
            w, h, wide, k1=0.03, k2=-0.005, p1=1e-3, s1=1e-3, **POSE
        ),
        "rad_tan_thin_prism_fisheye": pf.RadTanThinPrismFisheye.from_fov(
            w, h, wide, k1=0.03, k2=-0.005, p1=1e-3, s1=1e-3, **POSE
        ),
        "fov": pf.FieldOfView.from_fov(w, h, wide, omega=0.9, **POSE),
        "division": pf.Division.from_fov(w, h, wide, k1=-0.2, **POSE),
        "eucm": pf.EnhancedUnified.from_fov(w, h, wide, alpha=0.6, beta=1.1, **POSE),
        "double_sphere": pf.DoubleSphere.from_fov(w, h, wide, xi=-0.2, alpha=0.6, **POSE),
    }


def floor(w: int, h: int, dtype: type) -> None:
    up = np.empty((h, w, 2), dtype=dtype)
    lat = np.empty((h, w), dtype=dtype)
    valid = np.empty((h, w), dtype=bool)
    up.fill(1.0)
    lat.fill(1.0)
    valid.fill(True)


def cases(w: int, h: int) -> dict[str, Callable[[], object]]:
    out: dict[str, Callable[[], object]] = {
        "floor float32": lambda: floor(w, h, np.float32),
        "floor float64": lambda: floor(w, h, np.float64),
    }
    for name, cam in cameras(w, h).items():
        for dtype in (np.float32, np.float64):
            out[f"{name} {np.dtype(dtype).name}"] = lambda cam=cam, dtype=dtype: (
                pf.perspective_field(cam, dtype=dtype)
            )
    for name, cam in lenses(w, h).items():
        out[f"{name} float32"] = lambda cam=cam: pf.perspective_field(cam, dtype=np.float32)
    return out


def paired(repeat: int) -> None:
    functions = cases(WIDTH, HEIGHT)
    for function in functions.values():
        function()
    times: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(repeat):
        for name, function in functions.items():
            start = time.perf_counter()
            function()
            times[name].append(1e3 * (time.perf_counter() - start))
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"Machine: {machine()}; pfields {pf.__version__}")
    print(f"{WIDTH}×{HEIGHT}, {repeat} rounds taking turns; uptime: {load}\n")

    def ratio(name: str, reference: str) -> str:
        per_round = [a / b for a, b in zip(times[name], times[reference], strict=True)]
        return f"{statistics.median(per_round):.2f}"

    rows = []
    for name, ts in times.items():
        dtype = name.rsplit(" ", 1)[1]
        rows.append(
            [
                name,
                f"{statistics.median(ts):.1f}",
                f"{min(ts):.1f}",
                ratio(name, f"floor {dtype}"),
                ratio(name, "pinhole float32"),
                ratio(name, double)
                if (double := name.replace("float32", "float64")) in times
                else "",
            ]
        )
    header = ["case", "median ms", "min ms", "× floor", "× pinhole f32", "f32 / f64"]
    print(table(header, rows))


def sizes() -> None:
    rows = []
    for w, h in [(640, 480), (1920, 1080)]:
        for dtype in (np.float32, np.float64):
            out_mib = (h * w * (3 * np.dtype(dtype).itemsize + 1)) / 2**20
            rows.append(
                [
                    f"{w}×{h}",
                    "output alloc + fill (floor)",
                    np.dtype(dtype).name,
                    f"{median_ms(lambda w=w, h=h, dtype=dtype: floor(w, h, dtype)):.1f}",
                    f"{out_mib:.1f}",
                    "",
                ]
            )
            every = {**cameras(w, h), **(lenses(w, h) if dtype is np.float32 else {})}
            for name, cam in every.items():
                for method in ("closed_form", "finite_difference"):
                    if dtype is np.float32 and method != "closed_form":
                        continue

                    def run(cam=cam, method=method, dtype=dtype):
                        return pf.perspective_field(cam, method=method, dtype=dtype)

                    ms = median_ms(run, repeat=5)
                    extra = peak_mib(run) - out_mib
                    rows.append(
                        [
                            f"{w}×{h}",
                            f"{name} {method}",
                            np.dtype(dtype).name,
                            f"{ms:.1f}",
                            f"{out_mib:.1f}",
                            f"{extra:.1f}",
                        ]
                    )
    print(f"Machine: {machine()}\n")
    print(
        table(["size", "camera / path", "dtype", "median ms", "output MiB", "extra peak MiB"], rows)
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--sizes", action="store_true", help="the full table with memory")
    parser.add_argument("--case", help="run only this case (for callgrind)")
    args = parser.parse_args()
    if args.case:
        function = cases(WIDTH, HEIGHT)[args.case]
        for _ in range(args.repeat):
            function()
    elif args.sizes:
        sizes()
    else:
        paired(args.repeat)
