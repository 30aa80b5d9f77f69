"""The camera zoo: one picture per registered model, its view and its Perspective Field.

Writes ``zoo_<model>.png`` for every model in ``pf.cameras.MODELS`` (the view of the
built-in synthetic panorama beside its exact field) and ``zoo.png`` (every view with its
field drawn over it, for the README) into the output folder. ``tests/test_zoo.py`` keeps
``ZOO`` in step with the registry and ``docs/gallery.md`` showing every picture.

Run: ``python docs/zoo.py [OUT_DIR]`` (default ``docs/gallery``; a few seconds).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

import pfields as pf

W, H = 240, 180
POSE = {"roll": math.radians(8), "pitch": math.radians(15)}
deg = math.radians


def _warped() -> pf.Camera:
    base = pf.Pinhole.from_fov(W, H, deg(70), **POSE)
    keystone = np.array([[1.0, 0.25, -22.0], [0.0, 1.1, -9.0], [0.0, 1.2e-3, 1.0]])
    return pf.Warped(base, keystone, W, H)


#: model → (caption, the camera shown).
ZOO: dict[str, tuple[str, Callable[[], pf.Camera]]] = {
    pf.Pinhole.model: (
        "pinhole, shifted principal point (COLMAP PINHOLE)",
        lambda: pf.Pinhole.from_fov(W, H, deg(65), cx=0.42 * W, cy=0.56 * H, **POSE),
    ),
    pf.UnifiedSpherical.model: (
        "unified spherical, xi 0.9",
        lambda: pf.UnifiedSpherical.from_fov(W, H, deg(160), xi=0.9, **POSE),
    ),
    pf.Equirectangular.model: (
        "equirectangular crop (COLMAP EQUIRECTANGULAR)",
        lambda: pf.Equirectangular(W, H, H / deg(100), H / deg(100), W / 2, H / 2, **POSE),
    ),
    pf.Warped.model: ("pinhole through a keystone homography (warped)", _warped),
    pf.BrownConrady.model: (
        "Brown-Conrady k1 -0.28 (OpenCV distCoeffs, COLMAP OPENCV)",
        lambda: pf.BrownConrady.from_fov(W, H, deg(100), k1=-0.28, k2=0.06, p1=1e-3, **POSE),
    ),
    pf.KannalaBrandt.model: (
        "Kannala-Brandt (cv2.fisheye, COLMAP OPENCV_FISHEYE)",
        lambda: pf.KannalaBrandt.from_fov(W, H, deg(190), k1=0.04, k2=-0.01, **POSE),
    ),
    pf.ThinPrismFisheye.model: (
        "thin-prism fisheye (COLMAP THIN_PRISM_FISHEYE)",
        lambda: pf.ThinPrismFisheye.from_fov(
            W, H, deg(170), k1=0.03, p1=1e-3, s1=2e-3, s3=-1e-3, **POSE
        ),
    ),
    pf.RadTanThinPrismFisheye.model: (
        "rad-tan thin-prism fisheye (Aria, COLMAP RAD_TAN_THIN_PRISM_FISHEYE)",
        lambda: pf.RadTanThinPrismFisheye.from_fov(
            W, H, deg(170), k1=0.05, k2=-0.01, p1=2e-3, p2=-1e-3, s1=2e-3, **POSE
        ),
    ),
    pf.FieldOfView.model: (
        "FOV omega 1.0 (COLMAP FOV)",
        lambda: pf.FieldOfView.from_fov(W, H, deg(150), omega=1.0, **POSE),
    ),
    pf.Division.model: (
        "division k1 -0.35 (COLMAP DIVISION)",
        lambda: pf.Division.from_fov(W, H, deg(140), k1=-0.35, **POSE),
    ),
    pf.EnhancedUnified.model: (
        "EUCM alpha 0.6, beta 1.1 (COLMAP EUCM)",
        lambda: pf.EnhancedUnified.from_fov(W, H, deg(170), alpha=0.6, beta=1.1, **POSE),
    ),
    pf.DoubleSphere.model: (
        "double sphere xi -0.2, alpha 0.6",
        lambda: pf.DoubleSphere.from_fov(W, H, deg(200), xi=-0.2, alpha=0.6, **POSE),
    ),
}


def picture_name(model: str) -> str:
    """The file of a model's picture."""
    return f"zoo_{model}.png"


def main(out_dir: Path) -> None:
    """Write every model's picture and the overview into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    pano = pf.synthetic_panorama(2048, 1024, seed=0)
    overview, labels = [], []
    for model, (caption, make) in ZOO.items():
        camera = make()
        assert camera.model == model, (model, camera.model)
        view = pf.render(pano, camera, yaw=0.5).image
        field = pf.perspective_field(camera)
        tiles = [view, pf.viz.draw_field(None, field, spacing=20)]
        sheet = pf.viz.contact_sheet(tiles, columns=2, labels=[caption, "its Perspective Field"])
        sheet = pf.viz.with_legend(sheet, pf.viz.latitude_legend(sheet.shape[0]))
        print(pf.viz.save_png(out_dir / picture_name(model), sheet))
        overview.append(pf.viz.draw_field(view, field, spacing=24))
        labels.append(model)
    sheet = pf.viz.contact_sheet(overview, columns=4, labels=labels)
    legend = pf.viz.latitude_legend(min(sheet.shape[0] - 8, 360))
    print(pf.viz.save_png(out_dir / "zoo.png", pf.viz.with_legend(sheet, legend)))


if __name__ == "__main__":
    default = Path(__file__).resolve().parent / "gallery"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
