"""Rain that falls the right way: streaks drawn along the up field (against gravity).

Streaks start at random pixels and run along ``-up`` (the image direction of gravity),
so they converge toward the vertical vanishing point of a tilted pinhole and curve with
a fisheye's verticals, where a naive overlay would draw them straight down the image.

Run: ``python examples/rain.py [OUT_DIR]`` (default ``docs/gallery``).
"""

import math
import sys
from pathlib import Path

import cv2
import numpy as np

import pfields as pf


def rain(image, field, rng, drops=450, length=(6.0, 18.0), step=2.0):
    """Streaks that follow the field: each is a short polyline integrated along -up."""
    h, w = field.shape
    ii = rng.integers(0, h, drops)
    jj = rng.integers(0, w, drops)
    keep = field.valid[ii, jj]
    xy = np.stack([jj[keep] + 0.5, ii[keep] + 0.5], axis=-1).astype(float)
    n_steps = math.ceil(length[1] / step)
    size = rng.uniform(*length, xy.shape[0])
    path = [xy.copy()]
    alive = np.ones(xy.shape[0], bool)
    for k in range(n_steps):  # a few Euler steps along -up (vectorised over drops)
        j = np.clip(xy[:, 0].astype(int), 0, w - 1)
        i = np.clip(xy[:, 1].astype(int), 0, h - 1)
        alive &= field.valid[i, j] & ((k + 1) * step <= size)
        down = -np.nan_to_num(field.up[i, j])
        xy = np.where(alive[:, None], xy + step * down, xy)
        path.append(xy.copy())
    lines = np.stack(path, axis=1) - 0.5  # OpenCV pixel centres
    layer = np.zeros_like(image)
    cv2.polylines(
        layer,
        list(np.round(lines * 16).astype(np.int32)),
        False,
        (230, 235, 255),
        1,
        cv2.LINE_AA,
        4,
    )
    dimmed = (image.astype(np.float32) * 0.75).astype(np.uint8)
    return cv2.add(dimmed, (layer.astype(np.float32) * 0.6).astype(np.uint8))


def main(out_dir: Path) -> None:
    pano = pf.synthetic_panorama(2048, 1024, seed=0)
    rng = np.random.default_rng(0)
    cams = {
        "pinhole, looking down 35 deg": pf.Pinhole.from_degrees(
            320, 240, vfov_deg=80, roll_deg=8, pitch_deg=-35
        ),
        "pinhole, looking up 30 deg": pf.Pinhole.from_degrees(
            320, 240, vfov_deg=80, roll_deg=-5, pitch_deg=30
        ),
        "fisheye xi=1.0, looking up": pf.UnifiedSpherical(
            320, 240, fx=150, fy=150, cx=160, cy=120, xi=1.0, pitch=math.radians(25)
        ),
    }
    images = []
    for cam in cams.values():
        view = pf.render(pano, cam, yaw=1.2).image
        images.append(rain(view, pf.perspective_field(cam), rng))
    sheet = pf.viz.contact_sheet(images, columns=3, labels=list(cams))
    print(pf.viz.save_png(out_dir / "rain.png", sheet))


if __name__ == "__main__":
    default = Path(__file__).resolve().parent.parent / "docs" / "gallery"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
