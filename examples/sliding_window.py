"""Sliding-window aggregation (paper supplement) for an image that is not perspective.

A model that only knows perspective cameras cannot describe a fisheye image as a whole,
but every half-size window of it is nearly perspective. ``pf.sliding_window`` runs the
model on a 12 × 18 grid of windows of 0.5 H × 0.5 W and averages the predictions per pixel.

The "model" here is a stand-in for a network trained on perspective images: for each
crop it returns the pinhole field that matches the crop at its centre (the roll and
pitch seen there, and the crop's vertical field of view). It learns the crop's place
from two coordinate channels stacked behind the colours.

Run: ``python examples/sliding_window.py [OUT_DIR]`` (default ``docs/gallery``).
"""

import math
import sys
from pathlib import Path

import numpy as np

import pfields as pf

CAMERA = pf.UnifiedSpherical(
    320, 240, fx=150, fy=150, cx=160, cy=120, xi=1.0, roll=math.radians(10), pitch=math.radians(15)
)


def perspective_model(crop):
    """The pinhole field that agrees with the crop at its centre."""
    h, w = crop.shape[:2]
    x0, y0 = crop[0, 0, 3], crop[0, 0, 4]
    centre = np.array([x0 + w / 2, y0 + h / 2])
    at = pf.perspective_at(CAMERA, centre)
    ends, ok = CAMERA.unproject(np.array([[centre[0], y0], [centre[0], y0 + h]]))
    if not (at.valid and ok.all()):
        return pf.PerspectiveField(np.full((h, w, 2), np.nan), np.full((h, w), np.nan))
    vfov = math.acos(float(np.clip(ends[0] @ ends[1], -1, 1)))
    ux, uy = at.up
    cam = pf.Pinhole.from_fov(w, h, vfov, roll=math.atan2(-ux, -uy), pitch=float(at.latitude))
    return pf.perspective_field(cam)


def main(out_dir: Path) -> None:
    pano = pf.synthetic_panorama(2048, 1024, seed=0)
    view = pf.render(pano, CAMERA, yaw=0.6).image
    truth = pf.perspective_field(CAMERA)
    xy = pf.conventions.pixel_centers(CAMERA.width, CAMERA.height) - 0.5
    stacked = np.dstack([view.astype(np.float64), xy])

    whole = pf.sliding_window(perspective_model, stacked, grid=(1, 1), window=(1.0, 1.0))
    windows = pf.sliding_window(perspective_model, stacked)  # the paper's 12 × 18, 0.5 × 0.5
    errors = {
        name: math.degrees(pf.apfd(field, truth))
        for name, field in [("one perspective guess", whole), ("12 x 18 sliding windows", windows)]
    }
    for name, err in errors.items():
        print(f"{name:26} APFD {err:6.2f} deg")
    images = [
        pf.viz.draw_field(view, truth, spacing=22),
        pf.viz.draw_field(view, whole, spacing=22),
        pf.viz.draw_field(view, windows, spacing=22),
    ]
    labels = ["exact fisheye field"] + [f"{n}: APFD {e:.2f} deg" for n, e in errors.items()]
    sheet = pf.viz.contact_sheet(images, columns=3, labels=labels)
    sheet = pf.viz.with_legend(sheet, pf.viz.latitude_legend(sheet.shape[0] - 8))
    print(pf.viz.save_png(out_dir / "sliding_window.png", sheet))


if __name__ == "__main__":
    default = Path(__file__).resolve().parent.parent / "docs" / "gallery"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
