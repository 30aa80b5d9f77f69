"""Benchmark perspective_field: ``python benchmarks/fields.py``.

Prints a Markdown table of median milliseconds and peak extra memory for every model and
path at 640×480 and 1920×1080, beside the memory-bandwidth floor (allocating and filling
the output arrays once) and, for the closed forms, the ratio to the pinhole's closed form
of the same size and dtype in the same run. The lens models (every distortion model) run
in float32, their closed form only.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_ms, peak_mib, table

import pfields as pf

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
        "brown_conrady radial (k1, k2)": pf.BrownConrady.from_fov(
            w, h, 1.2, k1=-0.1, k2=0.01, **POSE
        ),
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
        "kannala_brandt (k1…k4)": pf.KannalaBrandt.from_fov(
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


def main() -> None:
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
                    "",
                    f"{out_mib:.1f}",
                    "",
                ]
            )
            every = dict(cameras(w, h))
            if dtype is np.float32:
                every.update(lenses(w, h))
            pinhole_ms = math.nan
            for name, cam in every.items():
                methods = ["closed_form", "finite_difference"]
                if name not in cameras(2, 2):
                    methods = ["closed_form"]
                for method in methods:
                    if dtype is np.float32 and name != "pinhole" and method != "closed_form":
                        continue

                    def run(cam=cam, method=method, dtype=dtype):
                        return pf.perspective_field(cam, method=method, dtype=dtype)

                    ms = median_ms(run, repeat=5)
                    if name == "pinhole" and method == "closed_form":
                        pinhole_ms = ms
                    ratio = f"{ms / pinhole_ms:.1f}" if method == "closed_form" else ""
                    extra = peak_mib(run) - out_mib
                    rows.append(
                        [
                            f"{w}×{h}",
                            f"{name} {method}",
                            np.dtype(dtype).name,
                            f"{ms:.1f}",
                            ratio,
                            f"{out_mib:.1f}",
                            f"{extra:.1f}",
                        ]
                    )
    print(f"Machine: {machine()}\n")
    header = ["size", "camera / path", "dtype", "median ms", "× pinhole", "output MiB"]
    print(table([*header, "extra peak MiB"], rows))


if __name__ == "__main__":
    main()
