"""Six real lenses see the same scene: their exact Perspective Fields side by side.

A barrel-distorted OpenCV camera, an OpenCV/Kannala–Brandt fisheye, a Project Aria-style
fisheye with tangential and thin-prism terms, the FOV model, a division-model camera and a
double-sphere fisheye with its image circle, all with the same orientation, rendered from
the built-in synthetic panorama. Up vectors follow the bent verticals; the gold curve is
the horizon (latitude 0); pixels a lens cannot see are black.

Run: ``python examples/lenses.py [OUT_DIR]`` (default ``docs/gallery``).
"""

import math
import sys
from pathlib import Path

import pfields as pf

W, H = 320, 240
POSE = {"roll": math.radians(8), "pitch": math.radians(18)}


def lenses() -> dict[str, pf.Camera]:
    return {
        "Brown-Conrady k1=-0.28 (OpenCV, 100 deg)": pf.BrownConrady.from_fov(
            W, H, math.radians(100), k1=-0.28, k2=0.06, p1=1e-3, **POSE
        ),
        "Kannala-Brandt (OpenCV fisheye, 190 deg)": pf.KannalaBrandt.from_fov(
            W, H, math.radians(190), k1=0.04, k2=-0.01, **POSE
        ),
        "RadTan thin-prism fisheye (Aria, 170 deg)": pf.RadTanThinPrismFisheye.from_fov(
            W, H, math.radians(170), k1=0.05, k2=-0.01, p1=2e-3, p2=-1e-3, s1=2e-3, **POSE
        ),
        "FOV omega=1.0 (150 deg)": pf.FieldOfView.from_fov(
            W, H, math.radians(150), omega=1.0, **POSE
        ),
        "division k1=-0.35 (140 deg)": pf.Division.from_fov(
            W, H, math.radians(140), k1=-0.35, **POSE
        ),
        "double sphere xi=-0.2 a=0.6 (200 deg)": pf.DoubleSphere.from_fov(
            W, H, math.radians(200), xi=-0.2, alpha=0.6, **POSE
        ),
    }


def main(out_dir: Path) -> None:
    pano = pf.synthetic_panorama(2048, 1024, seed=0)
    images, labels = [], []
    for label, cam in lenses().items():
        view = pf.render(pano, cam, yaw=0.5)
        field = pf.perspective_field(cam)
        drawn = pf.viz.draw_field(view.image, field, spacing=22, horizon=False)
        images.append(pf.viz.draw_horizon(drawn, cam, thickness=2))
        labels.append(label)
    sheet = pf.viz.contact_sheet(images, columns=3, labels=labels)
    print(pf.viz.save_png(out_dir / "lenses.png", sheet))


if __name__ == "__main__":
    default = Path(__file__).resolve().parent.parent / "docs" / "gallery"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
