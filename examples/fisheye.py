"""Perspective Fields of non-perspective cameras: two fisheyes and a full panorama.

Up vectors follow the bent verticals, latitude contours bend with the lens, and the
horizon (gold) is traced exactly from the camera by ``pf.horizon_line``.

Run: ``python examples/fisheye.py [OUT_DIR]`` (default ``docs/gallery``).
"""

import math
import sys
from pathlib import Path

import pfields as pf


def picture(pano, cam, yaw=0.0):
    view = pf.render(pano, cam, yaw=yaw)
    field = pf.perspective_field(cam)
    drawn = pf.viz.draw_field(view.image, field, spacing=22, horizon=False)
    return pf.viz.draw_horizon(drawn, cam, thickness=3)


def main(out_dir: Path) -> None:
    pano = pf.synthetic_panorama(2048, 1024, seed=0)
    cams = {
        "fisheye xi=0.9, pitch +20, roll 10": pf.UnifiedSpherical(
            320,
            240,
            fx=190,
            fy=190,
            cx=160,
            cy=120,
            xi=0.9,
            roll=math.radians(10),
            pitch=math.radians(20),
        ),
        "fisheye xi=1.6 (image circle), pitch -35": pf.UnifiedSpherical(
            320, 240, fx=160, fy=160, cx=160, cy=120, xi=1.6, pitch=math.radians(-35)
        ),
    }
    images = [picture(pano, cam, yaw=0.4) for cam in cams.values()]
    labels = list(cams)
    sheet = pf.viz.contact_sheet(images, columns=2, labels=labels)
    legend = pf.viz.latitude_legend(min(sheet.shape[0] - 8, 360))
    print(pf.viz.save_png(out_dir / "fisheye.png", pf.viz.with_legend(sheet, legend)))

    equirect = pf.Equirectangular.panorama(640, 320)
    pano_small = pf.render(pano, equirect).image
    tilted = pf.Equirectangular(
        640,
        320,
        640 / (2 * math.pi),
        320 / math.pi,
        320,
        160,
        roll=math.radians(15),
        pitch=math.radians(20),
    )
    images = [
        pf.viz.draw_horizon(
            pf.viz.draw_field(
                pano_small, pf.perspective_field(equirect), spacing=24, horizon=False
            ),
            equirect,
            thickness=3,
        ),
        picture(pano, tilted),
    ]
    sheet = pf.viz.contact_sheet(
        images,
        columns=1,
        labels=["panorama, level (gold: the horizon)", "panorama, roll 15, pitch 20"],
    )
    legend = pf.viz.latitude_legend(320)
    print(pf.viz.save_png(out_dir / "panorama_fields.png", pf.viz.with_legend(sheet, legend)))


if __name__ == "__main__":
    default = Path(__file__).resolve().parent.parent / "docs" / "gallery"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
