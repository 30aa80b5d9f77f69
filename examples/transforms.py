"""Transforms keep image, Perspective Field and camera aligned: a before/after picture.

A synthetic scene (a checkered ground plane under a sky) is rendered through a rolled,
pitched pinhole camera. The same transform — a rotation, then the paper's random
four-point "Warp" — is applied to the image (``t.image``), to the exact field
(``t.field``) and to the camera (``t.camera``). The picture overlays the field on the
image, before and after: up vectors as arrows, latitude as colour bands every 10°, the
horizon (latitude 0) in white. The script also prints how far the resampled field is
from the transformed camera's exact field.

Run: ``python examples/transforms.py [OUT_PNG]`` (default ``docs/gallery/transforms.png``).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import cv2
import numpy as np

import pfields as pf
from pfields.transforms import Compose, Rotate, random_perspective


def render_scene(cam: pf.Camera) -> np.ndarray:
    """RGB uint8 view of a checkered ground plane 1 unit below the camera, and a sky."""
    xs, ys = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
    rays, valid = cam.unproject(np.stack([xs, ys], axis=-1))
    world = rays @ pf.camera_from_world(cam.roll, cam.pitch)  # R^T r: camera → world
    down = world[..., 1]  # world y points down
    with np.errstate(divide="ignore", invalid="ignore"):
        t = 1.0 / down
        gx, gz = world[..., 0] * t, world[..., 2] * t
    checker = (np.floor(gx) + np.floor(gz)) % 2
    ground = np.where(checker[..., None] > 0, [200, 180, 140], [90, 110, 70])
    fade = np.clip(down * 4, 0, 1)[..., None]  # haze toward the horizon
    ground = fade * ground + (1 - fade) * np.array([190, 200, 210])
    sky_t = np.clip(-down, 0, 1)[..., None]
    sky = (1 - sky_t) * np.array([200, 215, 235]) + sky_t * np.array([60, 110, 190])
    image = np.where((down > 0)[..., None], ground, sky)
    image[~valid] = 0
    return image.astype(np.uint8)


def overlay(image: np.ndarray, field: pf.PerspectiveField, step: int = 28) -> np.ndarray:
    """Latitude bands and up arrows drawn over an RGB image (invalid pixels darkened)."""
    out = image.astype(np.float32)
    latitude = np.nan_to_num(np.degrees(field.latitude), nan=0.0)
    band = np.floor(latitude / 10.0)
    colours = cv2.applyColorMap(
        (((band + 9) * 255 / 18).clip(0, 255)).astype(np.uint8), cv2.COLORMAP_TURBO
    )[..., ::-1].astype(np.float32)
    valid = field.valid[..., None]
    out = np.where(valid, 0.6 * out + 0.4 * colours, 0.3 * out)
    horizon = (np.abs(latitude) < 0.4) & field.valid
    out[horizon] = 255
    out = out.astype(np.uint8).copy()
    h, w = field.shape
    for y in range(step // 2, h, step):
        for x in range(step // 2, w, step):
            if field.valid[y, x]:
                ux, uy = field.up[y, x]
                tip = (round(x + 0.5 + 0.4 * step * ux), round(y + 0.5 + 0.4 * step * uy))
                cv2.arrowedLine(out, (x, y), tip, (20, 20, 20), 3, cv2.LINE_AA, tipLength=0.35)
                cv2.arrowedLine(out, (x, y), tip, (255, 255, 255), 1, cv2.LINE_AA, tipLength=0.35)
    return out


def label(image: np.ndarray, text: str) -> np.ndarray:
    out = image.copy()
    cv2.putText(out, text, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(out, text, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def main(out_path: Path) -> None:
    width, height = 480, 320
    cam = pf.Pinhole.from_degrees(width, height, vfov_deg=65, roll_deg=8, pitch_deg=12)
    rng = np.random.default_rng(7)
    t = Compose(
        [Rotate(math.radians(20)), random_perspective(rng, width, height)],
        input_size=(width, height),
    )

    image, field = render_scene(cam), pf.perspective_field(cam)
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

    before = label(overlay(image, field), "before: image + perspective_field(cam)")
    after = label(overlay(image2, field2), "after: t.image + t.field")
    exact_panel = label(overlay(image2, exact), "check: perspective_field(t.camera(cam))")
    cv2.drawMarker(
        after, (round(centre[0]), round(centre[1])), (255, 40, 40), cv2.MARKER_CROSS, 18, 2
    )
    cv2.drawMarker(before, (width // 2, height // 2), (255, 40, 40), cv2.MARKER_CROSS, 18, 2)
    picture = np.concatenate([before, after, exact_panel], axis=1)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out_path), picture[..., ::-1])
    print(f"wrote {out_path}")


if __name__ == "__main__":
    default = Path(__file__).resolve().parent.parent / "docs" / "gallery" / "transforms.png"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
