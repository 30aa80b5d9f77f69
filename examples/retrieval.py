"""Perspective-aware retrieval (paper §4.4): which object photo fits this box?

A background view and a box in it; eight candidate "object photos", each seen by its own
camera, one of which is the camera of the box turned by 10°. ``pf.rank_by_apfd``
compares the background's field inside the box with every candidate's field under
in-plane rotations and ranks them by APFD.

Run: ``python examples/retrieval.py [OUT_DIR]`` (default ``docs/gallery``).
"""

import math
import sys
from pathlib import Path

import cv2
import numpy as np

import pfields as pf


def main(out_dir: Path) -> None:
    pano = pf.synthetic_panorama(2048, 1024, seed=0)
    background = pf.Pinhole.from_degrees(480, 320, vfov_deg=75, roll_deg=6, pitch_deg=22)
    bg_image = pf.render(pano, background, yaw=0.8).image
    bg_field = pf.perspective_field(background)
    box = (40, 150, 120, 120)
    x0, y0, w, h = box

    # The camera that sees exactly the box (a crop moves the principal point) ...
    crop = background.replace(width=w, height=h, cx=background.cx - x0, cy=background.cy - y0)
    # ... photographed at 128×128 and turned by −10° (clockwise on screen) about the image
    # centre: the roll drops by 10° and the principal point turns about the centre.
    s, turn = 128 / w, math.radians(-10)
    c, si = math.cos(turn), math.sin(turn)
    px, py = crop.cx * s - 64, crop.cy * s - 64
    true_sprite = pf.Pinhole(
        128,
        128,
        crop.fx * s,
        crop.fy * s,
        64 + c * px + si * py,
        64 - si * px + c * py,
        roll=crop.roll + turn,
        pitch=crop.pitch,
    )
    rng = np.random.default_rng(4)
    others = pf.sample_cameras(7, rng, width=128, height=128, preset="stanford2d3d")
    candidates = [*others[:3], true_sprite, *others[3:]]
    yaws = rng.uniform(-math.pi, math.pi, len(candidates))
    images = [pf.render(pano, c, yaw=float(y)).image for c, y in zip(candidates, yaws, strict=True)]
    fields = [pf.perspective_field(c) for c in candidates]

    ranking = pf.rank_by_apfd(bg_field, box, fields, rotations_deg=range(-30, 31, 5))
    print(f"{'rank':>4} {'candidate':>9} {'APFD deg':>9} {'rotation deg':>13}")
    for rank, (k, apfd, rot) in enumerate(
        zip(ranking.indices, ranking.apfd, ranking.rotations_deg, strict=True), 1
    ):
        flag = "  <- the box's camera" if k == 3 else ""
        print(f"{rank:>4} {k:>9} {math.degrees(apfd):9.3f} {rot:+13.0f}{flag}")

    drawn = pf.viz.draw_field(bg_image, bg_field, spacing=30)
    cv2.rectangle(drawn, (x0, y0), (x0 + w - 1, y0 + h - 1), (255, 255, 0), 2)
    tiles = [
        pf.viz.draw_field(images[k], fields[k], spacing=24, contour_levels_deg=())
        for k in ranking.indices
    ]
    labels = [
        f"#{r}: {math.degrees(a):.1f} deg, turn {rot:+.0f}"
        for r, (a, rot) in enumerate(zip(ranking.apfd, ranking.rotations_deg, strict=True), 1)
    ]
    sheet = pf.viz.contact_sheet(tiles, columns=4, labels=labels, font_scale=0.45)
    top = pf.viz.contact_sheet(
        [drawn], labels=["background and box; below: candidates by APFD"], font_scale=0.6
    )
    width = max(top.shape[1], sheet.shape[1])
    pad = lambda im: np.pad(  # noqa: E731
        im, ((0, 0), (0, width - im.shape[1]), (0, 0)), constant_values=255
    )
    picture = np.concatenate([pad(top), pad(sheet)])
    picture = pf.viz.with_legend(picture, pf.viz.latitude_legend(min(picture.shape[0] - 8, 360)))
    print(pf.viz.save_png(out_dir / "retrieval.png", picture))


if __name__ == "__main__":
    default = Path(__file__).resolve().parent.parent / "docs" / "gallery"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
