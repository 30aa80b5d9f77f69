"""Benchmark pictures and applications: ``python benchmarks/viz.py``.

Prints a Markdown table of median milliseconds for draw_field (full picture and its parts),
the horizon, the vertical vanishing point, APFD retrieval and the sliding-window
aggregation (with a predictor that costs nothing, so the table shows pfields' own work).
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_ms, table

import pfields as pf


def rows_for(w: int, h: int) -> list[list[str]]:
    cam = pf.Pinhole.from_degrees(w, h, vfov_deg=60, roll_deg=10, pitch_deg=20)
    fisheye = pf.UnifiedSpherical.from_fov(w, h, 2.6, xi=0.9, roll=0.2, pitch=0.4)
    field = pf.perspective_field(cam)
    image = np.random.default_rng(0).integers(0, 256, (h, w, 3), dtype=np.uint8)
    cache: dict[tuple[int, int], pf.PerspectiveField] = {}

    def predict(crop: np.ndarray) -> pf.PerspectiveField:
        key = crop.shape[:2]
        if key not in cache:
            cache[key] = pf.perspective_field(pf.Pinhole.from_fov(key[1], key[0], 1.0))
        return cache[key]

    no_lines = {"contour_levels_deg": (), "horizon": False}
    cases = [
        ("draw_field (overlay, 17 contours, arrows)", lambda: pf.viz.draw_field(image, field), 7),
        (
            "draw_field, overlay only",
            lambda: pf.viz.draw_field(image, field, length=0, **no_lines),
            7,
        ),
        (
            "draw_field, arrows only",
            lambda: pf.viz.draw_field(image, field, overlay_alpha=0, **no_lines),
            7,
        ),
        (
            "draw_field, contours only",
            lambda: pf.viz.draw_field(image, field, overlay_alpha=0, length=0),
            7,
        ),
        ("latitude_colormap", lambda: pf.viz.latitude_colormap(field.latitude), 7),
        ("horizon_from_field", lambda: pf.horizon_from_field(field), 7),
        ("horizon_line, pinhole (closed form)", lambda: pf.horizon_line(cam), 7),
        ("horizon_line, unified (traced every 1 px)", lambda: pf.horizon_line(fisheye), 3),
        ("horizon_line, unified (every 4 px)", lambda: pf.horizon_line(fisheye, step=4.0), 7),
        ("vertical_vanishing_point", lambda: pf.vertical_vanishing_point(field), 7),
        (
            "sliding_window 12×18, 0.5×0.5 (free predictor)",
            lambda: pf.sliding_window(predict, image),
            3,
        ),
    ]
    out = []
    for name, fn, repeat in cases:
        ms = median_ms(fn, repeat=repeat)
        out.append([f"{w}×{h}", name, f"{ms:.3f}" if ms < 1 else f"{ms:.1f}"])
    return out


def main() -> None:
    rows = rows_for(640, 480) + rows_for(1920, 1080)
    bg = pf.perspective_field(pf.Pinhole.from_degrees(640, 480, vfov_deg=70, pitch_deg=20))
    sprites = [
        pf.perspective_field(pf.Pinhole.from_degrees(128, 128, vfov_deg=60, pitch_deg=p))
        for p in np.linspace(-40, 40, 8)
    ]
    ms = median_ms(lambda: pf.rank_by_apfd(bg, (200, 200, 128, 128), sprites), repeat=3)
    rows.append(["640×480, box 128²", "rank_by_apfd, 8 sprites × 13 rotations", f"{ms:.1f}"])
    print(f"Machine: {machine()}, OpenCV {cv2.__version__}")
    print()
    print(table(["size", "operation", "median ms"], rows))


if __name__ == "__main__":
    main()
