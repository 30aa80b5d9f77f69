"""Panoramas to training pairs: the synthetic scene, views of four camera models, fields.

Run: ``python examples/panorama.py [OUT_DIR]`` (default ``docs/gallery``). Writes

- ``panorama_scene.png``: the built-in procedural panorama (seed 0), with the optical
  axes of the views below marked;
- ``panorama_views.png``: what four cameras see of it (pinhole upright, pinhole rolled and
  pitched, unified fisheye, a warped pinhole), each with its exact Perspective Field drawn
  over it by ``pf.viz.draw_field``: up vectors as arrows, the latitude colours with
  contour lines every 15°, and the latitude colour bar.
"""

import math
import sys
import time
from pathlib import Path

import cv2
import numpy as np

import pfields as pf

VIEWS = {
    "pinhole, level": (pf.Pinhole.from_degrees(320, 240, vfov_deg=60), 0.0),
    "pinhole, roll 25 deg, pitch 30 deg": (
        pf.Pinhole.from_degrees(320, 240, vfov_deg=70, roll_deg=25, pitch_deg=30),
        0.8,
    ),
    "unified fisheye, xi 1.2, pitch -20 deg": (
        # ξ > 1: the image is a disc (radius 1/√(ξ² − 1) · f ≈ 106 px); outside is invalid.
        pf.UnifiedSpherical(320, 240, 70.0, 70.0, 160.0, 120.0, 1.2, pitch=math.radians(-20)),
        2.6,
    ),
    "warped pinhole (a homography)": (
        pf.Warped(
            pf.Pinhole.from_degrees(320, 240, vfov_deg=60, roll_deg=-10, pitch_deg=10),
            np.array([[1.0, 0.15, -20.0], [0.05, 0.9, 10.0], [2e-4, 4e-4, 1.0]]),
            320,
            240,
        ),
        -1.9,
    ),
}


#: Latitude contours every 15° (the default of pf.viz.draw_field is every 10°).
LEVELS_DEG = tuple(range(-75, 90, 15))


def main(out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    pano = pf.synthetic_panorama(2048, 1024, seed=0)
    print(f"synthetic_panorama(2048, 1024): {1e3 * (time.perf_counter() - start):.0f} ms")

    tiles, labels = [], []
    small = cv2.resize(pano, (1024, 512), interpolation=cv2.INTER_AREA)
    for name, (cam, yaw) in VIEWS.items():
        start = time.perf_counter()
        view = pf.render(pano, cam, yaw=yaw)
        field = pf.perspective_field(cam)
        ms = 1e3 * (time.perf_counter() - start)
        print(f"{name:40} valid {view.valid.mean():6.1%}  render + field {ms:5.1f} ms")
        image = np.where(view.valid[..., None], view.image, 40).astype(np.uint8)
        number = len(tiles) + 1
        tiles.append(pf.viz.draw_field(image, field, spacing=24, contour_levels_deg=LEVELS_DEG))
        labels.append(f"{number}: {name}")
        # Mark the optical axis on the (half-size) panorama: where the centre pixel looks.
        maps = pf.render_maps(cam, small.shape[:2], yaw=yaw)
        x, y = (
            maps.map_x[cam.height // 2, cam.width // 2],
            maps.map_y[cam.height // 2, cam.width // 2],
        )
        if np.isfinite(x):
            cv2.circle(small, (int(x), int(y)), 7, (255, 255, 255), 2, cv2.LINE_AA)
            cv2.putText(
                small, str(number), (int(x) + 9, int(y) + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                (255, 255, 255), 2, cv2.LINE_AA,
            )  # fmt: skip
    grid = pf.viz.contact_sheet(tiles, columns=2, labels=labels)
    grid = pf.viz.with_legend(grid, pf.viz.latitude_legend(min(grid.shape[0] - 8, 360)))
    scene = pf.viz.contact_sheet(
        [small], labels=["pf.synthetic_panorama(seed=0): where views 1-4 look"]
    )
    pf.viz.save_png(out_dir / "panorama_scene.png", scene)
    pf.viz.save_png(out_dir / "panorama_views.png", grid)
    print(f"wrote {out_dir / 'panorama_scene.png'} and {out_dir / 'panorama_views.png'}")


if __name__ == "__main__":
    main(
        Path(sys.argv[1])
        if len(sys.argv) > 1
        else Path(__file__).parent.parent / "docs" / "gallery"
    )
