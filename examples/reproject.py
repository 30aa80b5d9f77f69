"""Reprojection: undistort a fisheye photo and straighten a tilted one.

Both photos are rendered from the synthetic panorama by lens cameras with roll and pitch;
``pf.reproject`` turns the fisheye into a pinhole (``pf.undistorted``: the same
orientation, a 100° field of view) and the tilted Brown–Conrady photo into the same lens
held level (``pf.upright``: roll and pitch 0). Each image carries its camera's exact field
(green up vectors, latitude colours, the gold horizon): after uprighting, the up vectors
of the image centre point straight up and the horizon passes through the principal point.
Black pixels are the ones the source does not see (``valid = False``).

Run: ``python examples/reproject.py [OUT_DIR]`` (default ``docs/gallery``).
"""

import math
import sys
from pathlib import Path

import pfields as pf


def drawn(image, camera):
    picture = pf.viz.draw_field(image, pf.perspective_field(camera), spacing=24, horizon=False)
    return pf.viz.draw_horizon(picture, camera, thickness=3)


def main(out_dir: Path) -> None:
    pano = pf.synthetic_panorama(2048, 1024, seed=0)
    fisheye = pf.KannalaBrandt.from_degrees(
        320, 240, vfov_deg=160, roll_deg=8, pitch_deg=15, k1=0.02, k2=-0.004
    )
    tilted = pf.BrownConrady.from_degrees(
        320, 240, vfov_deg=70, roll_deg=-14, pitch_deg=22, k1=-0.12, k2=0.02
    )
    pairs = [
        (fisheye, pf.undistorted(fisheye, vfov=math.radians(100)), "undistorted (pinhole, 100°)"),
        (tilted, pf.upright(tilted), "uprighted (same lens, roll 0, pitch 0)"),
    ]
    images, labels = [], []
    for source, target, what in pairs:
        photo = pf.render(pano, source, yaw=0.6).image
        result = pf.reproject(photo, source, target)
        seen = 100 * result.valid.mean()
        images += [drawn(photo, source), drawn(result.image, target)]
        roll, pitch = math.degrees(source.roll), math.degrees(source.pitch)
        labels += [
            f"{source.model}: roll {roll:.0f}, pitch {pitch:.0f}",
            f"{what}, {seen:.0f}% seen",
        ]
    sheet = pf.viz.contact_sheet(images, columns=2, labels=labels)
    legend = pf.viz.latitude_legend(min(sheet.shape[0] - 8, 360))
    print(pf.viz.save_png(out_dir / "reproject.png", pf.viz.with_legend(sheet, legend)))


if __name__ == "__main__":
    default = Path(__file__).resolve().parent.parent / "docs" / "gallery"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
