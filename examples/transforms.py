"""Transforms keep image, Perspective Field and camera aligned: a before/after picture.

A view of the built-in synthetic panorama is rendered through a rolled, pitched pinhole
camera. The same transform — a rotation, then the paper's random
four-point "Warp" — is applied to the image (``t.image``), to the exact field
(``t.field``) and to the camera (``t.camera``). The picture overlays the field on the
image, before and after, with ``pfields.viz.draw_field``. The script also prints how
far the resampled field is from the transformed camera's exact field.

Run: ``python examples/transforms.py [OUT_DIR]`` (writes ``transforms.png``; default
``docs/gallery``).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import cv2
import numpy as np

import pfields as pf
from pfields.transforms import Compose, Rotate, random_perspective


def main(out_dir: Path) -> None:
    width, height = 480, 320
    cam = pf.Pinhole.from_degrees(width, height, vfov_deg=65, roll_deg=8, pitch_deg=12)
    rng = np.random.default_rng(7)
    t = Compose(
        [Rotate(math.radians(20)), random_perspective(rng, width, height)],
        input_size=(width, height),
    )

    pano = pf.synthetic_panorama(1024, 512, seed=1)
    image, field = pf.render(pano, cam, yaw=0.4).image, pf.perspective_field(cam)
    image2, field2, cam2 = t.image(image), t.field(field), t.camera(cam)

    exact = pf.perspective_field(cam2)
    both = field2.valid & exact.valid
    cross = field2.up[..., 0] * exact.up[..., 1] - field2.up[..., 1] * exact.up[..., 0]
    dot = np.sum(field2.up * exact.up, axis=-1)
    up_err = np.degrees(np.abs(np.arctan2(cross, dot)))[both]
    lat_err = np.degrees(np.abs(field2.latitude - exact.latitude))[both]
    print(f"transform: {t}")
    print(f"camera after: {type(cam2).__name__}, {cam2.width}×{cam2.height}")
    print(f"valid pixels after: {field2.valid.mean():.1%}")
    print(
        f"t.field vs perspective_field(t.camera): up max {up_err.max():.4f}°, "
        f"median {np.median(up_err):.5f}°; latitude max {lat_err.max():.4f}°, "
        f"median {np.median(lat_err):.5f}°"
    )
    # A scene point moves where .points says: the image centre of the input.
    centre = t.points([[width / 2, height / 2]])[0]
    print(f"input centre lands at ({centre[0]:.2f}, {centre[1]:.2f}) in the output")

    before = pf.viz.draw_field(image, field)
    after = pf.viz.draw_field(image2, field2)
    check = pf.viz.draw_field(image2, exact)
    cv2.drawMarker(
        after, (round(centre[0]), round(centre[1])), (255, 40, 40), cv2.MARKER_CROSS, 18, 2
    )
    cv2.drawMarker(before, (width // 2, height // 2), (255, 40, 40), cv2.MARKER_CROSS, 18, 2)
    picture = pf.viz.contact_sheet(
        [before, after, check],
        columns=3,
        labels=[
            "before: image + perspective_field(cam)",
            "after: t.image + t.field",
            "check: perspective_field(t.camera(cam))",
        ],
    )
    picture = pf.viz.with_legend(picture, pf.viz.latitude_legend(picture.shape[0] - 8))
    print(f"wrote {pf.viz.save_png(out_dir / 'transforms.png', picture)}")


if __name__ == "__main__":
    default = Path(__file__).resolve().parent.parent / "docs" / "gallery"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
